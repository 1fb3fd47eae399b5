//! The commands a TD runs (check, info, render, merge, ...), their exit
//! codes, and what they print.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn nimbus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).args(args).output().expect("run nimbus")
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `shared/reference`, found by walking up from the repository (it sits
/// beside the checkout, on developer machines and in CI alike).
fn reference() -> PathBuf {
    let mut dir = repo();
    loop {
        let cand = dir.join("shared/reference");
        if cand.is_dir() {
            return cand;
        }
        let cand = dir.join("../shared/reference");
        if cand.is_dir() {
            return cand;
        }
        assert!(dir.pop(), "shared/reference not found above {}", repo().display());
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nimbus-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn check_accepts_the_whole_shader_library() {
    let lib = repo().join("shaders/lib");
    let mut files: Vec<String> = std::fs::read_dir(&lib)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .map(|p| p.display().to_string())
        .collect();
    files.sort();
    assert!(files.len() >= 10, "the library has {} shaders", files.len());
    let mut args = vec!["check"];
    args.extend(files.iter().map(|s| s.as_str()));
    let out = nimbus(&args);
    assert!(out.status.success(), "stderr:\n{}", text(&out.stderr));
    assert_eq!(text(&out.stderr), "");
}

#[test]
fn check_reports_located_errors_and_exits_1() {
    let dir = temp_dir("check");
    let file = dir.join("bad.osl");
    std::fs::write(&file, "volume v(float d = 1)\n{\n    float x = d + \"a\";\n    Ci = foo(d);\n}\n")
        .unwrap();
    let out = nimbus(&["check", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    // Both errors, each at its line and column, and a count per file.
    assert!(err.contains("error: cannot apply `+` to `float` and `string`"), "{err}");
    assert!(err.contains(&format!("{}:3:15", file.display())), "{err}");
    assert!(err.contains("error: cannot find function `foo`"), "{err}");
    assert!(err.contains(&format!("{}:4:10", file.display())), "{err}");
    assert!(err.contains("bad.osl: 2 errors"), "{err}");
}

#[test]
fn check_of_a_missing_file_names_it() {
    let out = nimbus(&["check", "/nonexistent/nope.osl"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("/nonexistent/nope.osl"), "{}", text(&out.stderr));
}

#[test]
fn check_resolves_includes_from_the_library_and_dumps_ir() {
    let dir = temp_dir("include");
    let file = dir.join("uses_stdosl.osl");
    std::fs::write(
        &file,
        "#include \"stdosl.h\"\nshader s(float a = 1, output float o = 0)\n{\n    o = a * M_PI;\n}\n",
    )
    .unwrap();
    let out = nimbus(&["check", "--dump-ir", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let ir = text(&out.stdout);
    assert!(ir.contains("shader") && ir.contains("arg a0 a: float"), "{ir}");
    assert!(ir.contains("mul"), "{ir}");
}

#[test]
fn check_includes_stdosl_implicitly_as_oslc_does() {
    let dir = temp_dir("implicit");
    let file = dir.join("no_include.osl");
    std::fs::write(&file, "shader s(output float o = 0)\n{\n    o = M_PI;\n}\n").unwrap();
    let out = nimbus(&["check", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

#[test]
fn info_describes_the_reference_vdb_as_json() {
    let vdb = reference().join("cloud64/density_64.vdb");
    let out = nimbus(&["info", "--json", vdb.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("info --json prints JSON");
    let field = &v.as_array().expect("an array of fields")[0];
    assert_eq!(field["name"], "density");
    assert_eq!(field["kind"], "sparse");
    assert_eq!(field["components"], 1);
    // The grid's active voxels, as OpenVDB stored them.
    assert_eq!(field["active_voxels"], 41702);
}

#[test]
fn info_on_a_corrupt_file_is_an_error_not_a_panic() {
    let dir = temp_dir("info");
    let file = dir.join("broken.vdb");
    let mut bytes = std::fs::read(reference().join("cloud64/density_64.vdb")).unwrap();
    bytes.truncate(100);
    std::fs::write(&file, &bytes).unwrap();
    let out = nimbus(&["info", file.to_str().unwrap()]);
    assert!(!out.status.success());
    assert_ne!(out.status.code(), Some(101), "panicked: {}", text(&out.stderr));
    assert!(text(&out.stderr).contains("broken.vdb"), "{}", text(&out.stderr));
}

/// Copies the shipped fog-box example into a temporary folder, so the
/// outputs it writes next to itself stay out of the source tree.
fn fog_box_copy(name: &str) -> PathBuf {
    let dir = temp_dir(name);
    let scene = dir.join("fog_box.toml");
    std::fs::copy(repo().join("examples/fog_box.toml"), &scene).unwrap();
    scene
}

fn render(scene: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["render", scene.to_str().unwrap(), "--res", "24x16", "--spp", "2", "-q"];
    args.extend_from_slice(extra);
    nimbus(&args)
}

#[test]
fn render_writes_the_same_exr_at_any_thread_count() {
    let scene = fog_box_copy("render");
    let dir = scene.parent().unwrap();
    let a = render(&scene, &["--threads", "1", "-o", dir.join("a.exr").to_str().unwrap()]);
    assert!(a.status.success(), "{}", text(&a.stderr));
    let b = render(&scene, &["--threads", "2", "-o", dir.join("b.exr").to_str().unwrap()]);
    assert!(b.status.success(), "{}", text(&b.stderr));
    let ea = std::fs::read(dir.join("a.exr")).unwrap();
    let eb = std::fs::read(dir.join("b.exr")).unwrap();
    assert!(ea.len() > 1000);
    assert!(ea == eb, "the EXRs differ between 1 and 2 threads");
    assert!(dir.join("fog_box.png").is_file());
}

#[test]
fn render_rejects_a_bad_scene_with_file_and_line() {
    let scene = fog_box_copy("badscene");
    let text_in = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, text_in.replacen("spp = 32", "spp = 32\nsamples_per_pixle = 4", 1)).unwrap();
    let out = render(&scene, &[]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(err.contains("fog_box.toml:"), "{err}");
    assert!(err.contains("samples_per_pixle"), "{err}");
    assert!(!scene.with_extension("exr").exists(), "no output on error");
}

#[test]
fn crops_rendered_apart_merge_into_the_whole_render() {
    let scene = fog_box_copy("crops");
    let dir = scene.parent().unwrap();
    let path = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let whole = render(&scene, &["-o", &path("whole.exr")]);
    assert!(whole.status.success(), "{}", text(&whole.stderr));
    for (name, crop) in [("top.exr", "0,0,24,5"), ("left.exr", "0,5,9,16"), ("right.exr", "9,5,24,16")] {
        let out = render(&scene, &["--crop", crop, "-o", &path(name)]);
        assert!(out.status.success(), "{crop}: {}", text(&out.stderr));
    }
    let out = nimbus(&[
        "merge",
        &path("left.exr"),
        &path("top.exr"),
        &path("right.exr"),
        "-o",
        &path("merged.exr"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("24x16 from 3 crops"), "{}", text(&out.stderr));
    let read = |n: &str| nimbus_runtime::output::read_exr(&dir.join(n)).unwrap();
    let (merged, full) = (read("merged.exr"), read("whole.exr"));
    assert_eq!(merged.window, full.window);
    for ((n, a, _), (m, b, _)) in merged.channels.iter().zip(&full.channels) {
        assert_eq!(n, m);
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "{n} differs");
    }
    // The summaries add up to the whole render's.
    let sum = |img: &nimbus_runtime::output::ExrImage| img.attrs["nimbus/render"].clone();
    let words =
        |s: String| s.split_whitespace().map(str::to_string).collect::<std::collections::BTreeSet<_>>();
    assert_eq!(words(sum(&merged)), words(sum(&full)));

    // Overlapping crops: exit 1, the files named, nothing written.
    let out = nimbus(&["merge", &path("top.exr"), &path("whole.exr"), "-o", &path("bad.exr")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("overlaps"), "{}", text(&out.stderr));
    assert!(!dir.join("bad.exr").exists());
    // A crop outside the image is a located error.
    let out = render(&scene, &["--crop", "0,0,25,4", "-o", &path("x.exr")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("outside the 24x16 image"), "{}", text(&out.stderr));
    assert!(!dir.join("x.exr").exists());
}

/// A dense 6^3 density field of constant `value` over [-1, 1]^3.
fn constant_density(value: f64) -> nimbus_runtime::field::Field {
    use nimbus_runtime::field::{Box3i, DenseField, Field, FieldData, Mapping, Precision};
    let b = Box3i::from_res([6, 6, 6]);
    let mut d = DenseField::zeros(b, b, 1, Precision::F32).unwrap();
    for k in 0..6 {
        for j in 0..6 {
            for i in 0..6 {
                d.set_voxel([i, j, k], 0, value).unwrap();
            }
        }
    }
    let m = Mapping::world_box(glam::DVec3::splat(-1.0), glam::DVec3::splat(1.0)).unwrap();
    Field::new("density", "density", m, FieldData::Dense(d))
}

/// A shot whose volume file changes per frame (`smoke.$F4.f3d`), frames
/// 1 to 3 on disk.
fn sequence_shot(name: &str) -> PathBuf {
    let dir = temp_dir(name);
    for (f, v) in [(1, 0.5), (2, 2.0), (3, 5.0)] {
        nimbus_runtime::io::f3d::write(dir.join(format!("smoke.{f:04}.f3d")), &[&constant_density(v)])
            .unwrap();
    }
    let scene = dir.join("shot.toml");
    std::fs::write(
        &scene,
        r#"
[render]
resolution = [20, 14]
spp = 2
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
fov = 40
[[lights]]
type = "distant"
direction = [0.3, -1, -0.2]
irradiance = 3
[[volumes]]
shader = "root_volume"
file = "smoke.$F4.f3d"
"#,
    )
    .unwrap();
    scene
}

fn channels_of(p: &Path) -> Vec<(String, Vec<f32>, bool)> {
    nimbus_runtime::output::read_exr(p).unwrap_or_else(|e| panic!("{e}")).channels
}

fn same_bits(a: &[(String, Vec<f32>, bool)], b: &[(String, Vec<f32>, bool)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|((n, x, _), (m, y, _))| n == m && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()))
}

#[test]
fn a_frame_range_renders_each_frame_as_a_single_frame_render() {
    let scene = sequence_shot("frames");
    let dir = scene.parent().unwrap();
    let s = scene.to_str().unwrap();
    let pattern = dir.join("seq.$F4.exr");
    let out = nimbus(&["render", s, "--frames", "1-3", "-q", "-o", pattern.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut means = Vec::new();
    for f in 1..=3 {
        let one = dir.join(format!("one{f}.exr"));
        let o = nimbus(&["render", s, "--frame", &f.to_string(), "-q", "-o", one.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let seq = channels_of(&dir.join(format!("seq.{f:04}.exr")));
        assert!(same_bits(&seq, &channels_of(&one)), "frame {f} differs from its single-frame render");
        means.push(seq[1].1.iter().sum::<f32>());
    }
    assert!(means[0] != means[1] && means[1] != means[2], "each frame reads its own file: {means:?}");
    // A missing frame: the others still render, the error names it, exit 1.
    let out = nimbus(&["render", s, "--frames", "2-4", "-q", "-o", dir.join("m.#.exr").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(
        err.contains("frame 4") && err.contains("smoke.0004.f3d") && err.contains("1 of 3 frames failed"),
        "{err}"
    );
    assert!(dir.join("m.2.exr").is_file() && dir.join("m.3.exr").is_file() && !dir.join("m.4.exr").exists());
    // An output without a frame token would be overwritten: refused.
    let out = nimbus(&["render", s, "--frames", "1-2", "-q", "-o", dir.join("same.exr").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("written by an earlier frame"), "{}", text(&out.stderr));
    // A bad range and a bad token are clear errors.
    let out = nimbus(&["render", s, "--frames", "3-1", "-q"]);
    assert!(text(&out.stderr).contains("ends before it starts"), "{}", text(&out.stderr));
    let out = nimbus(&["render", s, "--frame", "1", "-q", "-o", dir.join("bad.$F8.exr").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("`$F8`"), "{}", text(&out.stderr));
}

#[test]
fn printed_tasks_run_as_given_and_merge_into_the_whole_frames() {
    let scene = sequence_shot("tasks");
    let dir = scene.parent().unwrap();
    let s = scene.to_str().unwrap();
    let pattern = dir.join("shot.$F4.exr");
    let out = nimbus(&[
        "render",
        s,
        "--frames",
        "1-2",
        "--print-tasks",
        "--tiles",
        "3",
        "--spp",
        "3",
        "-o",
        pattern.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the tasks are JSON");
    let tasks = doc["tasks"].as_array().unwrap();
    let merges = doc["merges"].as_array().unwrap();
    assert_eq!((tasks.len(), merges.len()), (6, 2), "{doc}");
    let run = |cmd: &serde_json::Value| {
        let words: Vec<String> =
            cmd.as_array().unwrap().iter().map(|w| w.as_str().unwrap().to_string()).collect();
        assert!(words.iter().any(|w| w == "--spp"), "options pass through: {words:?}");
        let o = Command::new(&words[0]).args(&words[1..]).output().unwrap();
        assert!(o.status.success(), "{words:?}: {}", text(&o.stderr));
    };
    for t in tasks {
        run(&t["command"]);
    }
    for m in merges {
        let words: Vec<String> =
            m["command"].as_array().unwrap().iter().map(|w| w.as_str().unwrap().to_string()).collect();
        let o = Command::new(&words[0]).args(&words[1..]).output().unwrap();
        assert!(o.status.success(), "{words:?}: {}", text(&o.stderr));
    }
    for f in 1..=2 {
        let whole = dir.join(format!("whole{f}.exr"));
        let o = nimbus(&[
            "render",
            s,
            "--frame",
            &f.to_string(),
            "--spp",
            "3",
            "-q",
            "-o",
            whole.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let merged = dir.join(format!("shot.{f:04}.exr"));
        assert!(same_bits(&channels_of(&merged), &channels_of(&whole)), "frame {f}: merged tiles differ");
    }
}
