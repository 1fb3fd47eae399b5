//! Shots at scale (issue 19): crops that merge bit-identical to the whole
//! render, and frame sequences whose paths resolve per frame.
//!
//! The crop tests render a scene with a shaded volume, lights and a
//! surface whole, then as crops of several shapes, at 1 and 2 threads;
//! every channel of every crop must equal the whole render's window bit
//! for bit, and `output::merge::merge` of the crops' EXRs must give the
//! whole render's channels exactly. Misuse (overlaps, gaps, crops of
//! another render, a crop outside the image, a crop with adaptive
//! sampling) must be refused with the file or key named and no output.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use glam::DVec3;
use nimbus_runtime::build::{Overrides, load, parse};
use nimbus_runtime::field::{Box3i, DenseField, Field, FieldData, Mapping, Precision};
use nimbus_runtime::film::Film;
use nimbus_runtime::io::f3d;
use nimbus_runtime::output::merge::merge;
use nimbus_runtime::output::{read_exr, write_exr};
use nimbus_runtime::render::{Silent, render};
use nimbus_runtime::settings::Crop;

const W: u32 = 24;
const H: u32 = 18;

fn tmp(name: &str) -> PathBuf {
    nimbus_tests::fresh_dir(&format!("crops-{name}"))
}

/// A scene with something in every AOV: a procedural fog (shaded volume)
/// over a plane, lit by a sphere light and the sky.
const SCENE: &str = r#"
[render]
resolution = [24, 18]
spp = 4
seed = 7
tile_size = 5
[camera]
position = [0, 1.2, 4]
look_at = [0, 0.5, 0]
fov = 45
[[lights]]
type = "sphere"
center = [1.5, 2.5, 1]
radius = 0.3
radiance = 40
[[lights]]
type = "sky"
radiance = 0.2
[[surfaces]]
type = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]
albedo = 0.5
[[volumes]]
shader = "fbm_fog"
shape = "box"
min = [-1, 0, -1]
max = [1, 1.2, 1]
"#;

fn film_of(text: &str, ov: &Overrides) -> Film {
    let scene = parse(Path::new("crops.toml"), text, ov).unwrap_or_else(|e| panic!("{e}"));
    render(&scene, &Silent, &AtomicBool::new(false)).unwrap().0
}

/// Every channel of `crop` equals the window of `whole` it covers, bit
/// for bit.
fn assert_window_equal(whole: &Film, crop: &Film, what: &str) {
    let (wc, cc) = (whole.channels(), crop.channels());
    assert_eq!(wc.len(), cc.len());
    for ((name, wv), (cname, cv)) in wc.iter().zip(&cc) {
        assert_eq!(name, cname);
        for y in 0..crop.height {
            for x in 0..crop.width {
                let a = wv[((crop.origin[1] + y) * whole.width + crop.origin[0] + x) as usize];
                let b = cv[(y * crop.width + x) as usize];
                assert_eq!(a.to_bits(), b.to_bits(), "{what}: {name} at {x},{y} of the crop: {a} vs {b}");
            }
        }
    }
}

fn crops(list: &[[u32; 4]]) -> Vec<Crop> {
    list.iter().map(|&[x0, y0, x1, y1]| Crop { x0, y0, x1, y1 }).collect()
}

/// Ways to tile the 24x18 image: quadrants of unequal sizes, strips that
/// cut across tiles, a one-pixel column beside the rest, and one crop of
/// the whole image.
fn tilings() -> Vec<Vec<Crop>> {
    vec![
        crops(&[[0, 0, 11, 7], [11, 0, 24, 7], [0, 7, 11, 18], [11, 7, 24, 18]]),
        crops(&[[0, 0, 24, 1], [0, 1, 24, 10], [0, 10, 24, 18]]),
        crops(&[[0, 0, 1, 18], [1, 0, 24, 18]]),
        crops(&[[0, 0, 24, 18]]),
    ]
}

