//! Shaded volumes: binding precedence, lazy field loading, the guard, and
//! transport through shaded media against analytic answers and the
//! built-in homogeneous medium.

use crate::render_common;

use std::sync::Arc;

use glam::Vec3;
use nimbus_lang::ir::Literal;
use nimbus_runtime::field::Field;
use nimbus_runtime::geometry::{Aabb, Ray};
use nimbus_runtime::io::{self, f3d};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::media::{HomogeneousMedium, Medium, MediumCoefficients, MediumRegion};
use nimbus_runtime::settings::Strategy;
use render_common::*;

fn tmp(name: &str) -> std::path::PathBuf {
    nimbus_tests::scratch_dir(&format!("shaded-volume-{name}"))
}

/// A constant dense 8^3 scalar field named `name` over [-1, 1]^3.
fn constant_field(name: &str, value: f64) -> Field {
    crate::field_common::constant_cube(name, name, 1.0, value)
}

fn unit_box() -> MediumRegion {
    MediumRegion::Box(Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)))
}

fn coeffs(v: &ShadedVolume, p: Vec3) -> MediumCoefficients {
    let mut c = MediumCoefficients::default();
    v.add_coefficients(p, Vec3::NEG_Z, 0.0, &RayContext::NONE, &mut c);
    c
}

const ABSORBER: &str =
    "volume absorber(float density = 1.0, float unused = 0.0) { Ci = absorption() * density; }";

#[test]
fn bound_field_beats_instance_value_beats_default() {
    let dir = tmp("precedence");
    let path = dir.join("two.f3d");
    f3d::write(&path, &[&constant_field("density", 2.0), &constant_field("temperature", 7.0)]).unwrap();
    let module = compile::compile_source("absorber.osl", ABSORBER).unwrap();
    let inst = vec![("density".to_string(), Literal::Float(5.0))];
    let opts = VolumeOptions { region: Some(unit_box()), ..VolumeOptions::default() };
    let p = Vec3::new(0.1, -0.2, 0.3);

    let default = ShadedVolume::new(&module, &[], None, &opts).unwrap();
    assert_eq!(coeffs(&default, p).sigma_a, Rgb::splat(1.0));
    let instance = ShadedVolume::new(&module, &inst, None, &opts).unwrap();
    assert_eq!(coeffs(&instance, p).sigma_a, Rgb::splat(5.0));
    let file = io::open(&path).unwrap();
    let field = ShadedVolume::new(&module, &inst, Some(&file), &opts).unwrap();
    let s = coeffs(&field, p).sigma_a;
    assert!((s - Rgb::splat(2.0)).abs().max_element() < 1e-6, "{s}");
    // Outside the volume: nothing, and no shader call.
    let before = field.stats().evals;
    assert_eq!(coeffs(&field, Vec3::new(0.0, 3.0, 0.0)), MediumCoefficients::default());
    assert_eq!(field.stats().evals, before);
}

#[test]
fn only_bound_fields_are_loaded() {
    let dir = tmp("lazy");
    let path = dir.join("two.f3d");
    f3d::write(&path, &[&constant_field("density", 2.0), &constant_field("temperature", 7.0)]).unwrap();
    let module = compile::compile_source("absorber.osl", ABSORBER).unwrap();
    let file = io::open(&path).unwrap();
    let di = file.find("density").unwrap();
    let ti = file.find("temperature").unwrap();
    assert!(file.loaded(di).is_none() && file.loaded(ti).is_none());
    let v = ShadedVolume::new(&module, &[], Some(&file), &VolumeOptions::default()).unwrap();
    assert!(file.loaded(di).is_some(), "the bound field is loaded");
    assert!(file.loaded(ti).is_none(), "the unbound field stays on disk");
    assert_eq!(v.bound_fields().len(), 1);
    assert_eq!(v.bound_fields()[0].param, "density");
}

#[test]
fn field_type_mismatch_and_constant_params_are_errors() {
    let dir = tmp("mismatch");
    let path = dir.join("d.f3d");
    f3d::write(&path, &[&constant_field("density", 1.0), &constant_field("ms_octaves", 1.0)]).unwrap();
    let file = io::open(&path).unwrap();
    let m = compile::compile_source(
        "ms.osl",
        "volume v(float density = 1, int ms_octaves = 8) { Ci = absorption() * density; }",
    )
    .unwrap();
    let e = ShadedVolume::new(&m, &[], Some(&file), &VolumeOptions::default()).unwrap_err();
    assert!(e.contains("ms_octaves") && e.contains("must not be bound") && e.contains("d.f3d"), "{e}");
    let m = compile::compile_source("int.osl", "volume v(int density = 1) { Ci = absorption() * density; }")
        .unwrap();
    let e = ShadedVolume::new(&m, &[], Some(&file), &VolumeOptions::default()).unwrap_err();
    assert!(e.contains("cannot bind to parameter `density` of type int"), "{e}");
    let m = compile::compile_source("a.osl", ABSORBER).unwrap();
    let e = ShadedVolume::new(
        &m,
        &[("nope".into(), Literal::Float(1.0))],
        None,
        &VolumeOptions { region: Some(unit_box()), ..Default::default() },
    )
    .unwrap_err();
    assert!(e.contains("no parameter `nope`"), "{e}");
}

