//! USD stage input, end to end: stages written by Pixar's own USD library
//! (`make_stages.py`, with PyPI's `usd-core`) translated and rendered.
//!
//! - A stage and the scene file it maps to render bit for bit alike
//!   (`examples/cloud64.usda` and `examples/cloud64.toml`; a time-sampled
//!   `filePath` and a `$F4` path; a material-bound `.osl` shader and the
//!   same shader by `shader =`).
//! - The UsdLux units: each light stage shows a white Lambertian ground
//!   through a narrow camera, so every pixel is `E / pi` for the light's
//!   irradiance `E` at the origin, computed here from the UsdLux
//!   definitions (closed forms, or a quadrature for the rectangle).
//! - Bad stages: the message names the stage, the prim and the attribute.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use nimbus_runtime::build::{Overrides, Scene, parse};
use nimbus_runtime::render::{Silent, render};
use nimbus_usd::{Request, Translation, translate};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn stage_at(path: &Path, frame: Option<i64>) -> Translation {
    translate(path, Request { frame, resolution: None }).unwrap_or_else(|e| panic!("{e}"))
}

fn build(t: &Translation, ov: &Overrides) -> Scene {
    parse(&t.stage, &t.text, ov).map_err(|e| t.explain(e)).unwrap_or_else(|e| panic!("{e}\n{}", t.text))
}

fn pixels(scene: &Scene) -> Vec<[f32; 3]> {
    render(scene, &Silent, &AtomicBool::new(false)).unwrap().0.beauty_rgb()
}

fn small() -> Overrides {
    Overrides { spp: Some(2), resolution: Some((24, 24)), threads: Some(2), ..Default::default() }
}

/// The settings that decide the image, outputs left out.
fn image_settings(s: &Scene) -> String {
    let st = nimbus_runtime::settings::RenderSettings { exr: None, png: None, ..s.settings.clone() };
    format!("{st:?}")
}

/// The acceptance case: `examples/cloud64.usda` (a UsdVolVolume bound to
/// cloud64_density.vdb through a root_volume material, a distant light,
/// a constant dome, a camera and RenderSettings) is `examples/cloud64.toml`:
/// the same settings, lights and camera, and the same pixels.
///
/// The mapping: DistantLight intensity 10, angle 0 -> `irradiance = 10`,
/// its +Z axis -> `direction`; DomeLight intensity 0.1 -> sky `radiance`;
/// Camera at (0, 0, 2.5), 2 atan(20.955 / (2 * 39.102562)) = 30 degrees
/// -> `fov = 30`; the Shader's `info:id` and inputs -> `shader` and
/// `params`; RenderSettings `resolution` and `nimbus:*` -> `[render]`.
#[test]
fn cloud64_stage_is_the_cloud64_scene_file() {
    let examples = nimbus_tests::examples();
    let t = stage_at(&examples.join("cloud64.usda"), None);
    assert!(t.warnings.is_empty(), "{:?}", t.warnings);
    let toml = nimbus_runtime::build::load(&examples.join("cloud64.toml"), &Overrides::default()).unwrap();
    let usd = build(&t, &Overrides::default());
    assert_eq!(image_settings(&usd), image_settings(&toml));
    assert_eq!(format!("{:?}", usd.lights), format!("{:?}", toml.lights));
    // A pinhole's focus distance is unused: the scene file's defaults to
    // its look_at distance (2.5), the stage's to the unit view step.
    let pinhole = |s: &Scene| format!("{:?}", s.camera).replace("focus_distance: 2.5", "focus_distance: 1.0");
    assert_eq!(pinhole(&usd), pinhole(&toml));
    let toml = nimbus_runtime::build::load(&examples.join("cloud64.toml"), &small()).unwrap();
    let a = pixels(&build(&t, &small()));
    assert!(a.iter().any(|p| p[0] > 0.01), "the cloud renders");
    assert!(a == pixels(&toml), "the stage's pixels differ from cloud64.toml's");
}

/// The scene file the 32x32 test stages map to (the sequence and the OSL
/// stage): cloud64's camera and lights, and one `[[volumes]]` entry whose
/// keys are `volume`.
fn small_cloud_scene(volume: &str) -> String {
    format!(
        r#"[render]
resolution = [32, 32]
spp = 4
seed = 1
[camera]
position = [0.0, 0.0, 2.5]
look_at = [0.0, 0.0, 0.0]
fov = 30
[[volumes]]
{volume}
[[lights]]
type = "distant"
direction = [0.6666667, 0.6666667, 0.3333333]
irradiance = 10.0
[[lights]]
type = "sky"
radiance = 0.1
"#
    )
}

