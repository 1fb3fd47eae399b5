//! cloud64 against Mitsuba 3's reference (shared/reference/cloud64), with
//! the tracking integrator, through the example scenes (a shaded volume:
//! root_volume with the shipped .vdb's `density` bound by name).

mod cloud64_common;

use cloud64_common::*;

#[test]
#[ignore]
fn probe() {
    let spp: u32 = std::env::var("SPP").ok().and_then(|s| s.parse().ok()).unwrap_or(16);
    let stride: u32 = std::env::var("STRIDE").ok().and_then(|s| s.parse().ok()).unwrap_or(4);
    for (scene, refimg) in [("cloud64.toml", "ref_a0.9_d2.exr"), ("cloud64_ms.toml", "ref_a0.9_d64.exr")] {
        let s = load_scene(scene, spp, 7);
        let px = lattice(stride, 0);
        let t = std::time::Instant::now();
        let (img, ctr) = render_pixels(&s, &px);
        let (w, _, r) = reference_image(refimg);
        let rsub: Vec<[f32; 3]> = px.iter().map(|&(x, y)| r[y as usize * w + x as usize]).collect();
        println!(
            "{scene}: {} px {spp} spp {:?}: mean {:.5} ref {:.5} (all {:.5}) rmse {:.4} viol {} evals {}",
            px.len(),
            t.elapsed(),
            mean(&img),
            mean(&rsub),
            mean(&r),
            rmse(&img, &rsub),
            ctr.majorant_violations,
            ctr.medium_evals
        );
    }
}
