//! Scene files end to end: determinism across thread counts, AOVs summing
//! to the beauty, overrides, and the error suite for bad input (messages
//! checked in full, including file and line).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use nimbus_runtime::build::{Overrides, load, parse};
use nimbus_runtime::output::{read_exr_channels, write_exr};
use nimbus_runtime::render::{Silent, render};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nimbus_render_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn example() -> PathBuf {
    nimbus_tests::examples().join("fog_box.toml")
}

fn small(threads: usize) -> Overrides {
    Overrides { spp: Some(2), resolution: Some((24, 16)), threads: Some(threads), ..Default::default() }
}

/// The shipped example renders identically (byte for byte in the EXR) at 1
/// and 2 threads.
#[test]
fn example_is_deterministic_across_threads() {
    let dir = tmpdir("det");
    let mut files = Vec::new();
    for threads in [1, 2] {
        let mut sc = load(&example(), &small(threads)).unwrap();
        sc.settings.tile_size = 5; // ragged tiles on purpose
        let (film, stats) = render(&sc, &Silent, &AtomicBool::new(false)).unwrap();
        assert!(!stats.interrupted && stats.samples == 24 * 16 * 2);
        let p = dir.join(format!("t{threads}.exr"));
        write_exr(&p, &film, false).unwrap();
        files.push(std::fs::read(&p).unwrap());
    }
    assert!(files[0] == files[1], "EXRs differ between 1 and 2 threads");
}

/// The AOVs partition the beauty; alpha is in [0, 1]; sample_count is spp.
#[test]
fn aovs_sum_to_beauty() {
    let sc = load(&example(), &small(2)).unwrap();
    let (film, _) = render(&sc, &Silent, &AtomicBool::new(false)).unwrap();
    let dir = tmpdir("aov");
    let p = dir.join("aov.exr");
    write_exr(&p, &film, true).unwrap();
    let (w, h, ch) = read_exr_channels(&p).unwrap();
    assert_eq!((w, h), (24, 16));
    let get = |n: &str| &ch.iter().find(|c| c.0 == n).unwrap_or_else(|| panic!("no channel {n}")).1;
    for c in ["R", "G", "B"] {
        let beauty = get(c);
        let parts: Vec<&Vec<f32>> = ["surfaces", "volume_direct", "volume_indirect", "emission"]
            .iter()
            .map(|a| get(&format!("{a}.{c}")))
            .collect();
        for i in 0..w * h {
            let s: f32 = parts.iter().map(|p| p[i]).sum();
            // f16 channels: relative precision 2^-11 per term.
            assert!(
                (s - beauty[i]).abs() <= 4e-3 * beauty[i].abs().max(1e-3),
                "pixel {i} {c}: {s} vs {}",
                beauty[i]
            );
        }
    }
    assert!(get("A").iter().all(|a| (0.0..=1.0).contains(a)));
    assert!(get("sample_count").iter().all(|&n| n == 2.0));
    let r = get("R");
    assert!(r.iter().sum::<f32>() > 0.0, "example renders black");
}

/// `--set` changes a nested key, including inside an array of tables.
#[test]
fn set_overrides_apply() {
    let ov = Overrides {
        set: vec!["render.spp=7".into(), "lights.2.intensity=[9, 8, 7]".into()],
        ..Default::default()
    };
    let sc = load(&example(), &ov).unwrap();
    assert_eq!(sc.settings.spp, 7);
    match &sc.lights[2] {
        nimbus_runtime::lights::Light::Point { intensity, .. } => {
            assert_eq!(intensity.to_array(), [9.0, 8.0, 7.0])
        }
        other => panic!("expected the point light, got {other:?}"),
    }
    let err =
        load(&example(), &Overrides { set: vec!["render.spp=-1".into()], ..Default::default() }).unwrap_err();
    assert_eq!(
        err.to_string().split(": ").skip(1).collect::<Vec<_>>().join(": "),
        "key `spp`: must be between 1 and 65536, got -1"
    );
}

