//! Light groups (issue 30): `[[lights]] group` and `[[volumes]]
//! light_group` split the beauty into one RGB layer per group, and the
//! groups sum to the beauty.
//!
//! The sum is checked per pixel and channel with a relative tolerance of
//! [`ULPS`] f32 ulps of the beauty (every contribution is non-negative, so
//! the groups' sum differs from the beauty only by the order of the f32
//! additions along a path and of the f64 ones over its samples). The scene
//! has every contribution path: a point light (the ray estimator of
//! equiangular sampling), a sphere light (NEE and MIS-weighted hits), a
//! distant light and the sky (escapes), the multiple-scattering
//! approximation, two overlapping emitting volumes of different groups
//! inside a scattering fog of the default group (emission split by
//! volume, seen directly and through the media light), and an emissive
//! surface that is not a light (the default group). It is checked at 1 and
//! 2 threads, under tracking and decoupled marching, merged from crops, and
//! with adaptive sampling.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use nimbus_runtime::build::{Overrides, parse};
use nimbus_runtime::film::Film;
use nimbus_runtime::output::merge::merge;
use nimbus_runtime::output::{read_exr, write_exr};
use nimbus_runtime::render::{Silent, render};
use nimbus_runtime::settings::Crop;

/// The tolerance of the groups' sum, in f32 ulps of the beauty.
const ULPS: f32 = 16.0;

const SCENE: &str = r#"
[render]
resolution = [20, 14]
spp = 4
seed = 3
tile_size = 6
ms = "camera_indirect"
[camera]
position = [0, 1.2, 4]
look_at = [0, 0.5, 0]
fov = 50
[[lights]]
type = "point"
position = [-1.2, 2, 0.5]
intensity = 6
group = "key"
[[lights]]
type = "sphere"
center = [1.5, 2.5, 1]
radius = 0.3
radiance = 30
group = "rim"
[[lights]]
type = "distant"
direction = [0.3, -1, -0.2]
irradiance = 1.5
group = "key"
[[lights]]
type = "sky"
radiance = 0.2
group = "sky"
[[surfaces]]
type = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]
albedo = 0.5
[[surfaces]]
type = "sphere"
center = [-1.6, 0.3, -0.5]
radius = 0.25
emission = 3
[[volumes]]
shape = "box"
min = [-1, 0, -1]
max = [1, 1.2, 1]
sigma_s = 0.8
sigma_a = 0.1
[[volumes]]
shape = "sphere"
center = [0, 0.5, 0]
radius = 0.4
sigma_a = 1.0
emission = [4, 2, 0.5]
light_group = "fire"
[[volumes]]
shape = "sphere"
center = [0.3, 0.6, 0]
radius = 0.3
sigma_a = 0.5
emission = [0.5, 1, 3]
light_group = "embers"
"#;

const GROUPS: [&str; 6] = ["default", "key", "rim", "sky", "fire", "embers"];

fn film_of(text: &str, ov: &Overrides) -> Film {
    let scene = parse(Path::new("groups.toml"), text, ov).unwrap_or_else(|e| panic!("{e}"));
    render(&scene, &Silent, &AtomicBool::new(false)).unwrap().0
}

fn channel<'a>(ch: &'a [(String, Vec<f32>)], name: &str) -> &'a [f32] {
    &ch.iter().find(|c| c.0 == name).unwrap_or_else(|| panic!("no channel {name}")).1
}

/// Asserts the groups sum to the beauty in every pixel and channel;
/// returns the largest deviation in ulps of the beauty, and each group's
/// mean (all channels).
fn check_sum(ch: &[(String, Vec<f32>)], what: &str) -> (f32, Vec<f64>) {
    let mut worst = 0.0f32;
    let mut means = vec![0.0f64; GROUPS.len()];
    for c in ["R", "G", "B"] {
        let beauty = channel(ch, c);
        let groups: Vec<&[f32]> = GROUPS.iter().map(|g| channel(ch, &format!("light_{g}.{c}"))).collect();
        for (i, &b) in beauty.iter().enumerate() {
            let sum: f32 = groups.iter().map(|g| g[i]).sum();
            for (m, g) in means.iter_mut().zip(&groups) {
                *m += g[i] as f64;
            }
            let ulp = (b.abs().max(f32::MIN_POSITIVE)) * f32::EPSILON;
            let dev = (sum - b).abs() / ulp;
            worst = worst.max(dev);
            assert!(dev <= ULPS, "{what}: pixel {i} {c}: groups sum to {sum}, beauty {b} ({dev} ulps)");
        }
    }
    let n = (3 * channel(ch, "R").len()) as f64;
    (worst, means.iter().map(|m| m / n).collect())
}