#[test]
fn nan_inf_and_negative_coefficients_are_guarded_and_counted() {
    // exp(1000) is +Inf in f32. As in OSL, `emission() * w` scales every
    // coefficient of the emission closure, so its zero sigma_a times Inf is
    // NaN in channel 0: sigma_a = (-2 + NaN, 1, 0.5), emission = (Inf, 0,
    // 0.25), sigma_s = (1, -1, 2).
    let src = "volume bad(float k = 1000.0) {\n\
               Ci = absorption() * color(-2.0, 1.0, 0.5) + henyey_greenstein(0.3) * color(1.0, -1.0, 2.0)\n\
                    + emission() * color(exp(k), 0.0, 0.25);\n}";
    let m = compile::compile_source("bad.osl", src).unwrap();
    // The procedural majorant sees the same guarded values, so the volume
    // builds and its extinction is finite.
    let v =
        ShadedVolume::new(&m, &[], None, &VolumeOptions { region: Some(unit_box()), ..Default::default() })
            .unwrap();
    let c = coeffs(&v, Vec3::ZERO);
    assert_eq!(c.sigma_a, Rgb::new(0.0, 1.0, 0.5));
    assert_eq!(c.emission, Rgb::new(0.0, 0.0, 0.25));
    assert_eq!(c.lobe_count, 1);
    assert_eq!(c.lobes[0].sigma_s, Rgb::new(1.0, 0.0, 2.0));
    assert!(c.sigma_t().is_finite());
    let s = v.stats();
    assert_eq!(s.evals, 1);
    // The NaN sigma_a, the infinite emission, the negative sigma_s.
    assert_eq!(s.guarded, 3, "{s:?}");
    assert!(s.nonfinite_results >= 2, "{s:?}");
    assert!(c.sigma_t().max_element() <= v_majorant_at(&v, Vec3::ZERO));
}

/// The largest majorant of the segments through `p` along +x.
fn v_majorant_at(v: &ShadedVolume, p: Vec3) -> f32 {
    let mut segs = Vec::new();
    let ray = Ray::new(p - Vec3::X * 5.0, Vec3::X, 0.0);
    v.segments(&ray, 0.0, f32::INFINITY, &mut segs);
    segs.iter().filter(|s| s.t0 <= 5.0 && 5.0 <= s.t1).map(|s| s.sigma_maj).fold(0.0, f32::max)
}

/// The root shader's multiple-scattering controls become the volume's
/// constants: defaults, or instance values.
#[test]
fn root_volume_ms_controls_are_volume_constants() {
    let m = compile::compile_library("root_volume").unwrap();
    let opts = VolumeOptions { region: Some(unit_box()), ..Default::default() };
    let v = ShadedVolume::new(&m, &[], None, &opts).unwrap();
    assert_eq!(v.ms(), nimbus_runtime::media::MsParams::default());
    let inst = vec![
        ("ms_octaves".to_string(), Literal::Int(3)),
        ("ms_attenuation".to_string(), Literal::Float(0.25)),
    ];
    let v = ShadedVolume::new(&m, &inst, None, &opts).unwrap();
    assert_eq!((v.ms().octaves, v.ms().attenuation, v.ms().contribution), (3, 0.25, 0.5));
    assert_eq!(coeffs(&v, Vec3::ZERO).ms, v.ms());
    let bad = vec![("ms_contribution".to_string(), Literal::Float(1.5))];
    assert!(ShadedVolume::new(&m, &bad, None, &opts).unwrap_err().contains("ms_contribution"));
}