/// Three VDB frames beside the sequence stage: cloud64, then halved twice.
fn write_vdb_sequence(dir: &Path) {
    let src = nimbus_runtime::io::open(nimbus_tests::examples().join("data/cloud64_density.vdb")).unwrap();
    let mut field = (*src.load("density").unwrap()).clone();
    for frame in 1..=3 {
        nimbus_runtime::io::vdb::write(dir.join(format!("seq.{frame:04}.vdb")), &[&field]).unwrap();
        field = nimbus_runtime::field::coarse::halve(&field).unwrap();
    }
}

/// `--frames 1-3` over a time-sampled `filePath`: each frame reads its own
/// file, and renders as the scene file with `file = "seq.$F4.vdb"` does at
/// that frame; the three frames differ; with no frame the stage's
/// `startTimeCode` (1) is the frame.
#[test]
fn time_sampled_file_path_is_a_sequence() {
    let dir = nimbus_tests::fresh_dir("usd_sequence");
    write_vdb_sequence(&dir);
    // The binary copy: openusd 0.6 reads asset-valued time samples from
    // .usdc, not from .usda (see docs/usd.md).
    std::fs::copy(data("sequence.usdc"), dir.join("sequence.usdc")).unwrap();
    let scene_file = dir.join("sequence.toml");
    let volume = r#"shader = "root_volume"
file = "seq.$F4.vdb"
params = { density_scale = 20.0, scattering_color = 0.9, absorption_color = 0.1, anisotropy = 0.5 }"#;
    std::fs::write(&scene_file, small_cloud_scene(volume)).unwrap();
    let mut frames = Vec::new();
    for frame in 1..=3 {
        let t = stage_at(&dir.join("sequence.usdc"), Some(frame));
        assert!(t.text.contains(&format!("seq.{frame:04}.vdb")), "{}", t.text);
        let ov = Overrides { frame: Some(frame), threads: Some(2), ..Default::default() };
        let usd = pixels(&build(&t, &ov));
        let toml = pixels(&nimbus_runtime::build::load(&scene_file, &ov).unwrap());
        assert!(usd == toml, "frame {frame}: the stage's pixels differ from the scene file's");
        frames.push(usd);
    }
    assert!(frames[0] != frames[1] && frames[1] != frames[2], "each frame reads its own file");
    let t = stage_at(&dir.join("sequence.usdc"), None);
    assert_eq!(t.time, Some(1.0));
    assert!(t.text.contains("seq.0001.vdb"));
    // A frame the stage has no file for holds the nearest sample (USD's
    // held interpolation of asset paths); frame 9 reads frame 3's file.
    assert!(stage_at(&dir.join("sequence.usdc"), Some(9)).text.contains("seq.0003.vdb"));
    // The text form of the same stage: openusd 0.6 cannot parse its
    // time-sampled asset paths, and the error says what to do.
    let e = translate(&data("sequence.usda"), Request::default()).unwrap_err().to_string();
    assert!(e.contains("save this layer as .usdc"), "{e}");
}

/// A material whose Shader names an .osl file by `info:sourceAsset`, with
/// its inputs as the parameters, renders as `shader = "<file>"` with
/// `params` does.
#[test]
fn material_bound_osl_shader() {
    let t = stage_at(&data("osl_shader.usda"), None);
    let osl = data("tinted_smoke.osl");
    assert!(t.text.contains("tinted_smoke.osl"), "{}", t.text);
    let vdb = nimbus_tests::examples().join("data/cloud64_density.vdb");
    let text = small_cloud_scene(&format!(
        "shader = \"{}\"\nfile = \"{}\"\nparams = {{ density_scale = 12.0, tint = [1.0, 0.6, 0.3] }}",
        osl.display(),
        vdb.display()
    ));
    let ov = Overrides { threads: Some(2), ..Default::default() };
    let toml = parse(&data("osl_equivalent.toml"), &text, &ov).unwrap();
    let usd = pixels(&build(&t, &ov));
    assert!(usd.iter().any(|p| p[0] > p[2] * 1.2), "the tint shows: red over blue");
    assert!(usd == pixels(&toml), "the stage's pixels differ from the scene file's");
}

