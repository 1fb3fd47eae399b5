//! The volume keys a USD stage translates to (`runtime/src/build/volume_file.rs`):
//! `[[volumes]] transform` and `[[volumes]] fields`.
//!
//! Transform:
//! 1. An identity transform (static, or two identity samples) renders bit
//!    for bit what no transform renders.
//! 2. The shipped cloud translated by (1, 0, 0), seen by the camera moved
//!    by (1, 0, 0) too, renders the untranslated image to within 1e-5 of
//!    the largest channel value per pixel (the shifted positions round
//!    differently, so it is not bit for bit: 4.7e-7 measured); so do
//!    previews' coarse levels (fixed and chosen by distance), since the
//!    fields are placed before they are coarsened.
//! 3. Scale and rotation against an analytic answer: a constant absorber
//!    in the unit cube, marched (exact for a constant medium), seen in
//!    front of a sky of radiance 1: each pixel is `exp(-k L)` with `L` the
//!    length the transform gives the cube along the view axis.
//! 4. A time-sampled transform whose samples are one matrix renders bit
//!    for bit the static one; at an instant shutter (`[0.5, 0.5]`) a
//!    moving transform renders its last sample's static matrix; under blur
//!    the volume's bounds cover both ends and no sample exceeds its
//!    majorant.
//! 5. A velocity grid's vectors are mapped by the transform's linear part:
//!    a rotated file with velocity `v` has the coefficients of the file
//!    written already rotated with velocity `R v`.
//! 6. Errors name the key and the line.
//!
//! Fields: a field bound under another name (`fields = { density =
//! "smoke_density" }`, beside a decoy `density`) renders bit for bit the
//! file whose field is called `density`, through a shader and through a
//! group; errors name `fields`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use glam::{DMat3, DMat4, DVec3, Vec3};
use nimbus_runtime::build::{Overrides, Scene, parse};
use nimbus_runtime::field::{Box3i, DenseField, Field, FieldData, Mapping, MatrixMapping, Precision};
use nimbus_runtime::film::Film;
use nimbus_runtime::io::coarse::LevelChoice;
use nimbus_runtime::io::f3d;
use nimbus_runtime::media::Medium;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::render::{RenderStats, Silent, render};

const ABSORB: &str = "volume absorb(float density = 0.0) { Ci = absorption() * (0.5 * density); }";

fn tmp(name: &str) -> PathBuf {
    let d = nimbus_tests::fresh_dir(&format!("volume-transform-{name}"));
    std::fs::write(d.join("absorb.osl"), ABSORB).unwrap();
    d
}

fn cloud() -> PathBuf {
    nimbus_tests::examples().join("data/cloud64_density.vdb")
}