/// A uniformly emitting, purely absorbing box seen along its axis: L =
/// Le / sigma_a (1 - exp(-sigma_a d)), d = 2. A 0.5-degree field of view
/// keeps every ray's chord within 1e-5 of 2. 2000 paths; 4.5 sigma.
#[test]
fn emitting_absorbing_box_matches_the_analytic_radiance() {
    let (sigma_a, le) = (0.7f32, Rgb::new(0.5, 1.0, 2.0));
    let src = "volume glow(float sa = 0, color le = 0) { Ci = absorption() * sa + emission() * le; }";
    let m = compile::compile_source("glow.osl", src).unwrap();
    let inst =
        vec![("sa".to_string(), Literal::Float(sigma_a)), ("le".to_string(), Literal::Triple(le.to_array()))];
    let v =
        ShadedVolume::new(&m, &inst, None, &VolumeOptions { region: Some(unit_box()), ..Default::default() })
            .unwrap();
    let st = settings(3, 3, Strategy::Mis);
    let cam = camera(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 0.5, 3, 3);
    let sc = scene(st, cam, vec![], vec![], vec![Medium::Shaded(Arc::new(v))]);
    let est = estimate(&sc, [1.5, 1.5], 2000, 3);
    let expect = le / sigma_a * (1.0 - (-sigma_a * 2.0f32).exp());
    for c in 0..3 {
        let tol = 4.5 * est.stderr[c] + 1e-4 * expect[c];
        assert!(
            (est.mean[c] - expect[c]).abs() <= tol,
            "channel {c}: {} vs {} (tol {tol})",
            est.mean[c],
            expect[c]
        );
    }
}

/// The same fog as a shaded volume and as the built-in homogeneous medium
/// agree within noise (different majorants, so different random streams):
/// independent estimates at three pixels, 4.5 sigma per channel.
#[test]
fn shaded_homogeneous_fog_equals_the_builtin_medium() {
    let (sa, ss, g) = (Rgb::new(0.2, 0.3, 0.1), Rgb::new(0.9, 0.6, 1.2), 0.4f32);
    let src = "volume fog(color sa = 0, color ss = 0, float g = 0) { Ci = absorption() * sa + henyey_greenstein(g) * ss; }";
    let m = compile::compile_source("fog.osl", src).unwrap();
    let inst = vec![
        ("sa".to_string(), Literal::Triple(sa.to_array())),
        ("ss".to_string(), Literal::Triple(ss.to_array())),
        ("g".to_string(), Literal::Float(g)),
    ];
    let shaded =
        ShadedVolume::new(&m, &inst, None, &VolumeOptions { region: Some(unit_box()), ..Default::default() })
            .unwrap();
    let builtin = HomogeneousMedium {
        region: unit_box(),
        sigma_a: sa,
        sigma_s: ss,
        g,
        emission: Rgb::ZERO,
        ms: Default::default(),
    };
    let lights = || vec![Light::distant(Vec3::new(0.3, 1.0, 0.4).normalize(), Rgb::splat(3.0), 0.0)];
    let mk = |media: Vec<Medium>| {
        scene(
            settings(8, 8, Strategy::Mis),
            camera(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 30.0, 8, 8),
            vec![],
            lights(),
            media,
        )
    };
    let a = mk(vec![Medium::Shaded(Arc::new(shaded))]);
    let b = mk(vec![Medium::Homogeneous(builtin)]);
    for px in [[4.5, 4.5], [2.5, 5.5], [6.5, 1.5]] {
        let ea = estimate(&a, px, 3000, 11);
        let eb = estimate(&b, px, 3000, 12);
        assert_agree(&format!("pixel {px:?}"), ea, eb);
    }
}

/// The procedural majorant grid bounds a spatially varying shader: no
/// tentative collision of a transmittance estimate sees sigma_t above its
/// segment's majorant (sampled along many rays).
#[test]
fn procedural_majorant_bounds_a_varying_shader() {
    let src = "volume wave(float k = 3) { float d = 0.5 + 0.5 * sin(k * P[0]) * cos(k * P[1]); Ci = absorption() * (4 * d); }";
    let m = compile::compile_source("wave.osl", src).unwrap();
    let v =
        ShadedVolume::new(&m, &[], None, &VolumeOptions { region: Some(unit_box()), ..Default::default() })
            .unwrap();
    let mut segs = Vec::new();
    let mut checked = 0;
    for i in 0..200u32 {
        let a = i as f32 * 0.7;
        let o = Vec3::new(2.5 * a.cos(), 0.3 * (a * 1.3).sin(), 2.5 * a.sin());
        let d = (Vec3::new(0.2 * (a * 2.1).sin(), 0.1, 0.0) - o).normalize();
        let ray = Ray::new(o, d, 0.0);
        segs.clear();
        v.segments(&ray, 0.0, f32::INFINITY, &mut segs);
        assert!(!segs.is_empty());
        for s in &segs {
            for k in 0..16 {
                let t = s.t0 + (s.t1 - s.t0) * (k as f32 + 0.5) / 16.0;
                let st = coeffs(&v, ray.at(t)).sigma_t().max_element();
                assert!(st <= s.sigma_maj, "sigma_t {st} above majorant {} at t {t}", s.sigma_maj);
                checked += 1;
            }
        }
    }
    assert!(checked > 1000);
}
