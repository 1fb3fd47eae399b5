//! Rays that start inside field volumes (issue 9's extremes suite): camera
//! and shadow rays whose origin lies inside a sparse density field under a
//! matrix mapping (grid DDA traversal) and under perspective and uniform
//! frustum mappings (kd-tree traversal of frustum buffers), with tracking
//! and with decoupled marching.
//!
//! The volume is a pure absorber `sigma_a = k density` read through a
//! shader with the field bound by name, seen against a unit sky, so a
//! camera ray's expected radiance and a shadow ray's expected
//! transmittance are both `exp(-k int density)` along the ray. The
//! reference integral is a brute-force midpoint sum of the field sampled
//! through its mapping exactly as bound fields are (trilinear in voxel
//! space), over the part of the ray inside the field's data window
//! (outside it the volume has no majorant segments, so nothing
//! attenuates). Tracking is unbiased: it must match within 4.5 standard
//! errors (a false alarm has probability ~1e-5 per case) plus 1e-3 for the
//! quadrature. Marching at its default step (1/64 of the occupied extent)
//! is biased by the step: it must match within 1% plus 4.5 standard errors.
//! Sensitivity, checked by planting a 3% error in the optical depth: 13 of
//! the 36 cases catch it (every marched camera ray, whose estimate is
//! nearly deterministic, and the longest ratio-tracked shadow rays); a
//! tracked camera ray is a binary estimate (2048 paths) and catches only
//! errors in transmittance above about 18%.

use crate::field_common;
use crate::transport_common;

use glam::DVec3;
use nimbus_lang::ir::Literal;
use nimbus_runtime::build::Scene;
use nimbus_runtime::field::{Field, FieldData, Interp, Mapping, Precision, SparseField};
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::io::{self, f3d};
use nimbus_runtime::lights::Light;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::Medium;
use nimbus_runtime::media::volume::{ShadedVolume, VolumeOptions, compile};
use nimbus_runtime::sampler::Sampler;
use nimbus_runtime::settings::Method;
use nimbus_runtime::sky::Sky;
use nimbus_runtime::transport::{Counters, transmittance};

const ABSORBER: &str =
    "volume absorber(float density = 0, float k = 1) { Ci = absorption() * (k * density); }";

/// A smooth density in [0, 1] that vanishes on the data window's border,
/// in every other 8^3 block (the rest empty, value 0): sparse, with
/// occupied and empty blocks along every ray.
fn density_field(mapping: Mapping) -> Field {
    let (ext, dw) = (field_common::EXTENTS, field_common::DATA_WINDOW);
    let mut s = SparseField::new(ext, dw, 1, Precision::F32, 3).unwrap();
    let size = [dw.max[0] - dw.min[0], dw.max[1] - dw.min[1], dw.max[2] - dw.min[2]];
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                let b = [(i - dw.min[0]) >> 3, (j - dw.min[1]) >> 3, (k - dw.min[2]) >> 3];
                if (b[0] + b[1] + b[2]) % 2 != 0 {
                    continue;
                }
                let u = [i - dw.min[0], j - dw.min[1], k - dw.min[2]];
                let bump: f64 =
                    (0..3).map(|a| (std::f64::consts::PI * u[a] as f64 / size[a] as f64).sin()).product();
                let wave = 0.75 + 0.25 * (0.7 * i as f64 + 0.4 * j as f64 - 0.5 * k as f64).sin();
                s.set_voxel([i, j, k], 0, bump * wave).unwrap();
            }
        }
    }
    Field::new("density", "density", mapping, FieldData::Sparse(s))
}

/// Brute-force optical depth of `k density` along `o + t d`, t in
/// [0, tmax], sampled through the field's mapping at time 0.
fn optical_depth(field: &Field, k: f64, o: DVec3, d: DVec3, tmax: f64) -> f64 {
    let at = field.mapping_at(0.0);
    let dw = field_common::DATA_WINDOW;
    let n = 40_000;
    let dt = tmax / n as f64;
    let mut tau = 0.0;
    for s in 0..n {
        let p = o + d * ((s as f64 + 0.5) * dt);
        let v = at.world_to_voxel(p);
        let inside = (0..3).all(|a| v[a] >= f64::from(dw.min[a]) && v[a] <= f64::from(dw.max[a]) + 1.0);
        if inside {
            tau += f64::from(field.sample(v.as_vec3(), Interp::Linear)[0]) * dt;
        }
    }
    k * tau
}

