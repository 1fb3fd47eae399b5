//! Every example scene (`examples/*.toml`) renders at a tiny resolution
//! without NaN/Inf samples, at 1 and 2 threads identically, and its mean
//! RGB matches the stored expectation in `examples_expected.txt`.
//!
//! The expectations are this renderer's own output (deterministic for a
//! seed), so the tolerance only absorbs floating-point drift from
//! legitimate changes (reordered arithmetic, a different libm): 2% of each
//! channel, plus 1e-4. A bigger change is a real change in what the example
//! looks like; rerun with `NIMBUS_BLESS=1` and review the diff.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use nimbus_runtime::render::{Progress, render};
use nimbus_runtime::scene::{Overrides, load};

fn examples() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("examples/")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("toml"))
        .collect();
    v.sort();
    v
}

fn mean_of(scene: &Path, threads: usize) -> [f64; 3] {
    let ov =
        Overrides { spp: Some(4), resolution: Some((32, 24)), threads: Some(threads), ..Default::default() };
    let mut sc = load(scene, &ov).unwrap_or_else(|e| panic!("{}: {e}", scene.display()));
    // Never write the example's outputs from a test.
    sc.settings.exr = None;
    sc.settings.png = None;
    let (film, stats) = render(&sc, Progress::Quiet, &AtomicBool::new(false)).unwrap();
    assert_eq!(stats.nan_samples, 0, "{}: NaN/Inf samples", scene.display());
    assert_eq!(stats.samples, 32 * 24 * 4, "{}", scene.display());
    let m = film.mean_rgb();
    assert!(m.iter().all(|c| c.is_finite() && *c >= 0.0), "{}: {m:?}", scene.display());
    m
}

#[test]
fn every_example_renders_and_matches_its_expected_mean() {
    let expected_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/examples_expected.txt");
    let bless = std::env::var_os("NIMBUS_BLESS").is_some();
    let stored = std::fs::read_to_string(&expected_path).unwrap_or_default();
    let mut lines = Vec::new();
    let mut failures = Vec::new();
    let scenes = examples();
    // fog_box, cloud64, cloud64_ms, fog_bank and one per effect (fire, smoke, explosion, ash_cloud).
    assert!(scenes.len() >= 8, "{scenes:?}");
    for scene in &scenes {
        let name = scene.file_name().unwrap().to_str().unwrap().to_string();
        let m = mean_of(scene, 2);
        assert_eq!(m, mean_of(scene, 1), "{name}: differs between 1 and 2 threads");
        lines.push(format!("{name} {:.6} {:.6} {:.6}", m[0], m[1], m[2]));
        if bless {
            continue;
        }
        let Some(want) = stored.lines().find_map(|l| l.strip_prefix(&format!("{name} "))) else {
            failures.push(format!("{name}: no stored expectation (bless it)"));
            continue;
        };
        let want: Vec<f64> = want.split_whitespace().map(|x| x.parse().unwrap()).collect();
        for c in 0..3 {
            if (m[c] - want[c]).abs() > 0.02 * want[c].abs() + 1e-4 {
                failures.push(format!("{name} channel {c}: {} against stored {}", m[c], want[c]));
            }
        }
    }
    if bless {
        std::fs::write(&expected_path, lines.join("\n") + "\n").unwrap();
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