#[test]
fn crops_merge_into_exactly_the_whole_render() {
    let dir = tmp("merge");
    for threads in [1, 2] {
        let base = Overrides { threads: Some(threads), ..Default::default() };
        let whole = film_of(SCENE, &base);
        assert!(whole.mean_rgb().iter().all(|c| *c > 0.0), "the scene renders light: {:?}", whole.mean_rgb());
        let full_path = dir.join(format!("whole_{threads}.exr"));
        write_exr(&full_path, &whole, false).unwrap();
        let full = read_exr(&full_path).unwrap();
        for (k, tiling) in tilings().iter().enumerate() {
            let mut paths = Vec::new();
            for (i, c) in tiling.iter().enumerate() {
                let film = film_of(SCENE, &Overrides { crop: Some(*c), ..base.clone() });
                assert_eq!((film.origin, film.width, film.height), ([c.x0, c.y0], c.width(), c.height()));
                assert_eq!(film.display, [W, H]);
                assert_eq!(film.render_id, whole.render_id, "a crop names the whole render");
                assert_window_equal(&whole, &film, &format!("tiling {k} crop {c} at {threads} threads"));
                let p = dir.join(format!("t{threads}_{k}_{i}.exr"));
                write_exr(&p, &film, false).unwrap();
                let back = read_exr(&p).unwrap();
                assert_eq!(
                    (back.window.origin, back.window.size, back.window.display),
                    (film.origin, [film.width, film.height], [W, H])
                );
                paths.push(p);
            }
            // Merge in reverse order: the result does not depend on it.
            paths.reverse();
            let out = dir.join(format!("merged_{threads}_{k}.exr"));
            let report = merge(&paths, &out).unwrap();
            assert_eq!((report.width, report.height, report.crops), (W, H, tiling.len()));
            let merged = read_exr(&out).unwrap();
            assert_eq!(merged.window, full.window);
            assert_eq!(merged.channels.len(), full.channels.len());
            for ((n, a, _), (m, b, _)) in merged.channels.iter().zip(&full.channels) {
                assert_eq!(n, m);
                let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "tiling {k} at {threads} threads: merged {n} differs from the whole render");
            }
        }
    }
}

#[test]
fn merged_half_crops_stay_half() {
    let dir = tmp("half");
    let mut paths = Vec::new();
    for c in &tilings()[1] {
        let film = film_of(SCENE, &Overrides { crop: Some(*c), ..Default::default() });
        let p = dir.join(format!("{}.exr", c.y0));
        write_exr(&p, &film, true).unwrap();
        paths.push(p);
    }
    let whole = film_of(SCENE, &Overrides::default());
    let wp = dir.join("whole.exr");
    write_exr(&wp, &whole, true).unwrap();
    let out = dir.join("merged.exr");
    merge(&paths, &out).unwrap();
    let (m, w) = (read_exr(&out).unwrap(), read_exr(&wp).unwrap());
    for ((n, a, ha), (_, b, hb)) in m.channels.iter().zip(&w.channels) {
        assert_eq!((ha, hb), (hb, &(n != "sample_count")), "{n}: precision kept");
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "{n}");
    }
}

#[test]
fn bad_merges_are_refused_and_write_nothing() {
    let dir = tmp("bad");
    let write = |name: &str, c: [u32; 4], text: &str| {
        let film = film_of(text, &Overrides { crop: Some(crops(&[c])[0]), ..Default::default() });
        let p = dir.join(name);
        write_exr(&p, &film, false).unwrap();
        p
    };
    let left = write("left.exr", [0, 0, 12, 18], SCENE);
    let right = write("right.exr", [12, 0, 24, 18], SCENE);
    let wide = write("wide.exr", [10, 0, 24, 18], SCENE);
    let narrow = write("narrow.exr", [13, 0, 24, 18], SCENE);
    let other = write("other.exr", [12, 0, 24, 18], &SCENE.replace("seed = 7", "seed = 8"));
    let out = dir.join("out.exr");
    let err = |inputs: &[&PathBuf]| {
        let v: Vec<PathBuf> = inputs.iter().map(|p| p.to_path_buf()).collect();
        let e = merge(&v, &out).unwrap_err();
        assert!(!out.exists(), "a refused merge leaves no output: {e}");
        e
    };
    let e = err(&[&left, &wide]);
    assert!(e.contains("wide.exr") && e.contains("overlaps") && e.contains("left.exr"), "{e}");
    let e = err(&[&left, &narrow]);
    assert!(e.contains("uncovered") && e.contains("12,0"), "{e}");
    let e = err(&[&left, &other]);
    assert!(e.contains("other.exr") && e.contains("another render"), "{e}");
    let e = err(&[]);
    assert!(e.contains("no crops"), "{e}");
    let not_exr = dir.join("not.exr");
    std::fs::write(&not_exr, b"not an image").unwrap();
    let e = err(&[&left, &not_exr]);
    assert!(e.contains("not.exr"), "{e}");
    merge(&[left, right], &out).unwrap();
}

#[test]
fn bad_crops_are_scene_errors() {
    let at = |c: [u32; 4], extra: &str| {
        let text = SCENE.replace("[camera]", &format!("{extra}\n[camera]"));
        let ov = Overrides { crop: Some(crops(&[c])[0]), ..Default::default() };
        parse(Path::new("crops.toml"), &text, &ov).map(|_| ()).unwrap_err()
    };
    let e = at([0, 0, 25, 18], "");
    assert_eq!(e.key.as_deref(), Some("--crop"));
    assert!(e.message.contains("outside the 24x18 image"), "{e}");
    let e = at([0, 0, 24, 19], "");
    assert!(e.message.contains("outside"), "{e}");
    let e = at([0, 0, 8, 8], "target_error = 0.05");
    assert!(e.message.contains("fixed sample count"), "{e}");
}

