//! cloud64 against Mitsuba 3's reference (shared/reference/cloud64), with
//! the tracking integrator, through the example scenes: root_volume with
//! the shipped .vdb's `density` bound by name and scaled in the shader.
//!
//! Reduced cost: every second pixel in x and y (16384 of the 65536
//! pixels), compared with the reference over the same pixels.
//!
//! Statistical margins (measured per-sample standard deviations: about
//! 0.087 for single and 0.45 for multiple scattering):
//! - single scattering, 16 spp: 262144 samples, standard error of the mean
//!   ~1.7e-4; the 0.5% tolerance (5.4e-4) is ~3.2 standard errors. RMSE
//!   limit 1.2 x Mitsuba's 0.020 at 16 spp.
//! - multiple scattering, 64 spp: 1048576 samples, standard error ~4.4e-4;
//!   the 0.5% tolerance (8.9e-4) is ~2 standard errors (a correct renderer
//!   passes with ~95% probability over seeds; the seed is fixed, so the
//!   test is deterministic). RMSE limit 1.2 x Mitsuba's 0.048 at 64 spp.
//!   A 4.5-sigma check of the mean at this tolerance needs ~5M samples,
//!   too slow for a dev-profile test; `nimbus bench volume` is the place.
//!
//! The reference's own noise (2048 spp) is negligible against these.

use crate::cloud64_common;

use cloud64_common::*;

/// Renders `scene` at `spp` on the lattice; asserts the mean within 0.5%
/// of the reference's over the same pixels and the RMSE within
/// `rmse_factor` x Mitsuba's at the same spp.
fn check(scene: &str, reference_file: &str, spp: u32, want_mean: f64, mitsuba_rmse: f64, rmse_factor: f64) {
    let s = load_scene(scene, spp, 1);
    let px = lattice(2, 0);
    let (img, ctr) = render_pixels(&s, &px);
    let (w, h, r) = reference_image(reference_file);
    assert_eq!((w, h), (256, 256));
    let rsub: Vec<[f32; 3]> = px.iter().map(|&(x, y)| r[y as usize * w + x as usize]).collect();
    // The README's figure is the mean over all pixels; ours is compared
    // with the reference over the same pixels.
    assert!((mean_rgb(&r) - want_mean).abs() < 1e-4, "reference mean {} (README {want_mean})", mean_rgb(&r));
    let (m, mr) = (mean_rgb(&img), mean_rgb(&rsub));
    let e = rmse_rgb(&img, &rsub);
    println!("{scene}: mean {m:.5} (reference {mr:.5}), RMSE {e:.4} (Mitsuba {mitsuba_rmse}), {ctr:?}");
    assert!((m - mr).abs() <= 0.005 * mr, "{scene}: mean {m} vs reference {mr}");
    assert!(e <= rmse_factor * mitsuba_rmse, "{scene}: RMSE {e} above {rmse_factor} x {mitsuba_rmse}");
    assert_eq!(ctr.majorant_violations, 0, "{scene}: samples above the majorant");
}

#[test]
fn cloud64_single_scattering_matches_mitsuba() {
    check("cloud64.toml", "ref_a0.9_d2.exr", 16, 0.10817, 0.020, 1.2);
}

/// Multiple scattering: RMSE <= 1.2 x Mitsuba's measured 64-spp 0.048
/// (the issue asks at 256 spp, too slow for a dev test; its bar 1.2 x
/// 0.026 scaled by 1/sqrt(spp) to 64 spp would be 0.062, so Mitsuba's own
/// 64-spp figure is the stricter).
/// Measured with the non-analog free flights (tracking.rs), every second
/// pixel: RMSE 0.0498 / 0.0485 / 0.0482 at seeds 1 / 2 / 3 (1.04x at
/// worst; the limit 0.0576 is 0.0078 above the worst, about five times
/// the seed spread of 0.0016), means within 0.36% / 0.06% / 0.22% of the
/// reference's.
#[test]
fn cloud64_multiple_scattering_matches_mitsuba() {
    check("cloud64_ms.toml", "ref_a0.9_d64.exr", 64, 0.17817, 0.048, 1.2);
}