/// A scene with the absorber over `field` (written to and read back from a
/// Field3D file, as a scene would) and a unit sky.
fn scene(field: &Field, k: f32, method: Method, tag: &str) -> Scene {
    let dir = std::env::temp_dir().join(format!("nimbus_extremes_inside_{}_{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("density.f3d");
    f3d::write(&path, &[field]).unwrap();
    let file = io::open(&path).unwrap();
    let module = compile::compile_source("absorber.osl", ABSORBER).unwrap();
    let inst = vec![("k".to_string(), Literal::Float(k))];
    let opts = VolumeOptions { name: format!("absorber over {tag}"), ..VolumeOptions::default() };
    let v = ShadedVolume::new(&module, &inst, Some(&file), &opts).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    transport_common::scene(
        transport_common::settings(method),
        vec![Light::Sky(Sky::constant(Rgb::ONE))],
        vec![Medium::Shaded(std::sync::Arc::new(v))],
    )
}

/// Mean and standard error of `n` values.
fn mean_stderr(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Rays from a point inside the data window (a voxel near its centre,
/// mapped to world space), in three directions, long enough to leave the
/// field.
fn inside_rays(field: &Field) -> Vec<(DVec3, DVec3, f64)> {
    let at = field.mapping_at(0.0);
    let dw = field_common::DATA_WINDOW;
    let c = DVec3::new(
        f64::from(dw.min[0] + dw.max[0]) * 0.5 + 0.3,
        f64::from(dw.min[1] + dw.max[1]) * 0.5 + 0.2,
        f64::from(dw.min[2] + dw.max[2]) * 0.5 + 0.6,
    );
    let o = at.voxel_to_world(c);
    let (lo, hi) = field.world_bounds(0.0);
    let diag = (DVec3::from_array(hi) - DVec3::from_array(lo)).length();
    [DVec3::new(0.3, 0.9, -0.2), DVec3::new(-0.8, 0.1, 0.5), DVec3::new(0.2, -0.4, -0.9)]
        .into_iter()
        .map(|d| (o, d.normalize(), 1.5 * diag))
        .collect()
}

#[test]
fn rays_starting_inside_matrix_and_frustum_fields_match_a_brute_force_march() {
    let mut failures = Vec::new();
    let mut cases = 0;
    for (name, mapping) in field_common::mappings() {
        if !matches!(name, "matrix" | "frustum_perspective" | "frustum_uniform") {
            continue;
        }
        let field = density_field(mapping);
        for (ri, (o, d, tmax)) in inside_rays(&field).into_iter().enumerate() {
            // k chosen so the optical depth is about 1.5 whatever the
            // mapping's scale.
            let tau1 = optical_depth(&field, 1.0, o, d, tmax);
            assert!(tau1 > 0.0, "{name} ray {ri}: the ray sees no density");
            let k = 1.5 / tau1;
            let want = (-1.5f64).exp();
            let ray = Ray::new(o.as_vec3(), d.as_vec3(), 0.0);
            for method in [Method::Tracking, Method::Decoupled] {
                let sc = scene(&field, k as f32, method, &format!("{name}_{ri}_{method:?}"));
                // Camera ray from inside: the radiance seen through the
                // absorber is the sky times its transmittance.
                let cam: Vec<f64> =
                    transport_common::samples(&sc, ray, 2048, 7).iter().map(|s| f64::from(s.l[1])).collect();
                // Shadow ray from inside: ratio tracking (or marching).
                let mut segs = Vec::new();
                let mut ctr = Counters::default();
                let shadow: Vec<f64> = (0..2048)
                    .map(|i| {
                        let mut s = Sampler::new(3, 0, 0, i);
                        s.start_vertex(1);
                        f64::from(transmittance(&sc, &ray, tmax as f32, &mut s, &mut segs, &mut ctr)[1])
                    })
                    .collect();
                for (what, v) in [("camera", &cam), ("shadow", &shadow)] {
                    cases += 1;
                    let (m, se) = mean_stderr(v);
                    let tol = match method {
                        Method::Tracking => 4.5 * se + 1e-3,
                        Method::Decoupled => 4.5 * se + 0.01 * want,
                    };
                    if !m.is_finite() || (m - want).abs() > tol {
                        failures.push(format!(
                            "{name} ray {ri} {method:?} {what}: {m:.5} vs {want:.5} (stderr {se:.2e}, tol {tol:.2e})"
                        ));
                    }
                }
                if ctr.majorant_violations != 0 {
                    failures
                        .push(format!("{name} ray {ri} {method:?}: {} violations", ctr.majorant_violations));
                }
            }
        }
    }
    assert_eq!(cases, 3 * 3 * 2 * 2);
    assert!(failures.is_empty(), "{} of {cases} cases failed:\n{}", failures.len(), failures.join("\n"));
}
