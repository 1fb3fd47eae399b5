//! Velocity motion blur of shaded volumes (issue 27, part 2;
//! `runtime/src/media/volume/velocity.rs`).
//!
//! 1. Unused blur costs nothing: a zero-width shutter (at time 0 and at
//!    0.3), `velocity_scale = 0`, or a velocity grid of zeros renders bit
//!    for bit what the same scene renders without the key (tracking and
//!    decoupled, with the media light on).
//! 2. A uniform velocity: the blurred render equals the average of 16
//!    renders of the rigidly translated fields (their mapping shifted by
//!    `v t_i`, `t_i` the stratified midpoints of the shutter), over 4x4
//!    pixel blocks of luminance: `|z| = |difference of means| / combined
//!    standard error < 4.5` in every block (a false alarm ~7e-6 per block
//!    for near-normal means; the standard error has a relative 1e-5
//!    floor, as in transport_media_light.rs), and the chi-square over the blocks within
//!    5 standard deviations of its degrees of freedom. The standard errors
//!    are the films' per-pixel ones (which treat the stratified samples as
//!    independent, so they overestimate: the test is conservative). Also
//!    the blur must differ from the unblurred render (the test has power).
//!    Tracking with shadow rays, indirect bounces and the media light;
//!    then decoupled marching.
//! 3. A thin sheet moving fast (16 voxels, 4 occupancy blocks, over the
//!    shutter): zero majorant violations, and the image mean within 4.5
//!    standard errors of the 16-time average (with a relative 1e-5 floor
//!    on the standard error, for f32 rounding where only sky is seen).
//! 4. A swirl: `coefficients` at points equal the shader's coefficients
//!    of the fields read at `x - s v(x) t` computed here through the field
//!    API (`v` analytic, linear, so trilinear lookups are exact), for
//!    density and heat alike; unmoved at `t = 0`; nothing where `x'`
//!    leaves the content.
//! 5. Errors name the scene file, the line and the key.
//! 6. A moving container (two motion samples of its mapping) with a
//!    velocity inside: equal to the 16-time average of static fields
//!    translated by both motions, as in 2.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use glam::{DMat4, DVec3, Vec3};
use nimbus_runtime::build::{Overrides, parse};
use nimbus_runtime::field::{Box3i, DenseField, Field, FieldData, Interp, Mapping, MatrixMapping, Precision};
use nimbus_runtime::film::Film;
use nimbus_runtime::io::f3d;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::media::volume::{ShadedVolume, VelocityOptions, VolumeOptions, compile};
use nimbus_runtime::render::{RenderStats, Silent, render};

const SHADER: &str = "volume blur(float density = 0.0, float heat = 0.0) {
    Ci = absorption() * (0.5 * density) + isotropic() * (2.0 * density) + emission() * (1.5 * heat);
}";

fn tmp(name: &str) -> PathBuf {
    let d = nimbus_tests::fresh_dir(&format!("velocity-{name}"));
    std::fs::write(d.join("blur.osl"), SHADER).unwrap();
    d
}

/// A dense field over the world box `[lo, hi]` with `res` voxels, each
/// voxel's value `f(centre)`.
fn dense(
    attr: &str,
    res: [u32; 3],
    lo: DVec3,
    hi: DVec3,
    comps: usize,
    f: impl Fn(DVec3) -> [f64; 3],
) -> Field {
    let b = Box3i::from_res(res);
    let mut d = DenseField::zeros(b, b, comps, Precision::F32).unwrap();
    let r = DVec3::new(f64::from(res[0]), f64::from(res[1]), f64::from(res[2]));
    for k in 0..res[2] as i32 {
        for j in 0..res[1] as i32 {
            for i in 0..res[0] as i32 {
                let c = lo + (hi - lo) * (DVec3::new(f64::from(i), f64::from(j), f64::from(k)) + 0.5) / r;
                let v = f(c);
                for (ci, x) in v.iter().take(comps).enumerate() {
                    d.set_voxel([i, j, k], ci, *x).unwrap();
                }
            }
        }
    }
    Field::new("smoke", attr, Mapping::world_box(lo, hi).unwrap(), FieldData::Dense(d))
}