/// usd-core's binary export of the OSL stage translates to the same
/// document as its text.
#[test]
fn usdc_reads_as_usda() {
    let a = stage_at(&data("osl_shader.usda"), None);
    let b = stage_at(&data("osl_shader.usdc"), None);
    assert_eq!(a.text, b.text);
}

/// The plane's radiance under each light: `E / pi` (white Lambertian),
/// `E` from the UsdLux definitions.
#[test]
fn light_units_follow_usdlux() {
    use std::f64::consts::PI;
    // A rectangle of radiance 2, 1 x 2, 1.5 above the origin facing it:
    // E = L * integral h^2 / (x^2 + z^2 + h^2)^2 dx dz (midpoint rule).
    let rect_e = |l: f64| {
        let (n, h) = (2000, 1.5f64);
        let (dx, dz) = (1.0 / n as f64, 2.0 / n as f64);
        let mut e = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = -0.5 + (i as f64 + 0.5) * dx;
                let z = -1.0 + (j as f64 + 0.5) * dz;
                e += h * h / (x * x + z * z + h * h).powi(2) * dx * dz;
            }
        }
        l * e
    };
    let sin2 = |deg: f64| (deg.to_radians()).sin().powi(2);
    let cases: [(&str, [f64; 3]); 10] = [
        ("distant_delta", [3.0; 3]),
        ("distant_wide", [3.0 * PI * sin2(10.0); 3]),
        ("distant_normalized", [3.0; 3]),
        // A sphere of radius r at distance d: E = L pi (r / d)^2.
        ("sphere", [2.0 * PI * (0.5f64 / 2.0).powi(2); 3]),
        ("sphere_normalized", [2.0 / (4.0 * PI * 0.25) * PI * (0.5f64 / 2.0).powi(2); 3]),
        ("rect", [rect_e(2.0); 3]),
        ("rect_normalized", [rect_e(2.0 / 2.0); 3]),
        // A disk of radius r at height h, on its axis: E = L pi r^2 / (r^2 + h^2).
        ("disk", [2.0 * PI * 0.5625 / (0.5625 + 2.25); 3]),
        // A dome over the upper hemisphere: E = pi L.
        ("dome", [PI * 0.7; 3]),
        // intensity 0.5 * 2^2 * colour (1, 0.5, 0.25), a delta light.
        ("exposure_color", [2.0, 1.0, 0.5]),
    ];
    for (name, e) in cases {
        let t = stage_at(&data(&format!("light_{name}.usda")), None);
        let scene = build(&t, &Overrides { threads: Some(2), ..Default::default() });
        let px = pixels(&scene);
        let n = px.len() as f64;
        for c in 0..3 {
            let mean = px.iter().map(|p| f64::from(p[c])).sum::<f64>() / n;
            let want = e[c] / PI;
            // 16384 samples of smooth direct light: well under 1.5% (the
            // delta lights are exact but for float sums).
            assert!(
                (mean - want).abs() <= 0.015 * want,
                "{name} channel {c}: {mean} against E/pi = {want}\n{}",
                t.text
            );
        }
    }
}

fn error_of(name: &str) -> String {
    match translate(&data(name), Request::default()) {
        Ok(t) => match parse(&t.stage, &t.text, &Overrides::default()) {
            Ok(_) => panic!("{name} was accepted"),
            Err(e) => t.explain(e).to_string(),
        },
        Err(e) => e.to_string(),
    }
}

