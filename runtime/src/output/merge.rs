//! Merging crops (`nimbus render --crop`) into the whole image.
//!
//! A crop's EXR holds its pixels as its data window inside the whole
//! image's display window, and the header names the render it is a window
//! of (`render_id` in [`RENDER_ATTR`]). Every pixel of a crop is exactly the
//! whole render's pixel (sampling depends only on seed, pixel and sample
//! index), and every output channel is per pixel, so placing the crops'
//! channel values side by side gives the whole render's channels bit for
//! bit: beauty, alpha, AOVs, error and sample count.
//!
//! Refused, with the file named: inputs of different renders (render id,
//! display window, channels or their precision), crops that overlap, and
//! crops that leave a pixel uncovered. The output is written atomically,
//! so a refused merge leaves nothing behind.
//!
//! Summaries: each crop's header carries the deterministic figures of its
//! render summary (`key=value` words after the id in [`RENDER_ATTR`]); the
//! merge sums them (`spp_min` and `spp_max` take the minimum and maximum)
//! into the output's header.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{ExrImage, ExrWindow, RENDER_ATTR, read_exr, write_exr_channels};
use crate::render::RenderStats;

use crate::settings::MAX_IMAGE_PIXELS as MAX_PIXELS;

/// The deterministic figures of a render's summary, as `key=value` words
/// for [`RENDER_ATTR`] (no times: identical renders write identical
/// files).
pub fn summary_attr(stats: &RenderStats) -> String {
    let c = &stats.counters;
    let figures = [
        ("pixels", stats.pixels),
        ("samples", stats.samples),
        ("decision_samples", stats.decision_samples),
        ("nan_samples", stats.nan_samples),
        ("spp_min", u64::from(stats.spp_min)),
        ("spp_max", u64::from(stats.spp_max)),
        ("camera_rays", c.camera_rays),
        ("indirect_rays", c.indirect_rays),
        ("shadow_rays", c.shadow_rays),
        ("medium_evals", c.medium_evals),
        ("majorant_violations", c.majorant_violations),
    ];
    figures.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// What a merge made.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeReport {
    pub width: u32,
    pub height: u32,
    pub crops: usize,
    /// The combined summary figures, as [`summary_attr`] writes them.
    pub summary: String,
}

/// Assembles `inputs`, crops of one render that tile its image exactly,
/// into the whole image at `output` (module docs).
pub fn merge(inputs: &[PathBuf], output: &Path) -> Result<MergeReport, String> {
    let Some(first_path) = inputs.first() else {
        return Err("no crops to merge".into());
    };
    let first = read_exr(first_path)?;
    let id_of = |img: &ExrImage, p: &Path| {
        render_words(img).find_map(|(k, v)| (k == "render_id").then(|| v.to_string())).ok_or_else(|| {
            format!("{}: no render id in {RENDER_ATTR} (not written by nimbus render)", p.display())
        })
    };
    let id = id_of(&first, first_path)?;
    let [w, h] = first.window.display;
    if u64::from(w) * u64::from(h) > MAX_PIXELS {
        return Err(format!("{}: a {w}x{h} image is over 2^28 pixels", first_path.display()));
    }
    let layout: Vec<(&str, bool)> = first.channels.iter().map(|(n, _, half)| (n.as_str(), *half)).collect();
    let npix = w as usize * h as usize;
    let mut owner: Vec<u32> = vec![u32::MAX; npix];
    let mut full: Vec<Vec<f32>> = vec![vec![0.0; npix]; layout.len()];
    let mut sums: BTreeMap<String, u64> = BTreeMap::new();
    for (k, path) in inputs.iter().enumerate() {
        let img = if k == 0 { None } else { Some(read_exr(path)?) };
        let img = img.as_ref().unwrap_or(&first);
        let at = |what: String| format!("{}: {what}", path.display());
        if id_of(img, path)? != id {
            return Err(at(format!(
                "a crop of another render than {} (render id differs)",
                first_path.display()
            )));
        }
        if img.window.display != first.window.display {
            return Err(at(format!(
                "image size {}x{} differs from {}'s {w}x{h}",
                img.window.display[0],
                img.window.display[1],
                first_path.display()
            )));
        }
        let this: Vec<(&str, bool)> = img.channels.iter().map(|(n, _, half)| (n.as_str(), *half)).collect();
        if this != layout {
            return Err(at(format!("channels differ from {}'s", first_path.display())));
        }
        let ExrWindow { origin: [x0, y0], size: [cw, ch], .. } = img.window;
        if u64::from(x0) + u64::from(cw) > u64::from(w) || u64::from(y0) + u64::from(ch) > u64::from(h) {
            return Err(at(format!("data window {cw}x{ch} at {x0},{y0} is outside the {w}x{h} image")));
        }
        for y in y0..y0 + ch {
            for x in x0..x0 + cw {
                let i = y as usize * w as usize + x as usize;
                if owner[i] != u32::MAX {
                    let other = &inputs[owner[i] as usize];
                    return Err(at(format!("overlaps {} at pixel {x},{y}", other.display())));
                }
                owner[i] = k as u32;
            }
            let row = y as usize * w as usize + x0 as usize;
            let src = (y - y0) as usize * cw as usize;
            for (dst, (_, values, _)) in full.iter_mut().zip(&img.channels) {
                dst[row..row + cw as usize].copy_from_slice(&values[src..src + cw as usize]);
            }
        }
        for (key, v) in render_words(img).filter(|(k, _)| *k != "render_id") {
            let Ok(v) = v.parse::<u64>() else { continue };
            let e = sums.entry(key.to_string()).or_insert(match key {
                "spp_min" => u64::MAX,
                _ => 0,
            });
            *e = match key {
                "spp_min" => (*e).min(v),
                "spp_max" => (*e).max(v),
                _ => e.saturating_add(v),
            };
        }
    }
    if let Some(i) = owner.iter().position(|&o| o == u32::MAX) {
        let missing = owner.iter().filter(|&&o| o == u32::MAX).count();
        return Err(format!(
            "the crops leave {missing} pixels of the {w}x{h} image uncovered, the first at {},{}",
            i % w as usize,
            i / w as usize
        ));
    }
    let summary = sums.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
    let channels =
        layout.iter().zip(full).map(|((name, half), values)| (name.to_string(), values, *half)).collect();
    let window = ExrWindow { display: [w, h], origin: [0, 0], size: [w, h] };
    let render = format!("render_id={id} {summary}");
    write_exr_channels(output, window, channels, Some(render.trim_end()))?;
    Ok(MergeReport { width: w, height: h, crops: inputs.len(), summary })
}

/// The `key=value` words of an image's [`RENDER_ATTR`].
fn render_words(img: &ExrImage) -> impl Iterator<Item = (&str, &str)> {
    img.attrs.get(RENDER_ATTR).map_or("", String::as_str).split_whitespace().filter_map(|w| w.split_once('='))
}