fn gauss(p: DVec3, c: DVec3, s: f64, a: f64) -> f64 {
    a * (-(p - c).length_squared() / (2.0 * s * s)).exp()
}

/// The blob of test 2: density and heat around `c`, in a 24x16x16 grid
/// over `[-1.5, -1, -1]..[1.5, 1, 1]` shifted by `shift`.
fn blob_fields(shift: DVec3) -> Vec<Field> {
    let (lo, hi) = (DVec3::new(-1.5, -1.0, -1.0) + shift, DVec3::new(1.5, 1.0, 1.0) + shift);
    let c = DVec3::new(-0.3, 0.0, 0.0) + shift;
    let res = [24, 16, 16];
    vec![
        dense("density", res, lo, hi, 1, |p| [gauss(p, c, 0.35, 3.0), 0.0, 0.0]),
        dense("heat", res, lo, hi, 1, |p| [gauss(p, c + DVec3::new(0.1, -0.1, 0.0), 0.2, 2.0), 0.0, 0.0]),
    ]
}

/// A vector field `v(p)` on the grid of `like`.
fn velocity_like(like: &Field, attr: &str, v: impl Fn(DVec3) -> DVec3) -> Field {
    let dw = like.data_window();
    let res = [0, 1, 2].map(|a| (dw.max[a] - dw.min[a] + 1) as u32);
    let (lo, hi) = like.world_bounds(0.0);
    dense(attr, res, DVec3::from_array(lo), DVec3::from_array(hi), 3, |p| v(p).to_array())
}

fn write(dir: &Path, name: &str, fields: &[Field]) -> PathBuf {
    let path = dir.join(name);
    let refs: Vec<&Field> = fields.iter().collect();
    f3d::write(&path, &refs).unwrap();
    path
}

/// A scene around one shaded volume of `file` (`volume_extra`: more keys
/// of the `[[volumes]]` table).
fn scene(
    dir: &Path,
    file: &Path,
    shutter: [f32; 2],
    method: &str,
    spp: u32,
    seed: u32,
    volume_extra: &str,
) -> String {
    format!(
        r#"
[render]
resolution = [32, 24]
spp = {spp}
seed = {seed}
method = "{method}"
max_volume_bounces = 4
threads = 2
[camera]
position = [0, 0, 4]
look_at = [0, 0, 0]
fov = 50
shutter = [{}, {}]
[[lights]]
type = "distant"
direction = [0.5, 0.8, 0.3]
irradiance = 3
[[lights]]
type = "sky"
radiance = 0.1
[[volumes]]
shader = "{}"
file = "{}"
{volume_extra}
"#,
        shutter[0],
        shutter[1],
        dir.join("blur.osl").display(),
        file.display()
    )
}

fn render_text(dir: &Path, text: &str) -> (Film, RenderStats) {
    let s = parse(&dir.join("scene.toml"), text, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    render(&s, &Silent, &AtomicBool::new(false)).unwrap()
}

fn assert_bits_equal(a: &Film, b: &Film, what: &str) {
    for ((n, av), (_, bv)) in a.channels().iter().zip(&b.channels()) {
        for (i, (x, y)) in av.iter().zip(bv).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "{what}: channel {n} pixel {i}: {x} vs {y}");
        }
    }
}