const GOOD: &str = r#"[render]
resolution = [8, 8]
spp = 4

[camera]
position = [0, 1, 5]
look_at = [0, 0, 0]
"#;

fn err_of(text: &str) -> String {
    let path = Path::new("/scenes/bad.toml");
    parse(path, text, &Overrides::default()).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn good_scene_parses() {
    let sc = parse(Path::new("/scenes/good.toml"), GOOD, &Overrides::default()).unwrap();
    assert_eq!((sc.settings.width, sc.settings.height, sc.settings.spp), (8, 8, 4));
}

#[test]
fn error_unknown_key() {
    let e = err_of(&GOOD.replace("spp = 4", "spp = 4\nsamples = 9"));
    assert!(
        e.starts_with("/scenes/bad.toml:4: key `samples`: unknown field `samples`, expected one of"),
        "{e}"
    );
}

#[test]
fn error_wrong_type() {
    let e = err_of(&GOOD.replace("spp = 4", "spp = \"four\""));
    assert!(
        e.starts_with("/scenes/bad.toml:3: key `spp`: invalid type: string \"four\", expected i64"),
        "{e}"
    );
}

#[test]
fn error_negative_spp() {
    assert_eq!(
        err_of(&GOOD.replace("spp = 4", "spp = -4")),
        "/scenes/bad.toml:3: key `spp`: must be between 1 and 65536, got -4"
    );
}

#[test]
fn error_zero_size_image() {
    assert_eq!(
        err_of(&GOOD.replace("[8, 8]", "[0, 8]")),
        "/scenes/bad.toml:2: key `resolution`: image size must be between 1x1 and 65536x65536, got 0x8"
    );
}

#[test]
fn error_degenerate_camera() {
    assert_eq!(
        err_of(&GOOD.replace("look_at = [0, 0, 0]", "look_at = [0, 1, 5]")),
        "/scenes/bad.toml:7: key `look_at`: degenerate camera: look_at equals position"
    );
    assert_eq!(
        err_of(&format!("{GOOD}up = [0, 0, -2]\n").replace("position = [0, 1, 5]", "position = [0, 0, 5]")),
        "/scenes/bad.toml:8: key `up`: degenerate camera: up is zero or parallel to the view direction"
    );
}

#[test]
fn error_missing_file() {
    let dir = tmpdir("missing");
    let path = dir.join("scene.toml");
    std::fs::write(&path, format!("{GOOD}\n[[surfaces]]\ntype = \"mesh\"\nfile = \"nope.obj\"\n")).unwrap();
    let e = load(&path, &Overrides::default()).unwrap_err().to_string();
    assert_eq!(
        e,
        format!("{}:11: key `file`: file not found: {}", path.display(), dir.join("nope.obj").display())
    );
    let e = load(&dir.join("absent.toml"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: cannot read scene file:", dir.join("absent.toml").display())), "{e}");
}

#[test]
fn error_key_not_for_this_type() {
    let e = err_of(&format!("{GOOD}\n[[lights]]\ntype = \"point\"\nposition = [0, 1, 0]\nradius = 2\n"));
    assert_eq!(
        e,
        "/scenes/bad.toml:12: key `radius`: does not apply to a point light (allowed: position, intensity)"
    );
}

#[test]
fn error_missing_group_file() {
    // (A library group's name, such as `smoke.group`, finds the library's
    // group when no file of that name is beside the scene.)
    let e = err_of(&format!(
        "{GOOD}\n[[volumes]]\ngroup = \"my_smoke.group\"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n"
    ));
    assert_eq!(e, "/scenes/bad.toml:10: key `group`: file not found: /scenes/my_smoke.group");
}

#[test]
fn error_missing_camera_and_bad_toml() {
    assert_eq!(err_of("[render]\nspp = 4\n"), "/scenes/bad.toml: key `camera`: missing [camera] table");
    let e = err_of("[render\nspp = 4\n");
    assert!(e.starts_with("/scenes/bad.toml:1: "), "{e}");
}

/// OBJ meshes load (relative to the scene file) and render as surfaces.
#[test]
fn obj_mesh_loads() {
    let dir = tmpdir("obj");
    std::fs::write(dir.join("quad.obj"), "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 2 3 4\n").unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, format!("{GOOD}\n[[surfaces]]\ntype = \"mesh\"\nfile = \"quad.obj\"\nscale = 2\n"))
        .unwrap();
    let sc = load(&path, &Overrides::default()).unwrap();
    assert_eq!(sc.shapes.len(), 2);
    std::fs::write(dir.join("bad.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    std::fs::write(&path, format!("{GOOD}\n[[surfaces]]\ntype = \"mesh\"\nfile = \"bad.obj\"\n")).unwrap();
    let e = load(&path, &Overrides::default()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:11: key `file`: ", path.display())), "{e}");
}

/// An inline mesh (`points`, `triangles`) renders bit for bit as the OBJ
/// file of the same faces (a quad as two triangles, plus a zero-area one
/// that both drop), under `translate` and `scale`.
#[test]
fn inline_mesh_renders_as_the_obj_file() {
    let dir = tmpdir("inline");
    std::fs::write(
        dir.join("quad.obj"),
        "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1.5\nv 0.5 0.25 0\nf 1 2 3\nf 1 3 4\nf 1 1 2\nf 2 5 3\n",
    )
    .unwrap();
    let lit = "[[lights]]\ntype = \"distant\"\ndirection = [0.3, 1, 0.2]\nirradiance = 2\n";
    let keys = "translate = [0.25, -0.5, 0]\nscale = 0.75\nalbedo = [0.5, 0.6, 0.7]\n";
    let obj = format!("{GOOD}\n{lit}[[surfaces]]\ntype = \"mesh\"\nfile = \"quad.obj\"\n{keys}");
    let inline = format!(
        "{GOOD}\n{lit}[[surfaces]]\ntype = \"mesh\"\n\
         points = [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1.5], [0.5, 0.25, 0]]\n\
         triangles = [[0, 1, 2], [0, 2, 3], [0, 0, 1], [1, 4, 2]]\n{keys}"
    );
    let film = |text: &str| {
        let sc =
            parse(&dir.join("scene.toml"), text, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(sc.shapes.len(), 3, "the zero-area triangle is dropped");
        render(&sc, &Silent, &AtomicBool::new(false)).unwrap().0
    };
    let (a, b) = (film(&obj), film(&inline));
    assert!(a.mean_rgb()[1] > 0.0);
    for ((n, av), (_, bv)) in a.channels().iter().zip(&b.channels()) {
        assert!(av.iter().zip(bv).all(|(x, y)| x.to_bits() == y.to_bits()), "channel {n}");
    }
}

#[test]
fn inline_mesh_errors_name_the_key() {
    let mesh = |keys: &str| format!("{GOOD}\n[[surfaces]]\ntype = \"mesh\"\n{keys}");
    let pts = "points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]";
    let cases = [
        (
            format!("{pts}\ntriangles = [[0, 1, 3]]"),
            "triangles",
            "triangle 0 has index 3, out of range: there are 3 points",
        ),
        (format!("{pts}\ntriangles = [[0, 1, 2], [2, -1, 0]]"), "triangles", "triangle 1 has index -1"),
        (format!("{pts}\ntriangles = []"), "triangles", "at least one triangle"),
        (format!("{pts}\ntriangles = [[0, 0, 1]]"), "triangles", "zero area"),
        (
            "points = [[0, 0, 0], [1, nan, 0], [0, 1, 0]]\ntriangles = [[0, 1, 2]]".into(),
            "points",
            "point 1 is not finite",
        ),
        (pts.to_string(), "triangles", "missing for an inline mesh"),
        ("triangles = [[0, 1, 2]]".into(), "points", "missing for an inline mesh"),
        (format!("file = \"m.obj\"\n{pts}\ntriangles = [[0, 1, 2]]"), "points", "either `file` or `points`"),
        (String::new(), "file", "or give `points` and `triangles`"),
    ];
    for (keys, key, words) in cases {
        let text = mesh(&keys);
        let e = err_of(&text);
        let line = text.lines().position(|l| l.starts_with(&format!("{key} ="))).map_or(9, |l| l + 1);
        assert!(e.starts_with(&format!("/scenes/bad.toml:{line}: key `{key}`: ")), "{keys}: {e}");
        assert!(e.contains(words), "{keys}: {e}");
    }
    // Points on a sphere are not a mesh's.
    let e =
        err_of(&format!("{GOOD}\n[[surfaces]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n{pts}\n"));
    assert!(e.contains("key `points`: does not apply to a sphere"), "{e}");
}

/// A textured sky loads from an EXR next to the scene (rotation, scale),
/// and its radiance is what the camera sees in the texel's direction.
#[test]
fn sky_texture_loads_from_exr() {
    use exr::prelude::*;
    let dir = tmpdir("sky");
    // 8x4 lat-long: every texel (r, g, b) = (col, row, 1).
    write_rgb_file(dir.join("sky.exr"), 8, 4, |x, y| (x as f32, y as f32, 1.0f32)).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, format!("{GOOD}\n[[lights]]\ntype = \"sky\"\ntexture = \"sky.exr\"\nscale = 2\n"))
        .unwrap();
    let sc = load(&path, &Overrides::default()).unwrap();
    let nimbus_runtime::lights::Light::Sky(sky) = &sc.lights[0] else { panic!("expected a sky") };
    // Straight up is row 0; towards -Z (phi = 0) is column 0, towards +X
    // (phi = pi/2) column 2.
    let up_ish = glam::Vec3::new(0.0, 0.95, -0.3122499).normalize();
    assert_eq!(sky.le(up_ish).to_array(), [0.0, 0.0, 2.0]);
    let px = glam::Vec3::new(1.0, -0.1, 0.0).normalize();
    assert_eq!(sky.le(px).to_array(), [4.0, 4.0, 2.0]);
    // A missing texture is an error naming the line.
    std::fs::write(&path, format!("{GOOD}\n[[lights]]\ntype = \"sky\"\ntexture = \"nope.exr\"\n")).unwrap();
    let e = load(&path, &Overrides::default()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:11: key `texture`: file not found", path.display())), "{e}");
    // A corrupt one too.
    std::fs::write(dir.join("bad.exr"), b"not an exr").unwrap();
    std::fs::write(&path, format!("{GOOD}\n[[lights]]\ntype = \"sky\"\ntexture = \"bad.exr\"\n")).unwrap();
    let e = load(&path, &Overrides::default()).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:11: key `texture`: ", path.display()))
            && e.contains("cannot read sky texture"),
        "{e}"
    );
}

/// A cancelled render returns at once with nothing done, and says so.
#[test]
fn cancelled_render_reports_interrupted() {
    let sc = load(&example(), &small(1)).unwrap();
    let (film, stats) = render(&sc, &Silent, &AtomicBool::new(true)).unwrap();
    assert!(stats.interrupted && stats.tiles_done == 0 && stats.samples == 0);
    assert!(film.channels().iter().find(|c| c.0 == "sample_count").unwrap().1.iter().all(|&n| n == 0.0));
}

/// Writing to a directory that does not exist fails cleanly and leaves no
/// temporary file behind.
#[test]
fn failed_write_leaves_nothing() {
    let film = nimbus_runtime::film::Film::new(2, 2);
    let dir = tmpdir("nowrite");
    let target = dir.join("missing_dir").join("x.exr");
    let e = write_exr(&target, &film, false).unwrap_err();
    assert!(e.contains("x.exr"), "{e}");
    assert!(!target.exists());
    assert!(std::fs::read_dir(&dir).unwrap().next().is_none(), "leftover files in {}", dir.display());
}
