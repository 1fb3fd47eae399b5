//! Decoupled ray marching converges as the step shrinks: on cloud64 (a
//! shaded heterogeneous volume), the marched transmittance and scattering
//! mass of rays through the cloud approach the fine-step limit with an
//! error that shrinks with the step, and that limit agrees with unbiased
//! ratio tracking.

use std::path::Path;

use glam::Vec3;
use nimbus_runtime::build::{Overrides, Scene, load};
use nimbus_runtime::geometry::Ray;
use nimbus_runtime::math::average;
use nimbus_runtime::media::merged_segments;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::sampler::Sampler;
use nimbus_runtime::transport::Walker;
use nimbus_runtime::transport::march::{MarchTable, Steps};
use nimbus_runtime::transport::{Counters, transmittance};

fn cloud() -> Scene {
    let p = nimbus_tests::examples().join("cloud64.toml");
    load(&p, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Rays from the camera through a 4x4 grid of points in the cloud's
/// middle.
fn rays() -> Vec<Ray> {
    let o = Vec3::new(0.0, 0.0, 2.5);
    (0..16)
        .map(|k| {
            let target = Vec3::new(-0.2 + 0.13 * (k % 4) as f32, -0.2 + 0.13 * (k / 4) as f32, 0.0);
            Ray::new(o, (target - o).normalize(), 0.0)
        })
        .collect()
}

/// (transmittance, scattering mass) of the march of `ray` with step `h`
/// and jitter `u`.
fn march(sc: &Scene, ray: &Ray, h: f32, u: f32) -> (f64, f64) {
    let mut segs = Vec::new();
    merged_segments(&sc.media, ray, 0.0, f32::INFINITY, &mut segs);
    let mut t = MarchTable::default();
    let (mut smp, mut scratch, mut ctr) = (Sampler::new(0, 0, 0, 0), Vec::new(), Counters::default());
    let mut w = Walker::new(sc, &mut smp, &mut scratch, &mut ctr);
    t.build(&mut w, ray, &RayContext::NONE, &segs, Steps { step: Some(h), u }, None);
    (average(t.tr_end) as f64, t.total as f64)
}

#[test]
fn marching_converges_with_step() {
    let sc = cloud();
    let rays = rays();
    let reference: Vec<(f64, f64)> = rays.iter().map(|r| march(&sc, r, 1.0 / 2048.0, 0.5)).collect();
    assert!(reference.iter().any(|&(t, _)| t < 0.5), "the rays must cross dense cloud: {reference:?}");
    let mut errors = Vec::new();
    for h in [1.0 / 8.0, 1.0 / 32.0, 1.0 / 128.0] {
        let mut e = 0.0f64;
        for (r, &(t_ref, m_ref)) in rays.iter().zip(&reference) {
            for j in 0..4 {
                let (t, m) = march(&sc, r, h, (j as f32 + 0.37) / 4.0);
                e += (t - t_ref).abs() + (m - m_ref).abs();
            }
        }
        errors.push(e / (rays.len() * 4) as f64);
    }
    println!("mean |error| at steps 1/8, 1/32, 1/128: {errors:?}");
    // Each 4x refinement cuts the error (by ~2-16x depending on how
    // smooth the density is between voxels); 1/128 is two voxels' worth
    // of subdivision beyond the data's resolution.
    assert!(errors[1] < 0.7 * errors[0], "{errors:?}");
    assert!(errors[2] < 0.7 * errors[1], "{errors:?}");
    assert!(errors[2] < 2e-3, "{errors:?}");
}

/// The fine-step limit is the true transmittance: ratio tracking's
/// unbiased mean over 4096 estimates matches it within 4.5 standard errors
/// (plus 1e-3 for the remaining step bias) on four rays.
#[test]
fn fine_march_matches_ratio_tracking() {
    let sc = cloud();
    for r in rays().iter().step_by(5) {
        let (t_ref, _) = march(&sc, r, 1.0 / 2048.0, 0.5);
        let n = 4096;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        let mut segs = Vec::new();
        for i in 0..n {
            let mut smp = Sampler::new(1, 0, 0, i);
            let t =
                average(transmittance(&sc, r, f32::INFINITY, &mut smp, &mut segs, &mut Counters::default()))
                    as f64;
            s += t;
            s2 += t * t;
        }
        let mean = s / n as f64;
        let se = ((s2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
        assert!((mean - t_ref).abs() <= 4.5 * se + 1e-3, "ratio {mean} (se {se}) vs march {t_ref}");
    }
}

/// A decoupled scene around cloud64's density (voxel size 1/64, from the
/// example's .vdb) with `render` lines added to [render] and `volumes`
/// (more `[[volumes]]` tables) after the cloud's.
fn cloud_scene(render: &str, volumes: &str) -> Result<Scene, nimbus_runtime::scene_file::SceneError> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vdb = dir.join("../examples/data/cloud64_density.vdb");
    let text = format!(
        "[render]\nresolution = [8, 8]\nmethod = \"decoupled\"\n{render}\n\
         [camera]\nposition = [0, 0, 2.5]\nlook_at = [0, 0, 0]\n\n\
         [[volumes]]\nshader = \"root_volume\"\nfile = \"{}\"\nparams = {{ density_scale = 20.0 }}\n{volumes}",
        vdb.display()
    );
    nimbus_runtime::build::parse(&dir.join("march_voxels.toml"), &text, &Overrides::default())
}

/// Steps and tables of the march of `rays()` with `sc`'s own step.
fn tables(sc: &Scene) -> Vec<(usize, f32, f32)> {
    rays()
        .iter()
        .map(|r| {
            let mut segs = Vec::new();
            merged_segments(&sc.media, r, 0.0, f32::INFINITY, &mut segs);
            let mut t = MarchTable::default();
            let (mut smp, mut scratch, mut ctr) = (Sampler::new(0, 0, 0, 0), Vec::new(), Counters::default());
            let mut w = Walker::new(sc, &mut smp, &mut scratch, &mut ctr);
            let steps = Steps { step: sc.settings.march_step, u: 0.37 };
            t.build(&mut w, r, &RayContext::NONE, &segs, steps, None);
            (t.steps.len(), average(t.tr_end), t.total)
        })
        .collect()
}

/// `march_step_voxels = k` on a field of voxel size v marches exactly like
/// `march_step = k v` (1/64 is exact in binary, so the steps are equal
/// bit for bit and so are the tables), and the knob matters: 4x the
/// voxels, about a quarter of the steps.
#[test]
fn march_step_voxels_is_the_world_step_times_the_voxel_size() {
    let mut counts = Vec::new();
    for k in [0.5f32, 2.0] {
        let v = cloud_scene(&format!("march_step_voxels = {k}"), "").unwrap();
        let w = cloud_scene(&format!("march_step = {}", k / 64.0), "").unwrap();
        assert_eq!(v.settings.march_step, Some(k / 64.0));
        let (tv, tw) = (tables(&v), tables(&w));
        assert_eq!(tv, tw, "k = {k}");
        counts.push(tv.iter().map(|t| t.0).sum::<usize>() as f64);
    }
    // A quarter of the step is about four times the steps; less, since
    // every segment of the occupancy grid (4^3-voxel blocks, merged) ends
    // in a partial step whatever the step (measured 3.31).
    let ratio = counts[0] / counts[1];
    assert!((3.0..4.5).contains(&ratio), "steps at 0.5 and 2 voxels: {counts:?}");
}

/// Mixed voxel sizes: the finest driver field governs, whatever the order
/// of the volumes (float_zip.vdb's `density` has voxel size 0.5; volumes
/// without fields do not count).
#[test]
fn march_step_voxels_takes_the_finest_volume() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let coarse = dir.join("tests/data/vdb/float_zip.vdb");
    let extra = format!(
        "[[volumes]]\nshader = \"root_volume\"\nfile = \"{}\"\n\
         [[volumes]]\nshader = \"root_volume\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n",
        coarse.display()
    );
    let s = cloud_scene("march_step_voxels = 3", &extra).unwrap();
    assert_eq!(s.media.len(), 3);
    assert_eq!(s.settings.march_step, Some(3.0 / 64.0));
    // The coarse field alone: its own voxel size.
    let text = format!(
        "[render]\nmethod = \"decoupled\"\nmarch_step_voxels = 3\n[camera]\nposition = [0, 0, 2.5]\nlook_at = [0, 0, 0]\n{extra}"
    );
    let s = nimbus_runtime::build::parse(&dir.join("coarse.toml"), &text, &Overrides::default()).unwrap();
    assert_eq!(s.settings.march_step, Some(1.5));
}

/// Both keys, or a voxel step with no voxels to measure by, are errors
/// naming the file, the line and the keys.
#[test]
fn march_step_voxels_errors_name_file_line_and_keys() {
    let e = cloud_scene("march_step = 0.01\nmarch_step_voxels = 1", "").map(|_| ()).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.key.as_deref(), Some("march_step_voxels"), "{msg}");
    assert_eq!(e.line, Some(5), "{msg}");
    assert!(msg.contains("march_voxels.toml") && msg.contains("march_step (world units)"), "{msg}");
    let e = cloud_scene("march_step_voxels = 0", "").map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("must be positive"), "{e}");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = "[render]\nmarch_step_voxels = 1\n[camera]\nposition = [0, 0, 2.5]\nlook_at = [0, 0, 0]\n\
                [[volumes]]\nshader = \"root_volume\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n";
    let e = nimbus_runtime::build::parse(&dir.join("nofield.toml"), text, &Overrides::default())
        .map(|_| ())
        .unwrap_err();
    assert_eq!((e.key.as_deref(), e.line), (Some("march_step_voxels"), Some(2)), "{e}");
    assert!(e.to_string().contains("no volume with a field"), "{e}");
}