#[test]
fn unused_blur_is_bit_identical() {
    let dir = tmp("unused");
    let mut fields = blob_fields(DVec3::ZERO);
    fields.push(velocity_like(&fields[0], "vel", |_| DVec3::new(0.8, 0.3, 0.0)));
    fields.push(velocity_like(&fields[0], "still", |_| DVec3::ZERO));
    let file = write(&dir, "blob.f3d", &fields);
    for method in ["tracking", "decoupled"] {
        for (shutter, extra) in [
            ([0.0, 0.0], "velocity = \"vel\""),
            ([0.3, 0.3], "velocity = \"vel\"\nvelocity_scale = 2.0"),
            ([-0.25, 0.25], "velocity = \"vel\"\nvelocity_scale = 0.0"),
            ([-0.25, 0.25], "velocity = \"still\""),
        ] {
            let plain = render_text(&dir, &scene(&dir, &file, shutter, method, 4, 3, "")).0;
            let keyed = render_text(&dir, &scene(&dir, &file, shutter, method, 4, 3, extra)).0;
            assert!(plain.mean_rgb()[1] > 0.0);
            assert_bits_equal(&plain, &keyed, &format!("{method}, shutter {shutter:?}, {extra}"));
        }
    }
}

/// Per 4x4 block of pixels: (mean luminance, variance of that mean).
fn blocks(films: &[Film]) -> Vec<(f64, f64)> {
    let (w, h) = (films[0].width, films[0].height);
    let n = films.len() as f64;
    let mut out = Vec::new();
    for by in (0..h).step_by(4) {
        for bx in (0..w).step_by(4) {
            let (mut m, mut v, mut c) = (0.0, 0.0, 0.0);
            for y in by..(by + 4).min(h) {
                for x in bx..(bx + 4).min(w) {
                    for f in films {
                        let p = f.pixel(x, y);
                        m += p.luminance() / n;
                        v += p.variance_of_mean(3).unwrap() / (n * n);
                    }
                    c += 1.0;
                }
            }
            out.push((m / c, v / (c * c)));
        }
    }
    out
}

/// (largest |z|, chi-square) of two block images.
fn z_stats(a: &[(f64, f64)], b: &[(f64, f64)]) -> (f64, f64) {
    let mut zmax = 0.0f64;
    let mut chi2 = 0.0;
    for ((ma, va), (mb, vb)) in a.iter().zip(b) {
        // Plus a relative 1e-5 (as transport_media_light.rs): blocks of
        // sky alone have a standard error ~1e-11, below the rounding of
        // transmittances of 1 - 1e-8 through a gaussian's far tail.
        let se = (va + vb).sqrt() + 1e-5 * ma.abs().max(mb.abs());
        let z = (ma - mb) / se;
        zmax = zmax.max(z.abs());
        chi2 += z * z;
    }
    (zmax, chi2)
}

/// Renders `text_at(time)` for the 16 stratified midpoints of `shutter`.
fn sixteen(shutter: [f32; 2], mut render_at: impl FnMut(f64, u32) -> Film) -> Vec<Film> {
    (0..16u32)
        .map(|i| {
            let t = f64::from(shutter[0]) + f64::from(shutter[1] - shutter[0]) * (f64::from(i) + 0.5) / 16.0;
            render_at(t, i)
        })
        .collect()
}