/// Bad stages: each error names the stage, the prim or attribute, and the
/// problem.
#[test]
fn bad_stages_name_the_prim_and_attribute() {
    let file = |n: &str| data(n).display().to_string();
    let cases = [
        (
            "bad_missing_asset.usda",
            "key `/World/Cloud/density.filePath`: asset not found: @./no_such_cloud.vdb@",
        ),
        ("bad_field_name.usda", "key `/World/Cloud/density.fieldName`: "),
        (
            "bad_type.usda",
            "key `/World/Cloud/density.filePath`: expected an asset path (@file@), found a String value",
        ),
        (
            "bad_data_type.usda",
            "key `/World/Cloud/density.fieldDataType`: says `float3` (3 components), but `density` in ",
        ),
        (
            "bad_field_target.usda",
            "key `/World/Cloud.field:density`: targets /World/Bulb, a `SphereLight` prim; a field is an OpenVDBAsset or Field3DAsset",
        ),
    ];
    for (name, want) in cases {
        let got = error_of(name);
        assert!(got.starts_with(&format!("{}: ", file(name))), "{name}: {got}");
        assert!(got.contains(want), "{name}:\n got: {got}\nwant: {want}");
    }
    assert!(error_of("bad_field_name.usda").contains("has no field `smoke` (it has: density)"));
    let missing = translate(Path::new("/no/such/shot.usda"), Request::default()).unwrap_err().to_string();
    assert_eq!(missing, "/no/such/shot.usda: cannot read the stage: no such file");
}

/// An error the scene build finds in a translated table names the prim
/// the table came from, not the generated text's line.
#[test]
fn build_errors_name_the_prim() {
    let t = stage_at(&nimbus_tests::examples().join("cloud64.usda"), None);
    let ov = Overrides { set: vec!["volumes.0.majorant_scale=-1".into()], ..Default::default() };
    // `--set` re-serialises the document: the line is gone, but the key
    // and message remain.
    let e = parse(&t.stage, &t.text, &ov).map_err(|e| t.explain(e)).err().unwrap().to_string();
    assert!(e.contains("majorant_scale"), "{e}");
    let bad = t.text.replace("density_scale = 20.0", "density_scale = \"dense\"");
    let e = parse(&t.stage, &bad, &Overrides::default()).map_err(|e| t.explain(e)).err().unwrap().to_string();
    assert!(e.contains("prim /World/Cloud ([[volumes]]"), "{e}");
}

/// A Z-up shot: the stage's +Z becomes Nimbus's +Y (the cloud lifted 1
/// along +Z is lifted 1 along +Y, the camera looks along the stage's +Y,
/// Nimbus's -Z), gprims become surfaces (a mesh ground, a cube's six
/// faces, a sphere), and the Cylinder is reported by path, not dropped.
#[test]
fn z_up_shot_with_surfaces() {
    let t = stage_at(&data("zup_shot.usda"), None);
    assert_eq!(t.up_axis, "Z");
    assert_eq!(t.warnings, ["/World/Post: `Cylinder` prims are not rendered by Nimbus"]);
    let scene = build(&t, &Overrides { threads: Some(2), ..Default::default() });
    let doc: toml::Table = toml::from_str(&t.text).unwrap();
    let volume = &doc["volumes"].as_array().unwrap()[0];
    let m: Vec<f64> = volume["transform"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    // The field's voxels are in the stage's Z-up space too: the volume's
    // transform is the up turn (x, y, z) -> (x, z, -y) after the lift.
    assert_eq!(m, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let surfaces = doc["surfaces"].as_array().unwrap();
    let kinds: Vec<&str> = surfaces.iter().map(|s| s["type"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["mesh", "quad", "quad", "quad", "quad", "quad", "quad", "sphere"]);
    assert_eq!(surfaces[0]["triangles"].as_array().unwrap().len(), 2, "a quad face fans into two triangles");
    // The ball at (-1.2, 0, 0.3) in Z-up is (-1.2, 0.3, 0) in Y-up.
    let c: Vec<f64> =
        surfaces[7]["center"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    assert!((c[0] + 1.2).abs() < 1e-6 && (c[1] - 0.3).abs() < 1e-6 && c[2].abs() < 1e-6, "{c:?}");
    let cam = doc["camera"].as_table().unwrap();
    let dir: Vec<f64> = ["look_at", "position"]
        .iter()
        .map(|k| cam[*k].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect::<Vec<_>>())
        .fold(
            Vec::new(),
            |acc, v| if acc.is_empty() { v } else { acc.iter().zip(&v).map(|(a, b)| a - b).collect() },
        );
    assert!((dir[0]).abs() < 1e-6 && dir[1].abs() < 1e-6 && (dir[2] + 1.0).abs() < 1e-6, "{dir:?}");
    let px = pixels(&scene);
    assert!(px.iter().all(|p| p.iter().all(|c| c.is_finite())));
    assert!(px.iter().map(|p| p[0]).sum::<f32>() > 0.0);
}