/// A dense 8^3 density field of constant `value` over [-1, 1] x [0, 2] x
/// [-1, 1].
fn density(value: f64) -> Field {
    let b = Box3i::from_res([8, 8, 8]);
    let mut d = DenseField::zeros(b, b, 1, Precision::F32).unwrap();
    for k in 0..8 {
        for j in 0..8 {
            for i in 0..8 {
                d.set_voxel([i, j, k], 0, value).unwrap();
            }
        }
    }
    let m = Mapping::world_box(DVec3::new(-1.0, 0.0, -1.0), DVec3::new(1.0, 2.0, 1.0)).unwrap();
    Field::new("density", "density", m, FieldData::Dense(d))
}

fn sequence_scene(file: &str, frame_line: &str) -> String {
    format!(
        r#"
[render]
resolution = [16, 12]
spp = 2
{frame_line}
[camera]
position = [0, 1, 5]
look_at = [0, 1, 0]
fov = 40
[[lights]]
type = "distant"
direction = [0.3, -1, 0.2]
irradiance = 3
[[volumes]]
shader = "root_volume"
file = "{file}"
"#
    )
}

#[test]
fn a_sequence_reads_each_frames_own_files() {
    let dir = tmp("frames");
    for (frame, value) in [(1, 0.5), (2, 2.0), (3, 6.0)] {
        f3d::write(dir.join(format!("smoke.{frame:04}.f3d")), &[&density(value)]).unwrap();
    }
    let scene = dir.join("shot.toml");
    std::fs::write(&scene, sequence_scene("smoke.$F4.f3d", "")).unwrap();
    let mut means = Vec::new();
    for frame in 1..=3 {
        let seq = load(&scene, &Overrides { frame: Some(frame), ..Default::default() }).unwrap();
        assert_eq!(seq.settings.frame, Some(frame));
        let one = dir.join(format!("frame{frame}.toml"));
        std::fs::write(&one, sequence_scene(&format!("smoke.{frame:04}.f3d"), "")).unwrap();
        let single = load(&one, &Overrides::default()).unwrap();
        let a = render(&seq, &Silent, &AtomicBool::new(false)).unwrap().0;
        let b = render(&single, &Silent, &AtomicBool::new(false)).unwrap().0;
        let same = a
            .channels()
            .iter()
            .zip(b.channels())
            .all(|((_, x), (_, y))| x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits()));
        assert!(same, "frame {frame} of the sequence renders as the single-frame scene");
        means.push(a.mean_rgb()[1]);
    }
    assert!(means[0] != means[1] && means[1] != means[2], "each frame reads its own density: {means:?}");
    // `[render] frame` in the file does the same as --frame.
    std::fs::write(&scene, sequence_scene("smoke.####.f3d", "frame = 2")).unwrap();
    let by_file = load(&scene, &Overrides::default()).unwrap();
    assert_eq!(by_file.settings.frame, Some(2));
    // A missing frame names the frame and the resolved path.
    let e = load(&scene, &Overrides { frame: Some(4), ..Default::default() }).map(|_| ()).unwrap_err();
    assert!(e.message.contains("frame 4") && e.message.contains("smoke.0004.f3d"), "{e}");
    assert_eq!(e.key.as_deref(), Some("file"));
    // Tokens without a frame, and a bad token, are located errors.
    std::fs::write(&scene, sequence_scene("smoke.$F4.f3d", "")).unwrap();
    let e = load(&scene, &Overrides::default()).map(|_| ()).unwrap_err();
    assert!(e.message.contains("no frame is set") && e.line.is_some(), "{e}");
    std::fs::write(&scene, sequence_scene("smoke.$F9.f3d", "frame = 1")).unwrap();
    let e = load(&scene, &Overrides::default()).map(|_| ()).unwrap_err();
    assert!(e.message.contains("`$F9`"), "{e}");
}

#[test]
fn output_paths_take_frame_tokens() {
    let dir = tmp("outputs");
    f3d::write(dir.join("smoke.0005.f3d"), &[&density(1.0)]).unwrap();
    let scene = dir.join("shot.toml");
    let text =
        sequence_scene("smoke.$F4.f3d", "") + "[output]\nexr = \"out/shot.$F4.exr\"\npng = \"shot.#.png\"\n";
    std::fs::write(&scene, text).unwrap();
    let s = load(&scene, &Overrides { frame: Some(5), ..Default::default() }).unwrap();
    assert_eq!(s.settings.exr.as_deref(), Some(dir.join("out/shot.0005.exr").as_path()));
    assert_eq!(s.settings.png.as_deref(), Some(dir.join("shot.5.png").as_path()));
    let ov = Overrides { frame: Some(5), output: Some(dir.join("cli.$F3.exr")), ..Default::default() };
    let s = load(&scene, &ov).unwrap();
    assert_eq!(s.settings.exr.as_deref(), Some(dir.join("cli.005.exr").as_path()));
}
