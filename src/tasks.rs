//! Cutting a shot into farm tasks: frame ranges, the crops one frame is
//! split into, where each crop's image goes, and the tasks and merge of a
//! frame as JSON. `nimbus render
//! --print-tasks` prints these as command lines for a farm manager, and a
//! cluster runner renders them the same way.
//!
//! Invariants: [`tile_crops`] tiles the image exactly (no overlap, no
//! gap), so the crops merge into the whole render bit for bit; a tile's
//! output name depends only on the frame's output and the tile index.

use std::path::{Path, PathBuf};

use nimbus_runtime::settings::Crop;
use serde_json::{Value, json};

/// Most frames one range may name.
pub const MAX_FRAMES: usize = 100_000;

/// Parses `A-B[xSTEP]` (or a single frame `A`) into its frames, A to B
/// inclusive; frames may be negative (`-5--1`).
pub fn parse_frames(s: &str) -> Result<Vec<i64>, String> {
    let bad = || format!("expected frames as A-B or A-BxSTEP (e.g. 1-24x2), got `{s}`");
    let (range, step) = match s.split_once(['x', 'X']) {
        Some((r, st)) => (r, st.trim().parse::<i64>().map_err(|_| bad())?),
        None => (s, 1),
    };
    if step < 1 {
        return Err(format!("the frame step must be at least 1, got {step} in `{s}`"));
    }
    let range = range.trim();
    // The separator is a `-` that follows a digit (a leading `-` is a sign).
    let sep =
        range.char_indices().skip(1).find(|&(i, c)| c == '-' && range.as_bytes()[i - 1].is_ascii_digit());
    let (a, b) = match sep {
        Some((i, _)) => (&range[..i], &range[i + 1..]),
        None => (range, range),
    };
    let a: i64 = a.trim().parse().map_err(|_| bad())?;
    let b: i64 = b.trim().parse().map_err(|_| bad())?;
    if b < a {
        return Err(format!("the frame range `{s}` ends before it starts"));
    }
    let count = (b - a) / step + 1;
    if count as u64 > MAX_FRAMES as u64 {
        return Err(format!("`{s}` names {count} frames (at most {MAX_FRAMES})"));
    }
    Ok((0..count).map(|k| a + k * step).collect())
}

/// The most tiles a frame may be cut into: one band per row of the
/// tallest image.
pub const MAX_TILES: u32 = nimbus_runtime::settings::MAX_IMAGE_SIDE;

/// `n` crops of a `width` x `height` image: horizontal bands of rows as
/// equal as whole rows allow (farm tiles; a band keeps its rows'
/// memory locality). `n` is clamped to the rows there are.
pub fn tile_crops(width: u32, height: u32, n: u32) -> Vec<Crop> {
    let n = n.clamp(1, height.max(1));
    (0..n)
        .map(|i| {
            let y0 = (u64::from(i) * u64::from(height) / u64::from(n)) as u32;
            let y1 = (u64::from(i + 1) * u64::from(height) / u64::from(n)) as u32;
            Crop { x0: 0, y0, x1: width, y1 }
        })
        .collect()
}

/// Where tile `i` of the image `output` is written: `dir/name.tileI.exr`
/// beside it.
pub fn tile_output(output: &Path, i: usize) -> PathBuf {
    let stem = output.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
    output.with_file_name(format!("{stem}.tile{i}.exr"))
}

/// One frame's farm tasks as `nimbus render --print-tasks` prints them:
/// the tasks (`frame`, `crop`, `output`, `command`), one per crop of
/// [`tile_crops`] when `tiles` is more than 1, else one for the whole
/// image; and then the merge (`frame`, `inputs`, `output`, `command`) that
/// assembles the crops into `output`. `render_command(options)` is the
/// command line that renders this frame with a task's own `options`
/// (`--crop`, `-o`); `exe` is the `nimbus` executable the merge runs.
pub fn frame_tasks(
    frame: Option<i64>,
    output: &Path,
    (width, height): (u32, u32),
    tiles: Option<u32>,
    exe: &str,
    render_command: &dyn Fn(Vec<String>) -> Vec<String>,
) -> (Vec<Value>, Option<Value>) {
    let out = output.display().to_string();
    let Some(n) = tiles.filter(|&n| n > 1) else {
        let task = json!({
            "frame": frame, "crop": null, "output": out,
            "command": render_command(vec!["-o".into(), out.clone()]),
        });
        return (vec![task], None);
    };
    let mut tasks = Vec::new();
    let mut tile_paths = Vec::new();
    for (i, c) in tile_crops(width, height, n).iter().enumerate() {
        let p = tile_output(output, i).display().to_string();
        tasks.push(json!({
            "frame": frame, "crop": c.to_string(), "output": p,
            "command": render_command(vec!["--crop".into(), c.to_string(), "-o".into(), p.clone()]),
        }));
        tile_paths.push(p);
    }
    let mut m = vec![exe.to_string(), "merge".to_string()];
    m.extend(tile_paths.iter().cloned());
    m.extend(["-o".to_string(), out.clone()]);
    let merge = json!({ "frame": frame, "inputs": tile_paths, "output": out, "command": m });
    (tasks, Some(merge))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges() {
        assert_eq!(parse_frames("1-4").unwrap(), [1, 2, 3, 4]);
        assert_eq!(parse_frames("1-10x3").unwrap(), [1, 4, 7, 10]);
        assert_eq!(parse_frames("7").unwrap(), [7]);
        assert_eq!(parse_frames("-3--1").unwrap(), [-3, -2, -1]);
        assert_eq!(parse_frames("-2-1").unwrap(), [-2, -1, 0, 1]);
        assert!(parse_frames("5-1").unwrap_err().contains("ends before"));
        assert!(parse_frames("1-5x0").unwrap_err().contains("at least 1"));
        assert!(parse_frames("a-b").unwrap_err().contains("A-B"));
        assert!(parse_frames("1-1000000000").unwrap_err().contains("at most"));
    }

    #[test]
    fn tiles_cover_the_image_once() {
        for (w, h, n) in [(24, 18, 4), (7, 5, 5), (7, 5, 9), (100, 1, 3), (3, 3, 1)] {
            let crops = tile_crops(w, h, n);
            assert_eq!(crops.len() as u32, n.min(h));
            let mut covered = vec![0u32; (w * h) as usize];
            for c in &crops {
                assert!(c.fits(w, h) && c.width() > 0 && c.height() > 0, "{c}");
                for y in c.y0..c.y1 {
                    for x in c.x0..c.x1 {
                        covered[(y * w + x) as usize] += 1;
                    }
                }
            }
            assert!(covered.iter().all(|&k| k == 1), "{w}x{h} in {n}");
        }
        assert_eq!(tile_output(Path::new("out/shot.0004.exr"), 2), Path::new("out/shot.0004.tile2.exr"));
    }
}