#[test]
fn groups_sum_to_the_beauty_at_any_thread_count_and_method() {
    for method in ["tracking", "decoupled"] {
        let text = SCENE.replace("ms = ", &format!("method = \"{method}\"\nms = "));
        let mut first: Option<Vec<(String, Vec<f32>)>> = None;
        for threads in [1, 2] {
            let film = film_of(&text, &Overrides { threads: Some(threads), ..Default::default() });
            assert_eq!(film.light_groups, GROUPS, "groups in order of first appearance, default first");
            let ch = film.channels();
            let (worst, means) = check_sum(&ch, &format!("{method} at {threads} threads"));
            eprintln!("{method}, {threads} threads: worst {worst} ulps; group means {means:?}");
            for (g, m) in GROUPS.iter().zip(&means) {
                assert!(*m > 0.0, "{method}: group {g} gets light");
            }
            match &first {
                None => first = Some(ch),
                Some(f) => {
                    for ((n, a), (_, b)) in f.iter().zip(&ch) {
                        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "{method}: {n}");
                    }
                }
            }
        }
    }
}

#[test]
fn groups_survive_a_crop_merge_and_adaptive_sampling() {
    let dir = nimbus_tests::fresh_dir("light-groups-merge");
    let whole = film_of(SCENE, &Overrides::default());
    let whole_path = dir.join("whole.exr");
    write_exr(&whole_path, &whole, false).unwrap();
    let mut paths = Vec::new();
    for (i, [x0, y0, x1, y1]) in [[0, 0, 7, 14], [7, 0, 20, 5], [7, 5, 20, 14]].into_iter().enumerate() {
        let film = film_of(SCENE, &Overrides { crop: Some(Crop { x0, y0, x1, y1 }), ..Default::default() });
        let p = dir.join(format!("crop{i}.exr"));
        write_exr(&p, &film, false).unwrap();
        paths.push(p);
    }
    let out = dir.join("merged.exr");
    merge(&paths, &out).unwrap();
    let (merged, full) = (read_exr(&out).unwrap(), read_exr(&whole_path).unwrap());
    let names: Vec<&str> = merged.channels.iter().map(|c| c.0.as_str()).collect();
    assert!(names.contains(&"light_fire.G"), "{names:?}");
    for ((n, a, _), (m, b, _)) in merged.channels.iter().zip(&full.channels) {
        assert_eq!(n, m);
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "merged {n}");
    }
    let ch: Vec<(String, Vec<f32>)> = merged.channels.into_iter().map(|(n, v, _)| (n, v)).collect();
    let (worst, _) = check_sum(&ch, "merged crops");
    eprintln!("merged crops: worst {worst} ulps");

    let ov = Overrides { target_error: Some(0.2), min_spp: Some(4), max_spp: Some(32), ..Default::default() };
    let film = film_of(SCENE, &ov);
    let counts = channel(&film.channels(), "sample_count").to_vec();
    assert!(counts.iter().any(|&c| c != counts[0]), "adaptive sampling stopped pixels at different counts");
    let (worst, _) = check_sum(&film.channels(), "adaptive");
    eprintln!("adaptive: worst {worst} ulps");
}

#[test]
fn scenes_without_groups_write_no_group_layers() {
    let text: String = SCENE.lines().filter(|l| !l.contains("group =")).collect::<Vec<_>>().join("\n");
    let film = film_of(&text, &Overrides::default());
    assert!(film.light_groups.is_empty());
    let ch = film.channels();
    assert_eq!(ch.len(), 20, "R G B A, four AOVs, error, sample_count");
    assert!(ch.iter().all(|c| !c.0.starts_with("light_")));
    // Naming groups changes no beauty pixel (only the render id).
    let grouped = film_of(SCENE, &Overrides::default()).channels();
    for (a, b) in ch.iter().zip(&grouped) {
        assert_eq!(a.0, b.0);
        assert!(a.1.iter().zip(&b.1).all(|(x, y)| x.to_bits() == y.to_bits()), "{}", a.0);
    }
}

#[test]
fn bad_group_names_are_refused_naming_the_key() {
    let err = |text: &str| parse(Path::new("g.toml"), text, &Overrides::default()).unwrap_err().to_string();
    let e = err(&SCENE.replace("group = \"key\"", "group = \"key light\""));
    assert!(e.contains("group") && e.contains("key light") && e.contains("letters"), "{e}");
    let e = err(&SCENE.replace("light_group = \"fire\"", "light_group = \"\""));
    assert!(e.contains("light_group"), "{e}");
    let mut many = SCENE.to_string();
    for i in 0..16 {
        many += &format!("[[lights]]\ntype = \"point\"\nposition = [0, 3, 0]\ngroup = \"g{i}\"\n");
    }
    let e = err(&many);
    assert!(e.contains("group") && e.contains("at most 16"), "{e}");
}
