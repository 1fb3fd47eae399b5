//! `nimbus render --preview` end to end: preview-named outputs beside the
//! scene, no temporary files left, what preview chose in the summary, and
//! a coarse-field render close to the full-resolution fields' render.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nimbus_runtime::output::read_exr_channels;

fn nimbus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).args(args).output().expect("run nimbus")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// examples/cloud64.toml and its density file in a fresh folder.
fn cloud64_copy(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nimbus-cli-preview-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("data")).unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    std::fs::copy(repo.join("cloud64.toml"), dir.join("cloud64.toml")).unwrap();
    std::fs::copy(repo.join("data/cloud64_density.vdb"), dir.join("data/cloud64_density.vdb")).unwrap();
    dir.join("cloud64.toml")
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Mean of the beauty's R, G and B over the image.
fn mean_rgb(path: &Path) -> [f64; 3] {
    let (w, h, ch) = read_exr_channels(path).unwrap();
    let n = (w * h) as f64;
    ["R", "G", "B"].map(|c| {
        let v = &ch.iter().find(|x| x.0 == c).unwrap_or_else(|| panic!("no channel {c}")).1;
        v.iter().map(|&x| f64::from(x)).sum::<f64>() / n
    })
}

#[test]
fn preview_writes_preview_named_outputs_and_says_what_it_chose() {
    let scene = cloud64_copy("names");
    let dir = scene.parent().unwrap();
    // --res wins over the preview's own size (the file's 256x256 scaled to 160).
    let o = nimbus(&["render", scene.to_str().unwrap(), "--preview", "--res", "96x64", "-q"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    // 96 px at 2.5 units: 0.0035 per pixel against 1/64 voxels: level 0.
    assert!(err.contains("preview: 96x64, 4 spp, fields: density level 0 (80x72x72)"), "{err}");
    assert_eq!(files(dir), ["cloud64.preview.exr", "cloud64.preview.png", "cloud64.toml", "data"], "{err}");
    let (w, h, _) = read_exr_channels(&dir.join("cloud64.preview.exr")).unwrap();
    assert_eq!((w, h), (96, 64));
    // An explicit level and -o win over what preview picks.
    let out = dir.join("mine.exr");
    let o = nimbus(&[
        "render",
        scene.to_str().unwrap(),
        "--preview",
        "--res",
        "32x32",
        "--field-level",
        "2",
        "--spp",
        "2",
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("preview: 32x32, 2 spp, fields: density level 2 (20x18x18)"),
        "{}",
        text(&o.stderr)
    );
    assert!(out.is_file());
    assert!(dir.join("cloud64.preview.png").is_file(), "the png output keeps the preview name");
    assert!(!files(dir).iter().any(|f| f.contains("tmp") || f.starts_with('.')), "{:?}", files(dir));
    let _ = std::fs::remove_dir_all(dir);
}

/// At the preview resolution, the preview (level 1 fields, 16 spp) and the
/// full render (stored fields, 16 spp, the scene's own settings) have
/// image means within TOLERANCE of each other. Measured: see the report in
/// the README's --preview section; the tolerance covers the coarse fields'
/// bias (a box filter keeps the mean density, not the transmittance) plus
/// 4.5 standard errors of the two means.
#[test]
fn a_coarse_preview_keeps_the_image_mean() {
    const TOLERANCE: f64 = 0.04;
    let scene = cloud64_copy("mean");
    let dir = scene.parent().unwrap();
    let (full, prev) = (dir.join("full.exr"), dir.join("preview.exr"));
    let common = ["--res", "64x64", "--spp", "16", "-q"];
    let o =
        nimbus(&[&["render", scene.to_str().unwrap(), "-o", full.to_str().unwrap()], &common[..]].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = nimbus(
        &[
            &[
                "render",
                scene.to_str().unwrap(),
                "--preview",
                "--field-level",
                "1",
                "-o",
                prev.to_str().unwrap(),
            ],
            &common[..],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("density level 1 (40x36x36)"), "{}", text(&o.stderr));
    let (a, b) = (mean_rgb(&full), mean_rgb(&prev));
    for c in 0..3 {
        let rel = (b[c] - a[c]).abs() / a[c];
        assert!(rel < TOLERANCE, "channel {c}: preview mean {} vs full {} ({:.2}%)", b[c], a[c], 100.0 * rel);
    }
    let _ = std::fs::remove_dir_all(dir);
}