#[test]
fn uniform_velocity_matches_translated_renders() {
    let dir = tmp("uniform");
    let v = DVec3::new(0.8, 0.3, 0.0);
    let shutter = [-0.5f32, 0.5];
    let mut fields = blob_fields(DVec3::ZERO);
    fields.push(velocity_like(&fields[0], "vel", |_| v));
    let file = write(&dir, "blob.f3d", &fields);
    for (method, spp, ref_spp) in [("tracking", 128, 32), ("decoupled", 64, 16)] {
        let blur_text = scene(&dir, &file, shutter, method, spp, 11, "velocity = \"vel\"");
        let (blur, stats) = render_text(&dir, &blur_text);
        let refs = sixteen(shutter, |t, i| {
            let f = write(&dir, &format!("ref_{i}.f3d"), &blob_fields(v * t));
            render_text(&dir, &scene(&dir, &f, [0.0, 0.0], method, ref_spp, 100 + i, "")).0
        });
        let still = render_text(&dir, &scene(&dir, &file, [0.0, 0.0], method, spp, 12, "")).0;
        let (b, r, s) = (blocks(std::slice::from_ref(&blur)), blocks(&refs), blocks(&[still]));
        let (zmax, chi2) = z_stats(&b, &r);
        let (zstill, chi2_still) = z_stats(&b, &s);
        let dof = b.len() as f64;
        println!(
            "{method}: blur {spp} spp vs 16 x {ref_spp} spp: {} blocks of 4x4 px, max |z| {zmax:.2}, \
             chi2 {chi2:.1} (dof {dof}); vs the unblurred render max |z| {zstill:.1}, chi2 {chi2_still:.0}; \
             majorant violations {}",
            b.len(),
            stats.counters.majorant_violations
        );
        assert!(zmax < 4.5, "{method}: max |z| {zmax}");
        assert!(chi2 < dof + 5.0 * (2.0 * dof).sqrt(), "{method}: chi2 {chi2} for {dof} blocks");
        assert!(
            zstill > 6.0 && chi2_still > 2.0 * dof,
            "{method}: the blur must show: max |z| against the still render {zstill}"
        );
        if method == "tracking" {
            assert_eq!(stats.counters.majorant_violations, 0);
        }
    }
}

/// Mean luminance of `films` (averaged) and the variance of that mean.
fn image_mean(films: &[Film]) -> (f64, f64) {
    let n = films.len() as f64;
    let (mut m, mut v, mut c) = (0.0, 0.0, 0.0);
    for f in films {
        for p in f.pixels() {
            m += p.luminance() / n;
            v += p.variance_of_mean(3).unwrap() / (n * n);
            c += 1.0 / n;
        }
    }
    (m / c, v / (c * c))
}

/// A one-voxel sheet of density across x in a 64x8x8 grid over
/// `[-2, -0.5, -0.5]..[2, 0.5, 0.5]` (voxels 1/16 wide along x), shifted.
fn sheet_fields(shift: DVec3) -> Vec<Field> {
    let (lo, hi) = (DVec3::new(-2.0, -0.5, -0.5) + shift, DVec3::new(2.0, 0.5, 0.5) + shift);
    // The centre of voxel 16: one voxel layer set.
    let x0 = -2.0 + 16.5 / 16.0 + shift.x;
    vec![dense("density", [64, 8, 8], lo, hi, 1, |p| {
        [if (p.x - x0).abs() < 0.01 { 20.0 } else { 0.0 }, 0.0, 0.0]
    })]
}

#[test]
fn majorants_hold_for_a_fast_thin_sheet() {
    let dir = tmp("sheet");
    // 2 units per unit time over [0, 0.5]: 1 unit, 16 voxels, 4 blocks.
    let v = DVec3::new(2.0, 0.0, 0.0);
    let shutter = [0.0f32, 0.5];
    let mut fields = sheet_fields(DVec3::ZERO);
    fields.push(velocity_like(&fields[0], "vel", |_| v));
    let file = write(&dir, "sheet.f3d", &fields);
    let (blur, stats) =
        render_text(&dir, &scene(&dir, &file, shutter, "tracking", 64, 5, "velocity = \"vel\""));
    let refs = sixteen(shutter, |t, i| {
        let f = write(&dir, &format!("ref_{i}.f3d"), &sheet_fields(v * t));
        render_text(&dir, &scene(&dir, &f, [0.0, 0.0], "tracking", 16, 200 + i, "")).0
    });
    let (mb, vb) = image_mean(std::slice::from_ref(&blur));
    let (mr, vr) = image_mean(&refs);
    let z = (mb - mr) / ((vb + vr).sqrt() + 1e-5 * mr.abs());
    println!(
        "sheet: blur 32x24 px x 64 spp vs 16 x 16 spp: mean {mb:.5} vs {mr:.5}, z {z:.2}; \
         majorant violations {}",
        stats.counters.majorant_violations
    );
    assert_eq!(stats.counters.majorant_violations, 0, "majorant violations");
    assert!(z.abs() < 4.5, "z {z}");
}