/// Ray marching at a fine step converges to the same image: decoupled
/// marching (camera and shadow steps 1/256, a quarter voxel) on single
/// scattering, every fourth pixel in x and y at 32 spp (131072 samples,
/// standard error of the mean ~2.4e-4 against the 0.5% tolerance 5.4e-4),
/// has its mean within 0.5% of the reference's and an RMSE within 1.15x of
/// tracking's on the same pixels, spp and seed (the step bias at 1/256 is
/// far below the noise; a biased march would show in both).
#[test]
fn cloud64_fine_march_converges_to_the_reference() {
    use nimbus_runtime::settings::Method;
    let px = lattice(4, 1);
    let (w, _, r) = reference_image("ref_a0.9_d2.exr");
    let rsub: Vec<[f32; 3]> = px.iter().map(|&(x, y)| r[y as usize * w + x as usize]).collect();
    let tracking = load_scene("cloud64.toml", 32, 3);
    let (img_t, _) = render_pixels(&tracking, &px);
    let mut march = load_scene("cloud64.toml", 32, 3);
    march.settings.method = Method::Decoupled;
    march.settings.march_step = Some(1.0 / 256.0);
    march.settings.shadow_step = Some(1.0 / 256.0);
    let (img_m, _) = render_pixels(&march, &px);
    let mr = mean_rgb(&rsub);
    let (mt, mm) = (mean_rgb(&img_t), mean_rgb(&img_m));
    let (et, em) = (rmse_rgb(&img_t, &rsub), rmse_rgb(&img_m, &rsub));
    println!("fine march: mean {mm:.5} RMSE {em:.4}; tracking: mean {mt:.5} RMSE {et:.4}; reference {mr:.5}");
    assert!((mm - mr).abs() <= 0.005 * mr, "march mean {mm} vs reference {mr}");
    assert!(em <= 1.15 * et, "march RMSE {em} vs tracking's {et}");
}

/// The scene reads only the field it binds (the .vdb holds one grid, so
/// this checks the binding itself) and reproduces the README's numbers.
#[test]
fn cloud64_scene_binds_density_by_name() {
    use nimbus_runtime::media::Medium;
    let s = load_scene("cloud64.toml", 1, 0);
    assert_eq!(s.media.len(), 1);
    let Medium::Shaded(v) = &s.media[0] else { panic!("not a shaded volume: {:?}", s.media[0]) };
    let names: Vec<&str> = v.bound_fields().iter().map(|b| b.param.as_str()).collect();
    assert_eq!(names, ["density"]);
    // sigma_t = 20 * density, albedo 0.9, g = 0.5 at a voxel centre.
    let f = &v.bound_fields()[0].field;
    let density = |p: glam::Vec3| f.sample_world(p.as_dvec3(), 0.0, nimbus_runtime::field::Interp::Linear)[0];
    // A voxel centre inside the cloud.
    let p = (16..48)
        .flat_map(|i| (16..48).map(move |j| (i, j)))
        .map(|(i, j)| {
            glam::Vec3::new(-0.5 + (i as f32 + 0.5) / 64.0, -0.5 + (j as f32 + 0.5) / 64.0, 0.5 / 64.0)
        })
        .find(|&p| density(p) > 0.2)
        .expect("the cloud has density above 0.2 in its middle slice");
    let d = density(p);
    let mut c = nimbus_runtime::media::MediumCoefficients::default();
    v.add_coefficients(
        p,
        glam::Vec3::NEG_Z,
        0.0,
        &nimbus_runtime::media::volume::ray::RayContext::NONE,
        &mut c,
    );
    let st = c.sigma_t();
    assert!((st.x - 20.0 * d).abs() < 1e-4 * st.x, "sigma_t {st} for density {d}");
    assert!((c.sigma_s().x / st.x - 0.9).abs() < 1e-5);
    assert_eq!((c.lobe_count, c.lobes[0].phase), (1, nimbus_runtime::media::Phase::Hg { g: 0.5 }));
}

/// A cheap look at speed and accuracy at any spp and stride:
/// `SPP=64 STRIDE=4 cargo test -p nimbus-runtime --test cloud64_accuracy -- --ignored --nocapture`.
#[test]
#[ignore]
fn probe() {
    let spp: u32 = std::env::var("SPP").ok().and_then(|s| s.parse().ok()).unwrap_or(16);
    let stride: u32 = std::env::var("STRIDE").ok().and_then(|s| s.parse().ok()).unwrap_or(4);
    for (scene, refimg) in [("cloud64.toml", "ref_a0.9_d2.exr"), ("cloud64_ms.toml", "ref_a0.9_d64.exr")] {
        let mut s =
            load_scene(scene, spp, std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(7));
        if let Some(d) = std::env::var("RRD").ok().and_then(|s| s.parse().ok()) {
            s.settings.rr_depth = d;
        }
        let px = lattice(stride, 0);
        let t = std::time::Instant::now();
        let (img, ctr) = render_pixels(&s, &px);
        let (w, _, r) = reference_image(refimg);
        let rsub: Vec<[f32; 3]> = px.iter().map(|&(x, y)| r[y as usize * w + x as usize]).collect();
        println!(
            "{scene}: {} px {spp} spp {:?}: mean {:.5} ref {:.5} rmse {:.4} violations {} evals {}",
            px.len(),
            t.elapsed(),
            mean_rgb(&img),
            mean_rgb(&rsub),
            rmse_rgb(&img, &rsub),
            ctr.majorant_violations,
            ctr.medium_evals
        );
    }
}
