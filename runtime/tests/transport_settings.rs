//! The `[render]` transport keys and the homogeneous `ms_*` keys: parsed
//! values, and errors that name the line and key.

use std::path::Path;

use nimbus_runtime::build::{Overrides, parse};
use nimbus_runtime::settings::{Method, MsMode, ShadowMethod};

const BASE: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";

fn scene(render: &str, volume: &str) -> Result<nimbus_runtime::build::Scene, String> {
    let text =
        format!("[render]\n{render}\n{BASE}[[volumes]]\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n{volume}\n");
    parse(Path::new("/s/t.toml"), &text, &Overrides::default()).map_err(|e| e.to_string())
}

#[test]
fn transport_keys_parse() {
    let sc = scene(
        "method = \"decoupled\"\nmarch_step = 0.01\nshadow = \"ratio\"\nshadow_step = 0.05\nequiangular = false\nms = \"camera_indirect\"",
        "ms_octaves = 3\nms_attenuation = 0.25\nms_contribution = 0.75\nms_eccentricity = 0.1",
    )
    .unwrap();
    let s = &sc.settings;
    assert_eq!(s.method, Method::Decoupled);
    assert_eq!(s.march_step, Some(0.01));
    assert_eq!(s.shadow, Some(ShadowMethod::Ratio));
    assert_eq!(s.shadow_step, Some(0.05));
    assert!(!s.equiangular);
    assert_eq!(s.ms, MsMode::CameraIndirect);
    let nimbus_runtime::media::Medium::Homogeneous(m) = &sc.media[0] else { panic!("homogeneous") };
    assert_eq!((m.ms.octaves, m.ms.attenuation, m.ms.contribution, m.ms.eccentricity), (3, 0.25, 0.75, 0.1));
    // Defaults: tracking, ratio shadows by method, equiangular on, ms off.
    let d = scene("", "").unwrap();
    assert_eq!(d.settings.method, Method::Tracking);
    assert_eq!((d.settings.shadow, d.settings.equiangular, d.settings.ms), (None, true, MsMode::Off));
}

#[test]
fn transport_key_errors_name_line_and_key() {
    let cases = [
        (
            "method = \"marching\"",
            "",
            "/s/t.toml:2: key `method`: unknown method `marching` (expected tracking or decoupled)",
        ),
        ("march_step = 0", "", "/s/t.toml:2: key `march_step`: must be positive, got 0"),
        (
            "shadow = \"x\"",
            "",
            "/s/t.toml:2: key `shadow`: unknown shadow method `x` (expected ratio or march)",
        ),
        (
            "ms = \"all\"",
            "",
            "/s/t.toml:2: key `ms`: unknown ms mode `all` (expected off, camera or camera_indirect)",
        ),
        (
            "strategy = \"bsdf\"\nms = \"camera\"",
            "",
            "/s/t.toml:3: key `ms`: the multiple-scattering approximation works on light samples; it needs strategy mis or light",
        ),
        ("", "ms_octaves = 0", "/s/t.toml:9: key `ms_octaves`: must be between 1 and 64, got 0"),
        ("", "ms_attenuation = 1.5", "/s/t.toml:9: key `ms_attenuation`: must be in [0, 1], got 1.5"),
    ];
    for (render, volume, want) in cases {
        assert_eq!(scene(render, volume).err().as_deref(), Some(want), "{render} / {volume}");
    }
}