#[test]
fn swirl_reads_fields_at_the_displaced_point() {
    let dir = tmp("swirl");
    let fields = blob_fields(DVec3::ZERO);
    let c = DVec3::new(-0.2, 0.1, 0.0);
    let omega = 1.3;
    // A rotation about z through c: linear, so trilinear lookups are exact
    // away from the grid's edge voxels.
    let swirl = move |p: DVec3| DVec3::new(-(p.y - c.y), p.x - c.x, 0.3 * (p.x - c.x)) * omega;
    let mut all = fields.clone();
    all.push(velocity_like(&fields[0], "vel", swirl));
    let path = write(&dir, "swirl.f3d", &all);
    let file = nimbus_runtime::io::open(&path).unwrap();
    let module = compile::compile_source("blur.osl", SHADER).unwrap();
    let scale = 0.7f32;
    let opts = VolumeOptions {
        velocity: Some(VelocityOptions { grid: "vel".into(), scale, shutter: [-0.5, 0.5], linear: None }),
        ..VolumeOptions::default()
    };
    let vol = ShadedVolume::new(&module, &[], Some(&file), &opts).unwrap();
    assert!(vol.velocity().is_some());
    let reloaded: Vec<std::sync::Arc<Field>> =
        ["density", "heat"].iter().map(|n| file.load(n).unwrap()).collect();
    let at = |f: &Field, q: DVec3| f.sample_world(q, 0.0, Interp::Linear)[0];
    let mut checked = 0;
    for (k, &t) in [-0.5f32, -0.2, 0.0, 0.13, 0.5].iter().enumerate() {
        for j in 0..40 {
            let h = (j * 7 + k * 13) as f32;
            let p = Vec3::new(-0.9 + 0.045 * h % 1.4, -0.6 + (0.031 * h) % 1.1, -0.5 + (0.017 * h) % 1.0);
            let q = p.as_dvec3() - swirl(p.as_dvec3()) * f64::from(scale) * f64::from(t);
            let got = vol.coefficients(p, Vec3::NEG_Z, t, &RayContext::NONE).expect("inside");
            let (d, e) = (at(&reloaded[0], q), at(&reloaded[1], q));
            let (want_a, want_e) = (0.5 * d, 1.5 * e);
            let tol = |w: f32| 2e-4 * w.abs() + 1e-5;
            assert!(
                (got.sigma_a.x - want_a).abs() <= tol(want_a),
                "t {t} p {p}: sigma_a {} vs {want_a}",
                got.sigma_a.x
            );
            assert!(
                (got.emission.x - want_e).abs() <= tol(want_e),
                "t {t} p {p}: emission {} vs {want_e}",
                got.emission.x
            );
            checked += 1;
        }
    }
    println!("swirl: {checked} points checked against the field API");
    // A point whose displaced point leaves the content has nothing, though
    // it lies in the grown bounds.
    let edge = Vec3::new(1.45, 0.95, 0.0);
    assert!(vol.bounds().contains(edge));
    let q = edge.as_dvec3() - swirl(edge.as_dvec3()) * f64::from(scale) * 0.5;
    assert!(q.y > 1.0 || q.x > 1.5 || q.x < -1.5, "the test point must leave: {q}");
    assert!(vol.coefficients(edge, Vec3::NEG_Z, 0.5, &RayContext::NONE).is_none());
}

