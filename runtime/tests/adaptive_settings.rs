//! The `[render]` keys of adaptive sampling, time limits and quality
//! presets: parsing, validation with file and line, and precedence
//! (defaults < file preset < file keys < `--quality` < explicit options).

use std::path::Path;

use nimbus_runtime::build::{Overrides, parse};
use nimbus_runtime::settings::quality::Quality;

const CAMERA: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

fn load(render: &str, ov: &Overrides) -> Result<nimbus_runtime::settings::RenderSettings, String> {
    let text = format!("[render]\n{render}\n{CAMERA}");
    parse(Path::new("/tmp/s.toml"), &text, ov).map(|s| s.settings).map_err(|e| e.to_string())
}

#[test]
fn presets_and_explicit_keys_in_order_of_precedence() {
    let none = Overrides::default();
    let st = load("quality = \"draft\"", &none).unwrap();
    assert_eq!((st.spp, st.max_volume_bounces, st.quality), (16, 4, Some(Quality::Draft)));
    // A file key beats the file's preset, wherever it appears.
    let st = load("spp = 64\nquality = \"draft\"", &none).unwrap();
    assert_eq!((st.spp, st.max_volume_bounces), (64, 4));
    // The command line's preset beats the file's keys...
    let ov = Overrides { quality: Some(Quality::Preview), ..Default::default() };
    let st = load("spp = 64\nmax_volume_bounces = 9", &ov).unwrap();
    assert_eq!((st.spp, st.max_volume_bounces, st.quality), (4, 1, Some(Quality::Preview)));
    // ...and explicit options beat it.
    let ov = Overrides { quality: Some(Quality::Preview), spp: Some(8), ..Default::default() };
    assert_eq!(load("spp = 64", &ov).unwrap().spp, 8);
    let ov = Overrides {
        quality: Some(Quality::Preview),
        set: vec!["render.spp=32".into()],
        ..Default::default()
    };
    // `--set` edits the file, so it is a file key: below `--quality`.
    assert_eq!(load("spp = 64", &ov).unwrap().spp, 4);
}

#[test]
fn sampling_keys_parse_and_command_line_overrides_them() {
    let st = load("target_error = 0.02\nmin_spp = 8\nmax_spp = 512\ntime_limit = 2.5", &Overrides::default())
        .unwrap();
    let s = &st.sampling;
    assert_eq!((s.target_error, s.min_spp, s.max_spp, s.time_limit), (Some(0.02), 8, Some(512), Some(2.5)));
    let ov = Overrides { target_error: Some(0.1), max_spp: Some(64), ..Default::default() };
    let st = load("target_error = 0.02\nmax_spp = 512", &ov).unwrap();
    assert_eq!((st.sampling.target_error, st.sampling.max_spp), (Some(0.1), Some(64)));
}

#[test]
fn bad_values_name_file_line_and_key() {
    let none = Overrides::default();
    let e = load("spp = 4\nquality = \"best\"", &none).unwrap_err();
    assert!(e.starts_with("/tmp/s.toml:3: key `quality`: unknown quality `best`"), "{e}");
    assert!(e.contains("preview, draft, production, reference"), "{e}");
    let e = load("target_error = -1", &none).unwrap_err();
    assert!(e.contains(":2: key `target_error`: must be positive"), "{e}");
    let e = load("time_limit = 0", &none).unwrap_err();
    assert!(e.contains("key `time_limit`"), "{e}");
    let e = load("max_spp = 100000", &none).unwrap_err();
    assert!(e.contains("key `max_spp`: must be between 1 and 65536"), "{e}");
    let e = load("min_spp = 0", &none).unwrap_err();
    assert!(e.contains("key `min_spp`"), "{e}");
}
