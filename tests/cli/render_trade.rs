//! `nimbus render` with error estimates, adaptive sampling, time limits
//! and quality presets, end to end.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nimbus_runtime::output::read_exr_channels;

fn nimbus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).args(args).output().expect("run nimbus")
}

fn scene_copy(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nimbus-cli-trade-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("fog_box.toml");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(repo.join("examples/fog_box.toml"), &scene).unwrap();
    scene
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn channel<'a>(ch: &'a [(String, Vec<f32>)], name: &str) -> &'a [f32] {
    &ch.iter().find(|c| c.0 == name).unwrap_or_else(|| panic!("no channel {name}")).1
}

#[test]
fn time_limited_render_writes_a_complete_image_with_error_channels() {
    let scene = scene_copy("time");
    let out = scene.with_file_name("t.exr");
    let o = nimbus(&[
        "render",
        scene.to_str().unwrap(),
        "--res",
        "16x12",
        "--time-limit",
        "0.000001",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("stopped by the time limit"), "{err}");
    assert!(err.contains("rel. RMSE"), "{err}");
    let (w, h, ch) = read_exr_channels(&out).unwrap();
    assert_eq!((w, h), (16, 12));
    // The first pass always completes: every pixel has its one sample.
    assert!(channel(&ch, "sample_count").iter().all(|&n| n == 1.0));
    for c in ["error.R", "error.G", "error.B"] {
        // One sample has no variance estimate: the AOV reads 0.
        assert!(channel(&ch, c).iter().all(|&e| e == 0.0), "{c}");
    }
}

#[test]
fn adaptive_render_varies_sample_counts_and_reports_the_error() {
    let scene = scene_copy("adaptive");
    let out = scene.with_file_name("a.exr");
    let o = nimbus(&[
        "render",
        scene.to_str().unwrap(),
        "--res",
        "16x12",
        "--target-error",
        "0.2",
        "--min-spp",
        "4",
        "--max-spp",
        "64",
        "--plain",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("adaptive to 20% rel. error, 4..64 spp"), "{err}");
    assert!(err.contains("pixels reached the target"), "{err}");
    let (_, _, ch) = read_exr_channels(&out).unwrap();
    let n = channel(&ch, "sample_count");
    assert!(n.iter().all(|&c| (4.0..=64.0).contains(&c)));
    assert!(n.iter().any(|&c| c > 4.0), "some pixel needed more than min_spp");
    let e = channel(&ch, "error.G");
    assert!(e.iter().all(|v| v.is_finite() && *v >= 0.0) && e.iter().any(|&v| v > 0.0));
}

#[test]
fn quality_presets_are_named_and_checked() {
    let scene = scene_copy("quality");
    let o = nimbus(&["render", scene.to_str().unwrap(), "--quality", "best", "-q"]);
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(err.contains("unknown quality `best` (expected preview, draft, production, reference)"), "{err}");
    let out = scene.with_file_name("q.exr");
    let o = nimbus(&[
        "render",
        scene.to_str().unwrap(),
        "--res",
        "8x6",
        "--quality",
        "preview",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("4 spp, quality preview"), "{}", text(&o.stderr));
    let (_, _, ch) = read_exr_channels(&out).unwrap();
    assert!(channel(&ch, "sample_count").iter().all(|&n| n == 4.0));
}