/// 16 numbers, row-major (the scene file's order), of `m`.
fn toml_matrix(m: DMat4) -> String {
    let a = m.transpose().to_cols_array();
    format!("[{}]", a.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "))
}

/// The cloud64 volume seen from `(cam_x, 0, 2.5)` looking along -z, lit
/// by the sun and a sky; `extra`: more keys of the `[[volumes]]` table.
fn cloud_scene(cam_x: f32, shutter: [f32; 2], extra: &str) -> String {
    format!(
        r#"
[render]
resolution = [16, 16]
spp = 4
seed = 7
max_volume_bounces = 2
threads = 2
[camera]
position = [{cam_x:?}, 0.0, 2.5]
look_at = [{cam_x:?}, 0.0, 0.0]
fov = 30
shutter = [{:?}, {:?}]
[[volumes]]
shader = "root_volume"
file = "{}"
params = {{ density_scale = 20.0, scattering_color = 0.9, absorption_color = 0.1, anisotropy = 0.5 }}
{extra}
[[lights]]
type = "distant"
direction = [0.6666667, 0.6666667, 0.3333333]
irradiance = 10.0
[[lights]]
type = "sky"
radiance = 0.1
"#,
        shutter[0],
        shutter[1],
        cloud().display()
    )
}

fn build(dir: &Path, text: &str) -> Scene {
    parse(&dir.join("scene.toml"), text, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn render_text(dir: &Path, text: &str) -> (Film, RenderStats) {
    render(&build(dir, text), &Silent, &AtomicBool::new(false)).unwrap()
}

fn assert_bits_equal(a: &Film, b: &Film, what: &str) {
    for ((n, av), (_, bv)) in a.channels().iter().zip(&b.channels()) {
        for (i, (x, y)) in av.iter().zip(bv).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "{what}: channel {n} pixel {i}: {x} vs {y}");
        }
    }
}

/// The largest per-pixel difference of the beauty, over the largest
/// channel value of `a`.
fn max_relative_difference(a: &Film, b: &Film) -> f64 {
    let (mut d, mut top) = (0.0f64, 0.0f64);
    for y in 0..a.height {
        for x in 0..a.width {
            let (p, q) = (a.rgb(x, y), b.rgb(x, y));
            for c in 0..3 {
                d = d.max(f64::from((p[c] - q[c]).abs()));
                top = top.max(f64::from(p[c]));
            }
        }
    }
    d / top
}

fn samples(a: (f64, DMat4), b: (f64, DMat4)) -> String {
    format!(
        "transform = [{{ time = {:?}, matrix = {} }}, {{ time = {:?}, matrix = {} }}]",
        a.0,
        toml_matrix(a.1),
        b.0,
        toml_matrix(b.1)
    )
}

#[test]
fn identity_transform_is_no_transform() {
    let dir = tmp("identity");
    let plain = render_text(&dir, &cloud_scene(0.0, [-0.25, 0.25], "")).0;
    assert!(plain.mean_rgb()[1] > 0.0);
    for extra in [
        format!("transform = {}", toml_matrix(DMat4::IDENTITY)),
        "transform = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]".to_string(),
        samples((-0.25, DMat4::IDENTITY), (0.25, DMat4::IDENTITY)),
    ] {
        let keyed = render_text(&dir, &cloud_scene(0.0, [-0.25, 0.25], &extra)).0;
        assert_bits_equal(&plain, &keyed, &extra);
    }
}

#[test]
fn a_translated_volume_seen_from_a_translated_camera_is_unchanged() {
    let dir = tmp("translate");
    let t = DMat4::from_translation(DVec3::X);
    let placed = cloud_scene(1.0, [0.0, 0.0], &format!("transform = {}", toml_matrix(t)));
    // Previews too: the fields are placed before their coarse level is
    // chosen (by distance to the camera) and made.
    for level in [None, Some(LevelChoice::Fixed(1)), Some(LevelChoice::Auto)] {
        let ov = Overrides { field_level: level, ..Default::default() };
        let at = |text: &str| {
            let s = parse(&dir.join("scene.toml"), text, &ov).unwrap_or_else(|e| panic!("{e}"));
            render(&s, &Silent, &AtomicBool::new(false)).unwrap().0
        };
        let d = max_relative_difference(&at(&cloud_scene(0.0, [0.0, 0.0], "")), &at(&placed));
        println!(
            "translated, field level {level:?}: largest pixel difference {d:.3e} of the brightest channel"
        );
        assert!(d < 1e-5, "{level:?}: {d}");
    }
    let plain = render_text(&dir, &cloud_scene(0.0, [0.0, 0.0], "")).0;
    // Not the same picture by accident: the camera alone moved sees another.
    let camera_only = render_text(&dir, &cloud_scene(1.0, [0.0, 0.0], "")).0;
    assert!(max_relative_difference(&plain, &camera_only) > 0.05);
}

/// A 8^3 field of constant `value` filling `[-0.5, 0.5]^3`.
fn unit_cube(attr: &str, value: f64) -> Field {
    crate::field_common::constant_cube("cube", attr, 0.5, value)
}

fn write(dir: &Path, name: &str, fields: &[Field]) -> PathBuf {
    let path = dir.join(name);
    let refs: Vec<&Field> = fields.iter().collect();
    f3d::write(&path, &refs).unwrap();
    path
}

/// The absorber of `file` in front of a sky of radiance 1, marched, seen
/// along -z by a narrow camera (fov 1 degree: the rays are parallel to
/// the axis to 1e-4 in length).
fn absorber_scene(dir: &Path, file: &Path, extra: &str) -> String {
    format!(
        r#"
[render]
resolution = [4, 4]
spp = 4
method = "decoupled"
threads = 1
[camera]
position = [0.0, 0.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov = 1
[[volumes]]
shader = "{}"
file = "{}"
{extra}
[[lights]]
type = "sky"
radiance = 1.0
"#,
        dir.join("absorb.osl").display(),
        file.display()
    )
}

#[test]
fn scaled_and_rotated_absorbers_match_beer_lambert() {
    let dir = tmp("beer");
    let file = write(&dir, "cube.f3d", &[unit_cube("density", 1.0)]);
    let k = 0.5f64;
    let rot = DMat4::from_rotation_y(std::f64::consts::FRAC_PI_2);
    for (what, m, length) in [
        ("none", DMat4::IDENTITY, 1.0),
        ("scale z 3", DMat4::from_scale(DVec3::new(1.0, 1.0, 3.0)), 3.0),
        // Scale x by 3, then turn x onto -z, then shift sideways.
        (
            "rotate y 90 of scale x 3, shifted",
            DMat4::from_translation(DVec3::new(0.2, -0.1, 0.0))
                * rot
                * DMat4::from_scale(DVec3::new(3.0, 1.0, 1.0)),
            3.0,
        ),
        ("scale x 3, not along the view", DMat4::from_scale(DVec3::new(3.0, 1.0, 1.0)), 1.0),
    ] {
        let extra = format!("transform = {}", toml_matrix(m));
        let scene = build(&dir, &absorber_scene(&dir, &file, &extra));
        // The volume's bounds are the transformed cube's.
        let Medium::Shaded(v) = &scene.media[0] else { panic!() };
        let corners: Vec<Vec3> = (0..8)
            .map(|c| {
                let p = DVec3::new(
                    if c & 1 == 0 { -0.5 } else { 0.5 },
                    if c & 2 == 0 { -0.5 } else { 0.5 },
                    if c & 4 == 0 { -0.5 } else { 0.5 },
                );
                m.transform_point3(p).as_vec3()
            })
            .collect();
        let lo = corners.iter().fold(Vec3::INFINITY, |a, &p| a.min(p));
        let hi = corners.iter().fold(Vec3::NEG_INFINITY, |a, &p| a.max(p));
        let b = v.bounds();
        assert!(
            (b.min - lo).abs().max_element() < 1e-5 && (b.max - hi).abs().max_element() < 1e-5,
            "{what}: {b:?}"
        );
        let film = render(&scene, &Silent, &AtomicBool::new(false)).unwrap().0;
        let want = (-k * length).exp();
        for y in 0..4 {
            for x in 0..4 {
                let got = f64::from(film.rgb(x, y)[1]);
                assert!(
                    (got - want).abs() < 1e-3 * want,
                    "{what}: pixel ({x}, {y}): {got} vs exp(-{k} {length}) = {want}"
                );
            }
        }
        println!("{what}: {} (exp(-k L) = {want})", film.rgb(1, 1)[1]);
    }
}

#[test]
fn time_sampled_transforms() {
    let dir = tmp("samples");
    let t = DMat4::from_translation(DVec3::new(0.3, 0.1, 0.0));
    let stat = format!("transform = {}", toml_matrix(t));
    // One matrix twice is that static matrix.
    let a = render_text(&dir, &cloud_scene(0.0, [-0.25, 0.25], &stat)).0;
    let b = render_text(&dir, &cloud_scene(0.0, [-0.25, 0.25], &samples((-0.25, t), (0.25, t)))).0;
    assert_bits_equal(&a, &b, "two equal samples");
    // At an instant after the last sample, a moving transform is its last
    // matrix (clamped).
    let from = DMat4::from_translation(DVec3::new(-0.3, 0.0, 0.0));
    let moving = samples((-0.5, from), (0.5, t));
    let instant = render_text(&dir, &cloud_scene(0.0, [0.5, 0.5], &moving)).0;
    let last = render_text(&dir, &cloud_scene(0.0, [0.5, 0.5], &stat)).0;
    assert_bits_equal(&instant, &last, "an instant at the last sample");
    // Blurred over the shutter: the bounds cover both ends; majorants hold.
    let text = cloud_scene(0.0, [-0.5, 0.5], &moving);
    let scene = build(&dir, &text);
    let Medium::Shaded(v) = &scene.media[0] else { panic!() };
    let b = v.bounds();
    for (m, what) in [(from, "open"), (t, "close")] {
        for c in [DVec3::splat(-0.5), DVec3::splat(0.5)] {
            let p = m.transform_point3(c).as_vec3();
            assert!(b.contains(p * 0.999), "{what}: {p} outside {b:?}");
        }
    }
    let (blur, stats) = render(&scene, &Silent, &AtomicBool::new(false)).unwrap();
    assert_eq!(stats.counters.majorant_violations, 0);
    assert!(max_relative_difference(&blur, &last) > 0.01, "the blur must differ from the static image");
}

/// A dense field over the world box `[-1, 1]^3`, 16^3 voxels, with value
/// `f(centre)` (3 components for vectors).
fn field16(attr: &str, comps: usize, f: impl Fn(DVec3) -> [f64; 3]) -> Field {
    let b = Box3i::from_res([16, 16, 16]);
    let mut d = DenseField::zeros(b, b, comps, Precision::F32).unwrap();
    for k in 0..16 {
        for j in 0..16 {
            for i in 0..16 {
                let c = (DVec3::new(f64::from(i), f64::from(j), f64::from(k)) + 0.5) / 8.0 - 1.0;
                for (ci, x) in f(c).iter().take(comps).enumerate() {
                    d.set_voxel([i, j, k], ci, *x).unwrap();
                }
            }
        }
    }
    let m = Mapping::world_box(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap();
    Field::new("smoke", attr, m, FieldData::Dense(d))
}

fn blob(p: DVec3) -> [f64; 3] {
    [2.0 * (-(p - DVec3::new(0.2, -0.1, 0.0)).length_squared() / 0.18).exp(), 0.0, 0.0]
}

#[test]
fn velocity_follows_the_transform() {
    let dir = tmp("velocity");
    let v = DVec3::new(0.8, 0.0, 0.3);
    let r = DMat4::from_translation(DVec3::new(0.1, 0.0, -0.2)) * DMat4::from_rotation_z(0.7);
    let file = write(&dir, "blob.f3d", &[field16("density", 1, blob), field16("vel", 3, |_| v.to_array())]);
    // The same fields written where the transform puts them, the vectors
    // turned by it.
    let placed = |f: Field| {
        let Mapping::Matrix(m) = &f.mapping else { panic!() };
        let mut f = f.clone();
        f.mapping = Mapping::Matrix(MatrixMapping::fixed(r * m.samples()[0].1).unwrap());
        f
    };
    let rv = DMat3::from_mat4(r) * v;
    let turned = write(
        &dir,
        "turned.f3d",
        &[placed(field16("density", 1, blob)), placed(field16("vel", 3, |_| rv.to_array()))],
    );
    let scene = |file: &Path, extra: &str| {
        let text = format!(
            "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\nshutter = [-0.5, 0.5]\n[[volumes]]\n\
             shader = \"{}\"\nfile = \"{}\"\nvelocity = \"vel\"\n{extra}\n",
            dir.join("absorb.osl").display(),
            file.display()
        );
        build(&dir, &text)
    };
    let (a, b) = (scene(&file, &format!("transform = {}", toml_matrix(r))), scene(&turned, ""));
    let (Medium::Shaded(va), Medium::Shaded(vb)) = (&a.media[0], &b.media[0]) else { panic!() };
    let (ra, rb) = (va.velocity().unwrap().reach, vb.velocity().unwrap().reach);
    assert!(ra >= rb && ra < rb * 1.001, "reach {ra} vs {rb}");
    let mut checked = 0;
    for t in [-0.5f32, -0.1, 0.0, 0.3, 0.5] {
        for i in 0..64 {
            let p = Vec3::new(
                (i % 4) as f32 * 0.3 - 0.4,
                (i / 4 % 4) as f32 * 0.3 - 0.5,
                (i / 16) as f32 * 0.25 - 0.3,
            );
            let sa = va.sigma_t(p, Vec3::NEG_Z, t, &RayContext::NONE)[0];
            let sb = vb.sigma_t(p, Vec3::NEG_Z, t, &RayContext::NONE)[0];
            assert!((sa - sb).abs() <= 1e-4 * sb.max(1e-2), "t {t}, {p}: {sa} vs {sb}");
            checked += u32::from(sb > 1e-2);
        }
    }
    assert!(checked > 50, "{checked} points inside the blob");
    // Not a vacuous check: the placed file with the vectors left unturned
    // reads other points.
    let unturned = write(
        &dir,
        "unturned.f3d",
        &[placed(field16("density", 1, blob)), placed(field16("vel", 3, |_| v.to_array()))],
    );
    let c = scene(&unturned, "");
    let Medium::Shaded(vc) = &c.media[0] else { panic!() };
    let p = Vec3::new(0.1, 0.0, 0.0);
    let (sb, sc) = (
        vb.sigma_t(p, Vec3::NEG_Z, 0.5, &RayContext::NONE)[0],
        vc.sigma_t(p, Vec3::NEG_Z, 0.5, &RayContext::NONE)[0],
    );
    assert!((sb - sc).abs() > 1e-2 * sb, "{sb} vs {sc}");
}

fn check_error(dir: &Path, text: &str, key: &str, words: &[&str]) {
    let path = dir.join("scene.toml");
    let e = parse(&path, text, &Overrides::default()).map(|_| ()).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert_eq!(e.key.as_deref(), Some(key), "{msg}");
    let line = text.lines().position(|l| l.starts_with(&format!("{key} ="))).map(|l| l + 1);
    if line.is_some() {
        assert_eq!(e.line, line, "{msg}");
    }
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    for w in words {
        assert!(msg.contains(w), "`{w}` in: {msg}");
    }
}

#[test]
fn transform_errors_name_the_key() {
    let dir = tmp("errors");
    let scene = |extra: &str| cloud_scene(0.0, [-0.25, 0.25], extra);
    let i = "1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0";
    check_error(&dir, &scene(&format!("transform = [{i}, 0, 0, 0]")), "transform", &["16 numbers, got 15"]);
    check_error(
        &dir,
        &scene(&format!("transform = [{i}, 0, 0, 1, 1]")),
        "transform",
        &["last row", "0 0 0 1"],
    );
    check_error(
        &dir,
        &scene("transform = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1]"),
        "transform",
        &["singular", "invertible"],
    );
    check_error(
        &dir,
        &scene(&format!("transform = [{i}, 0, 0, nan, 1]")),
        "transform",
        &["element 14", "finite"],
    );
    check_error(&dir, &scene("transform = \"identity\""), "transform", &["16 numbers", "got \"identity\""]);
    let m = format!("[{i}, 0, 0, 0, 1]");
    check_error(
        &dir,
        &scene(&format!("transform = [{{ time = 0.25, matrix = {m} }}, {{ time = 0.25, matrix = {m} }}]")),
        "transform",
        &["sample 1", "strictly increasing"],
    );
    check_error(
        &dir,
        &scene(&format!("transform = [{{ time = 0.5, matrix = {m} }}, {{ time = -0.5, matrix = {m} }}]")),
        "transform",
        &["sample 1", "strictly increasing"],
    );
    check_error(
        &dir,
        &scene(&format!("transform = [{{ time = 0, matrix = {m}, scale = 2 }}]")),
        "transform",
        &["sample 0", "unknown key `scale`"],
    );
    check_error(&dir, &scene(&format!("transform = [{{ matrix = {m} }}]")), "transform", &["missing `time`"]);
    check_error(
        &dir,
        &scene(&format!("transform = [{{ time = 0, matrix = {m} }}, 1]")),
        "transform",
        &["mixes"],
    );
    // Without a file: a procedural volume.
    let text = scene(&format!("transform = {m}")).replace(
        &format!("file = \"{}\"", cloud().display()),
        "shape = \"box\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]",
    );
    check_error(&dir, &text, "transform", &["needs a volume file"]);
    // A homogeneous volume has no transform.
    let text = "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n[[volumes]]\ntype = \"homogeneous\"\n\
                min = [-1, -1, -1]\nmax = [1, 1, 1]\nsigma_a = 1\ntransform = [1]\n";
    check_error(&dir, text, "transform", &["does not apply to a homogeneous volume"]);
}

/// The blob as `density` (the reference), and as `smoke_density` beside
/// a decoy `density` of other values (the renamed file).
fn renamed_files(dir: &Path) -> (PathBuf, PathBuf) {
    let reference = write(dir, "named.f3d", &[field16("density", 1, blob)]);
    let renamed = write(
        dir,
        "renamed.f3d",
        &[field16("density", 1, |_| [3.0, 0.0, 0.0]), field16("smoke_density", 1, blob)],
    );
    (reference, renamed)
}

#[test]
fn a_renamed_field_binds_as_the_named_one() {
    let dir = tmp("fields");
    let (reference, renamed) = renamed_files(&dir);
    let text = |file: &Path, vol: &str, extra: &str| {
        format!(
            "[render]\nresolution = [16, 12]\nspp = 4\nseed = 3\nmax_volume_bounces = 2\n\
             [camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\nfov = 45\n\
             [[volumes]]\n{vol}\nfile = \"{}\"\n{extra}\n\
             [[lights]]\ntype = \"distant\"\ndirection = [0.5, 0.8, 0.3]\nirradiance = 3\n\
             [[lights]]\ntype = \"sky\"\nradiance = 0.1\n",
            file.display()
        )
    };
    for vol in ["shader = \"root_volume\"\nparams = { density_scale = 4.0 }", "group = \"smoke\""] {
        let a = render_text(&dir, &text(&reference, vol, "")).0;
        assert!(a.mean_rgb()[1] > 0.0);
        for query in ["smoke_density", "smoke:smoke_density"] {
            let b =
                render_text(&dir, &text(&renamed, vol, &format!("fields = {{ density = \"{query}\" }}"))).0;
            assert_bits_equal(&a, &b, &format!("{vol}: fields = {query}"));
        }
        // Without the binding the decoy binds, and the image differs.
        let decoy = render_text(&dir, &text(&renamed, vol, "")).0;
        assert!(max_relative_difference(&a, &decoy) > 0.01, "{vol}");
    }
}

#[test]
fn field_binding_errors_name_the_key() {
    let dir = tmp("field-errors");
    let (_, renamed) = renamed_files(&dir);
    let text = |vol: &str, extra: &str| {
        format!(
            "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n[[volumes]]\n{vol}\nfile = \"{}\"\n{extra}\n",
            renamed.display()
        )
    };
    let root = "shader = \"root_volume\"";
    check_error(
        &dir,
        &text(root, "fields = { density = \"smoke_dens\" }"),
        "fields",
        &["smoke_dens", "no such field", "smoke:density", "smoke:smoke_density"],
    );
    check_error(&dir, &text(root, "fields = { density = 1 }"), "fields", &["`density`", "name of a field"]);
    check_error(
        &dir,
        &text(root, "fields = { densty = \"smoke_density\" }"),
        "fields",
        &["densty", "no input parameter", "density_scale"],
    );
    check_error(
        &dir,
        &text(root, "fields = { ms_octaves = \"smoke_density\" }"),
        "fields",
        &["ms_octaves", "constant of the volume"],
    );
    check_error(
        &dir,
        &text("group = \"smoke\"", "fields = { \"remap.density\" = \"smoke_density\" }"),
        "fields",
        &["remap.density", "no layer of the group reads"],
    );
    // A vector field for a float parameter: the binding's type rule.
    let vectors = write(&dir, "vectors.f3d", &[field16("density", 1, blob), field16("vel", 3, |_| [1.0; 3])]);
    let with = |extra: &str| {
        format!(
            "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n[[volumes]]\n{root}\nfile = \"{}\"\n{extra}\n",
            vectors.display()
        )
    };
    check_error(&dir, &with("fields = { density = \"vel\" }"), "fields", &["3-component field", "`density`"]);
    // A bad instance value of a rebound parameter is still the params' fault.
    check_error(
        &dir,
        &with("fields = { density = \"smoke:density\" }\nparams = { density = \"thick\" }"),
        "params",
        &["`density`"],
    );
    let procedural = format!(
        "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n[[volumes]]\n{root}\nmin = [-1, -1, -1]\n\
         max = [1, 1, 1]\nfields = {{ density = \"smoke_density\" }}\n"
    );
    check_error(&dir, &procedural, "fields", &["needs a volume file"]);
}
