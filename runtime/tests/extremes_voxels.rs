//! Numerical extremes of voxel sizes: the same sparse density field (a
//! cube of density 1, 16 voxels on a side, inside 32^3 voxels in blocks of
//! 4^3) placed with voxel sizes 1e-4, 1 and 1e4 units and extinction
//! scaled inversely (sigma_t = 0.05 / voxel size per unit density), so the
//! optical depth through the cube's centre is the same 0.8 at every scale.
//!
//! For each scale and for rays from outside and from inside the volume,
//! the DDA traversal's segments must be finite, ordered and
//! non-overlapping, bound the extinction (majorant >= sigma_t at every
//! marched point), and hold all of it: the optical depth marched within the
//! segments equals the one marched along the whole ray (brute force, no
//! traversal) and the analytic value. Trilinear interpolation between
//! voxel centres ramps the density over one voxel at each face, and the
//! ramps integrate to exactly half a voxel each, so the chord through the
//! cube has optical depth sigma_t * 16 voxels. Tolerance 1e-3 relative
//! (the midpoint march of 4096 steps per segment is exact on the flat part
//! and within 1e-6 on the ramps).

use std::ops::ControlFlow;

use glam::{DMat4, DVec3};
use nimbus_runtime::field::{
    Box3i, Field, FieldData, Interp, Mapping, MatrixMapping, Precision, SparseField,
};
use nimbus_runtime::traversal::{Ray, Segment, Traversal, TraversalOptions};

const RES: i32 = 32;

fn field(voxel: f64) -> Field {
    let b = Box3i::new([0, 0, 0], [RES - 1, RES - 1, RES - 1]);
    let mut s = SparseField::new(b, b, 1, Precision::F32, 2).unwrap();
    for k in 8..24 {
        for j in 8..24 {
            for i in 8..24 {
                s.set_voxel([i, j, k], 0, 1.0).unwrap();
            }
        }
    }
    let m = MatrixMapping::new(vec![(0.0, DMat4::from_scale(DVec3::splat(RES as f64 * voxel)))]).unwrap();
    Field::new("cube", "density", Mapping::Matrix(m), FieldData::Sparse(s))
}

/// Optical depth of `ray` over `[a, b]` by a midpoint march of `n` steps.
fn march(f: &Field, sigma: f64, ray: &Ray, a: f64, b: f64, n: usize, maj: Option<f64>) -> f64 {
    let dt = (b - a) / n as f64;
    let len = ray.dir.length();
    let mut tau = 0.0;
    for i in 0..n {
        let t = a + (i as f64 + 0.5) * dt;
        let s = sigma * f.sample_world(ray.at(t), 0.0, Interp::Linear)[0] as f64;
        assert!(s.is_finite() && s >= 0.0, "sigma_t {s} at t = {t}");
        if let Some(m) = maj {
            assert!(s <= m * (1.0 + 1e-6), "sigma_t {s} above the majorant {m} at t = {t}");
        }
        tau += s * dt * len;
    }
    tau
}

#[test]
fn tiny_and_huge_voxels_traverse_to_the_same_optical_depth() {
    for voxel in [1e-4f64, 1.0, 1e4] {
        let f = field(voxel);
        let at = f.mapping_at(0.0).world_to_voxel(DVec3::splat(16.0 * voxel));
        assert!((at - DVec3::splat(16.0)).abs().max_element() < 1e-9, "mapping: {at}");
        let sigma = 0.05 / voxel;
        let tr = Traversal::for_field(&f, &TraversalOptions { scale: sigma, merge_ratio: 1.5 }).unwrap();
        // Through the centre along a slightly oblique direction (so the DDA
        // crosses block faces on all axes), from outside, and from a point
        // inside the cube.
        let dir = DVec3::new(1.0, 0.013, -0.007).normalize();
        let c = DVec3::new(16.3, 15.8, 16.1) * voxel;
        for (name, origin, chord) in [("outside", c - dir * 40.0 * voxel, 16.0), ("inside", c, 8.0 - 0.3)] {
            let ray = Ray::new(origin, dir, 0.0);
            let tmax = 80.0 * voxel;
            let segs: Vec<Segment> = tr.segments(&ray, 0.0, tmax);
            assert!(!segs.is_empty(), "voxel {voxel} {name}: no segments");
            let mut prev = 0.0;
            let mut tau_segs = 0.0;
            for s in &segs {
                assert!(s.t0.is_finite() && s.t1.is_finite() && s.majorant.is_finite(), "{s:?}");
                assert!(s.t0 >= prev && s.t1 > s.t0, "voxel {voxel} {name}: segments out of order: {segs:?}");
                prev = s.t1;
                tau_segs += march(&f, sigma, &ray, s.t0, s.t1, 4096, Some(s.majorant));
            }
            let tau_all = march(&f, sigma, &ray, 0.0, tmax, 1 << 16, None);
            // The chord along `dir` is a little longer than along x.
            let want = sigma * chord * voxel / dir.x;
            for (what, tau) in [("segments", tau_segs), ("brute force", tau_all)] {
                assert!(
                    (tau - want).abs() <= 1e-3 * want,
                    "voxel {voxel} {name}: optical depth by {what} {tau} vs {want}"
                );
            }
            let mut first = None;
            tr.walk(&ray, 0.0, tmax, &mut |s| {
                first = Some(s);
                ControlFlow::Break(())
            });
            assert_eq!(first, segs.first().copied(), "walk stops when told");
        }
    }
}
