//! Every example scene (`examples/*.toml`) renders at a tiny resolution
//! without NaN/Inf samples, at 1 and 2 threads identically, and its mean
//! RGB matches the stored expectation in `examples_expected.txt`.
//!
//! A second, strict record, `examples_hashes.txt`, holds a hash of every
//! output channel's bits (beauty, alpha, AOVs, error, sample count) per
//! example. It pins the renderer's output exactly: a refactor that claims
//! to move code without changing behaviour (issue 21's layout) must leave
//! it untouched. A legitimate change to what an example renders changes
//! the hash too; bless both files with `NIMBUS_BLESS=1` and say in the
//! commit why the image changed.
//!
//! The expectations are this renderer's own output (deterministic for a
//! seed), so the tolerance only absorbs floating-point drift from
//! legitimate changes (reordered arithmetic, a different libm): 2% of each
//! channel, plus 1e-4. A bigger change is a real change in what the example
//! looks like; rerun with `NIMBUS_BLESS=1` and review the diff.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use nimbus_runtime::build::{Overrides, load};
use nimbus_runtime::render::{Silent, render};

fn examples() -> Vec<PathBuf> {
    let dir = nimbus_tests::examples();
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("examples/")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("toml"))
        .collect();
    v.sort();
    v
}

/// FNV-1a over every output channel's name and f32 bits, in
/// [`nimbus_runtime::film::Film::channels`] order.
fn hash_channels(channels: &[(String, Vec<f32>)]) -> u64 {
    let mut h = nimbus_tests::Fnv1a::new();
    for (name, values) in channels {
        h.write(name.as_bytes());
        h.write_f32s(values);
    }
    h.finish()
}

/// The example's mean RGB and the hash of all its output channels.
fn render_example(scene: &Path, threads: usize) -> ([f64; 3], u64) {
    let ov =
        Overrides { spp: Some(4), resolution: Some((32, 24)), threads: Some(threads), ..Default::default() };
    let mut sc = load(scene, &ov).unwrap_or_else(|e| panic!("{}: {e}", scene.display()));
    // Never write the example's outputs from a test.
    sc.settings.exr = None;
    sc.settings.png = None;
    let (film, stats) = render(&sc, &Silent, &AtomicBool::new(false)).unwrap();
    assert_eq!(stats.nan_samples, 0, "{}: NaN/Inf samples", scene.display());
    assert_eq!(stats.samples, 32 * 24 * 4, "{}", scene.display());
    let m = film.mean_rgb();
    assert!(m.iter().all(|c| c.is_finite() && *c >= 0.0), "{}: {m:?}", scene.display());
    (m, hash_channels(&film.channels()))
}

#[test]
fn every_example_renders_and_matches_its_expected_mean() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let expected_path = data.join("examples_expected.txt");
    let hashes_path = data.join("examples_hashes.txt");
    let bless = std::env::var_os("NIMBUS_BLESS").is_some();
    let stored = std::fs::read_to_string(&expected_path).unwrap_or_default();
    let stored_hashes = std::fs::read_to_string(&hashes_path).unwrap_or_default();
    let mut lines = Vec::new();
    let mut hash_lines = Vec::new();
    let mut failures = Vec::new();
    let scenes = examples();
    // fog_box, cloud64, cloud64_ms, fog_bank and one per effect (fire, smoke, explosion, ash_cloud).
    assert!(scenes.len() >= 8, "{scenes:?}");
    for scene in &scenes {
        let name = scene.file_name().unwrap().to_str().unwrap().to_string();
        let (m, hash) = render_example(scene, 2);
        assert_eq!((m, hash), render_example(scene, 1), "{name}: differs between 1 and 2 threads");
        lines.push(format!("{name} {:.6} {:.6} {:.6}", m[0], m[1], m[2]));
        hash_lines.push(format!("{name} {hash:016x}"));
        if bless {
            continue;
        }
        match stored_hashes.lines().find_map(|l| l.strip_prefix(&format!("{name} "))) {
            Some(want) if want == format!("{hash:016x}") => {}
            Some(want) => failures.push(format!("{name}: output hash {hash:016x} against stored {want}")),
            None => failures.push(format!("{name}: no stored hash (bless it)")),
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
        std::fs::write(&hashes_path, hash_lines.join("\n") + "\n").unwrap();
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