#[test]
fn errors_name_the_file_line_and_key() {
    let dir = tmp("errors");
    let file = write(&dir, "blob.f3d", &blob_fields(DVec3::ZERO));
    let scene_path = dir.join("scene.toml");
    let check = |extra: &str, key: &str, words: &[&str]| {
        let text = scene(&dir, &file, [-0.25, 0.25], "tracking", 1, 0, extra);
        let e = parse(&scene_path, &text, &Overrides::default()).unwrap_err();
        let line = text.lines().position(|l| l.starts_with(&format!("{key} ="))).unwrap() + 1;
        let msg = e.to_string();
        println!("{msg}");
        assert_eq!(e.key.as_deref(), Some(key), "{msg}");
        assert_eq!(e.line, Some(line), "{msg}");
        assert!(msg.contains(&scene_path.display().to_string()), "{msg}");
        for w in words {
            assert!(msg.contains(w), "`{w}` in: {msg}");
        }
    };
    check("velocity = \"vel\"", "velocity", &["blob.f3d", "smoke:density", "smoke:heat", "vel"]);
    check("velocity = \"density\"", "velocity", &["blob.f3d", "smoke:density", "vector grid"]);
    check("velocity = \"heat\"\nvelocity_scale = nan", "velocity_scale", &["finite"]);
    check("velocity_scale = 2.0", "velocity_scale", &["velocity"]);
    // Without a file: a procedural volume.
    let text = scene(&dir, &file, [-0.25, 0.25], "tracking", 1, 0, "").replace(
        &format!("file = \"{}\"", file.display()),
        "shape = \"box\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\nvelocity = \"vel\"",
    );
    let e = parse(&scene_path, &text, &Overrides::default()).unwrap_err();
    println!("{e}");
    assert_eq!(e.key.as_deref(), Some("velocity"), "{e}");
    assert!(e.line.is_some() && e.to_string().contains("needs a volume file"), "{e}");
}

#[test]
fn moving_container_with_internal_velocity() {
    // The container's mapping moves by `u t` (two motion samples) and the
    // velocity inside it is `v`: at time t the fields are read at
    // `x - v t` through the mapping at t, so the content sits at
    // `(u + v) t`: the reference translates static fields by that.
    let dir = tmp("container");
    let (u, v) = (DVec3::new(0.4, 0.0, 0.0), DVec3::new(0.0, 0.6, 0.0));
    let shutter = [-0.5f32, 0.5];
    let moving = |f: &Field| {
        let (lo, hi) = f.world_bounds(0.0);
        let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
        let at = |t: f64| DMat4::from_translation(lo + u * t) * DMat4::from_scale(hi - lo);
        let m = MatrixMapping::new(vec![(-0.5, at(-0.5)), (0.5, at(0.5))]).unwrap();
        let mut f = f.clone();
        f.mapping = Mapping::Matrix(m);
        f
    };
    let mut fields = blob_fields(DVec3::ZERO);
    fields.push(velocity_like(&fields[0], "vel", |_| v));
    let fields: Vec<Field> = fields.iter().map(moving).collect();
    let file = write(&dir, "moving.f3d", &fields);
    let (blur, stats) =
        render_text(&dir, &scene(&dir, &file, shutter, "tracking", 128, 21, "velocity = \"vel\""));
    let refs = sixteen(shutter, |t, i| {
        let f = write(&dir, &format!("ref_{i}.f3d"), &blob_fields((u + v) * t));
        render_text(&dir, &scene(&dir, &f, [0.0, 0.0], "tracking", 32, 300 + i, "")).0
    });
    let (b, r) = (blocks(std::slice::from_ref(&blur)), blocks(&refs));
    let (zmax, chi2) = z_stats(&b, &r);
    let dof = b.len() as f64;
    println!(
        "moving container: blur 128 spp vs 16 x 32 spp: {} blocks, max |z| {zmax:.2}, chi2 {chi2:.1} \
         (dof {dof}); majorant violations {}",
        b.len(),
        stats.counters.majorant_violations
    );
    assert_eq!(stats.counters.majorant_violations, 0);
    assert!(zmax < 4.5, "max |z| {zmax}");
    assert!(chi2 < dof + 5.0 * (2.0 * dof).sqrt(), "chi2 {chi2} for {dof} blocks");
}
