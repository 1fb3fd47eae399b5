//! Traversal against brute force: coverage, ordering, majorants, motion,
//! special rays (axis-aligned, grazing, block corners, starting inside,
//! through the near plane, behind the apex), and the kd-tree path against a
//! fine march of the curved voxel-space ray.
//!
//! All rays and fields are seeded (SplitMix64), so failures reproduce.

use crate::field_common;

use field_common::{DATA_WINDOW, EXTENTS, Rng, mappings};
use glam::{DVec3, Vec3};
use nimbus_runtime::field::{
    DenseField, Field, FieldData, Interp, Mapping, MappingAt, Precision, SparseField,
};
use nimbus_runtime::traversal::{Bounded, Ray, Segment, Shape, Traversal, TraversalError, TraversalOptions};

const SCALE: f64 = 3.0;

/// A sparse density field (blocks of 4^3): about a third of the blocks
/// allocated with values in [0, 2] (some allocated blocks all zero), one
/// unallocated block with a non-zero empty value.
fn sparse_density(seed: u64) -> FieldData {
    let mut rng = Rng(seed);
    let mut s = SparseField::new(EXTENTS, DATA_WINDOW, 1, Precision::F32, 2).unwrap();
    let res = s.block_res();
    let dw = DATA_WINDOW;
    for bk in 0..res[2] {
        for bj in 0..res[1] {
            for bi in 0..res[0] {
                let u = rng.f64();
                if u < 0.05 {
                    s.set_empty_value([bi, bj, bk], &[0.3]).unwrap();
                } else if u < 0.40 {
                    let zero_block = rng.f64() < 0.2;
                    for k in 0..4 {
                        for j in 0..4 {
                            for i in 0..4 {
                                let v = [
                                    dw.min[0] + (bi * 4 + i) as i32,
                                    dw.min[1] + (bj * 4 + j) as i32,
                                    dw.min[2] + (bk * 4 + k) as i32,
                                ];
                                if !dw.contains(v) {
                                    continue;
                                }
                                let x = if zero_block || rng.f64() < 0.3 { 0.0 } else { rng.range(0.0, 2.0) };
                                s.set_voxel(v, 0, x).unwrap();
                            }
                        }
                    }
                }
            }
        }
    }
    FieldData::Sparse(s)
}

/// A dense field holding one smooth blob (zero outside a ball).
fn dense_blob() -> FieldData {
    let dw = nimbus_runtime::field::Box3i::new([0, 0, 0], [39, 35, 33]);
    let mut d = DenseField::zeros(dw, dw, 1, Precision::F32).unwrap();
    let c = DVec3::new(14.0, 20.0, 16.0);
    for k in 0..=dw.max[2] {
        for j in 0..=dw.max[1] {
            for i in 0..=dw.max[0] {
                let p = DVec3::new(f64::from(i) + 0.5, f64::from(j) + 0.5, f64::from(k) + 0.5);
                let v = (1.0 - (p - c).length() / 9.0).max(0.0);
                d.set_voxel([i, j, k], 0, v).unwrap();
            }
        }
    }
    FieldData::Dense(d)
}

/// Points within this many voxels of the volume's outer faces are not
/// probed: a ray lying in an outer face is inside or outside by rounding
/// (rays in inner block faces are probed; there the field is continuous).
const FACE_MARGIN: f64 = 1e-7;

fn inside_volume(field: &Field, v: DVec3) -> bool {
    let dw = field.data_window();
    (0..3)
        .all(|a| v[a] > f64::from(dw.min[a]) + FACE_MARGIN && v[a] < f64::from(dw.max[a]) + 1.0 - FACE_MARGIN)
}

fn density(field: &Field, at: &MappingAt, p: DVec3) -> Option<f64> {
    let v = at.world_to_voxel(p);
    let inside = inside_volume(field, v);
    inside.then(|| f64::from(field.sample_scalar(v.as_vec3(), Interp::Linear)))
}

fn check_order(segs: &[Segment], tmin: f64, tmax: f64, what: &str) {
    for s in segs {
        assert!(s.t0 < s.t1 && s.t0 >= tmin && s.t1 <= tmax, "{what}: bad segment {s:?} in [{tmin}, {tmax}]");
        assert!(s.majorant > 0.0 && s.majorant.is_finite(), "{what}: majorant {s:?}");
    }
    for w in segs.windows(2) {
        assert!(w[0].t1 <= w[1].t0, "{what}: segments overlap or are unsorted: {:?} {:?}", w[0], w[1]);
    }
}

/// The ray's interval inside the field's world bounds at its time, within
/// `[tmin, tmax]`.
fn bounds_interval(field: &Field, ray: &Ray, tmin: f64, tmax: f64) -> Option<(f64, f64)> {
    let (lo, hi) = field.world_bounds(ray.time);
    // Slightly enlarged so brute force also probes just outside.
    let pad = DVec3::splat(1e-6);
    let b = Bounded::new(Shape::Box { min: DVec3::from(lo) - pad, max: DVec3::from(hi) + pad }, 1.0).unwrap();
    b.clip(ray, tmin, tmax)
}

/// Coverage and majorant check of one ray; returns the number of non-zero
/// samples seen.
fn check_ray(field: &Field, tr: &Traversal, ray: &Ray, tmin: f64, tmax: f64, what: &str) -> usize {
    let segs = tr.segments(ray, tmin, tmax);
    check_order(&segs, tmin, tmax, what);
    let Some((a, b)) = bounds_interval(field, ray, tmin, tmax) else {
        assert!(segs.is_empty(), "{what}: segments {segs:?} for a ray missing the bounds");
        return 0;
    };
    let at = field.mapping_at(ray.time);
    let n = 1500;
    let mut hits = 0;
    let mut rng = Rng(ray.origin.x.to_bits() ^ 0x5eed);
    for i in 0..n {
        let t = a + (b - a) * ((i as f64 + rng.f64()) / n as f64);
        let Some(v) = density(field, &at, ray.at(t)) else { continue };
        if v <= 0.0 {
            continue;
        }
        hits += 1;
        let eps = 1e-9 * (1.0 + t.abs());
        let seg = segs.iter().find(|s| s.t0 <= t && t <= s.t1);
        match seg {
            Some(s) => assert!(
                v * SCALE <= s.majorant * (1.0 + 1e-6),
                "{what}: density {v} x {SCALE} above majorant {} at t = {t}",
                s.majorant
            ),
            None => assert!(
                segs.iter().any(|s| s.t0 - eps <= t && t <= s.t1 + eps),
                "{what}: density {v} at t = {t} (voxel {:?}) outside every segment {segs:?}",
                at.world_to_voxel(ray.at(t))
            ),
        }
    }
    hits
}

/// Random and special rays for a field at `time`.
fn rays_for(field: &Field, rng: &mut Rng, count: usize) -> Vec<(Ray, f64, f64)> {
    let mut out = Vec::new();
    let dw = field.data_window();
    let lo = DVec3::from_array(dw.min.map(f64::from));
    let hi = DVec3::from_array(dw.max.map(|m| f64::from(m) + 1.0));
    let bs = f64::from(1u32 << field.stats().order());
    for i in 0..count {
        let time = rng.range(-0.2, 1.2);
        let at = field.mapping_at(time);
        let vox = |rng: &mut Rng, pad: f64| {
            DVec3::new(
                rng.range(lo.x - pad, hi.x + pad),
                rng.range(lo.y - pad, hi.y + pad),
                rng.range(lo.z - pad, hi.z + pad),
            )
        };
        // A block corner, in voxel space.
        let corner = |rng: &mut Rng| {
            let r = field.stats().res();
            DVec3::from_array([0, 1, 2].map(|a| lo[a] + bs * (rng.next_u64() % u64::from(r[a] + 1)) as f64))
                .min(hi)
        };
        let (o, d, tmin, tmax) = match i % 7 {
            // Random ray from outside through a point inside.
            0 | 1 => {
                let (wlo, whi) = field.world_bounds(time);
                let c = (DVec3::from(wlo) + DVec3::from(whi)) * 0.5;
                let r = (DVec3::from(whi) - DVec3::from(wlo)).length();
                let o = c + DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * r;
                let target = at.voxel_to_world(vox(rng, 0.0));
                (o, target - o, 0.0, f64::INFINITY)
            }
            // Starting inside, random direction, finite interval.
            2 => {
                let o = at.voxel_to_world(vox(rng, 0.0));
                let d = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                (o, d, rng.range(-3.0, 0.0), rng.range(0.5, 30.0))
            }
            // Through a block corner (the voxel-space segment between two
            // corners, mapped to world space).
            3 => {
                let p = at.voxel_to_world(corner(rng));
                let q = at.voxel_to_world(corner(rng));
                if p == q {
                    continue;
                }
                (p - (q - p), q - p, 0.0, f64::INFINITY)
            }
            // World-axis-aligned.
            4 => {
                let o = at.voxel_to_world(vox(rng, 0.0));
                let mut d = DVec3::ZERO;
                d[(rng.next_u64() % 3) as usize] = if rng.f64() < 0.5 { 1.0 } else { -1.0 };
                (o, d, f64::NEG_INFINITY, f64::INFINITY)
            }
            // Grazing: lying in a block boundary plane (two points on it).
            5 => {
                let a = (rng.next_u64() % 3) as usize;
                let c = corner(rng)[a];
                let mut p = vox(rng, 2.0);
                let mut q = vox(rng, 2.0);
                p[a] = c;
                q[a] = c;
                let (wp, wq) = (at.voxel_to_world(p), at.voxel_to_world(q));
                (wp, wq - wp, f64::NEG_INFINITY, f64::INFINITY)
            }
            // A voxel-space axis-aligned line through block edges.
            _ => {
                let a = (rng.next_u64() % 3) as usize;
                let mut p = corner(rng);
                let mut q = p;
                p[a] = lo[a] - 2.0;
                q[a] = hi[a] + 2.0;
                let (wp, wq) = (at.voxel_to_world(p), at.voxel_to_world(q));
                (wp, wq - wp, 0.0, 1.0)
            }
        };
        out.push((Ray::new(o, d, time), tmin, tmax));
    }
    out
}

fn options(merge_ratio: f64) -> TraversalOptions {
    TraversalOptions { scale: SCALE, merge_ratio }
}

#[test]
fn coverage_and_majorants_every_mapping_and_path() {
    let mut total_hits = 0;
    for (seed, (name, mapping)) in mappings().into_iter().enumerate() {
        for (kind, data) in [("sparse", sparse_density(seed as u64 + 7)), ("dense", dense_blob())] {
            let field = Field::new("f", "density", mapping.clone(), data);
            let mut paths = vec![("kd", Traversal::kd_for_field(&field, &options(1.5)).unwrap())];
            if !matches!(mapping, Mapping::Frustum(_)) {
                let t = Traversal::for_field(&field, &options(1.5)).unwrap();
                assert!(matches!(t, Traversal::Grid(_)), "{name}: affine mappings use the DDA");
                paths.push(("dda", t));
                // Occupancy grids finer (2^3) and coarser (8^3) than the
                // sparse field's own 4^3 blocks, bounded from the voxels.
                for (path, order) in [("dda refined 2^3", 1), ("dda refined 8^3", 3)] {
                    paths.push((path, Traversal::refined_for_field(&field, &options(1.5), order).unwrap()));
                }
            } else {
                let t = Traversal::for_field(&field, &options(1.5)).unwrap();
                assert!(matches!(t, Traversal::Kd(_)), "{name}: frustums use the kd-tree");
            }
            let mut rng = Rng(1000 + seed as u64);
            let rays = rays_for(&field, &mut rng, 140);
            for (path, tr) in &paths {
                for (i, (ray, tmin, tmax)) in rays.iter().enumerate() {
                    let what = format!("{name}/{kind}/{path} ray {i} {ray:?} [{tmin}, {tmax}]");
                    total_hits += check_ray(&field, tr, ray, *tmin, *tmax, &what);
                }
            }
        }
    }
    // The test must actually see density.
    assert!(total_hits > 20_000, "only {total_hits} non-zero samples");
}

/// With every block occupied, a ratio that merges everything gives exactly
/// one segment per ray (any endpoint mismatch between neighbouring blocks
/// would split it), and ratio 1 with distinct majorants gives touching
/// segments sharing endpoints bit-for-bit.
#[test]
fn neighbouring_segments_share_endpoints_exactly() {
    let mut rng = Rng(77);
    for (name, mapping) in mappings() {
        let mut s = SparseField::new(EXTENTS, DATA_WINDOW, 1, Precision::F32, 2).unwrap();
        let res = s.block_res();
        for bk in 0..res[2] {
            for bj in 0..res[1] {
                for bi in 0..res[0] {
                    s.set_empty_value([bi, bj, bk], &[0.5 + f64::from(bi + 3 * bj + 7 * bk)]).unwrap();
                }
            }
        }
        let field = Field::new("f", "density", mapping.clone(), FieldData::Sparse(s));
        let mut paths = vec![(
            Traversal::kd_for_field(&field, &options(1e300)).unwrap(),
            Traversal::kd_for_field(&field, &options(1.0)).unwrap(),
        )];
        if !matches!(mapping, Mapping::Frustum(_)) {
            paths.push((
                Traversal::for_field(&field, &options(1e300)).unwrap(),
                Traversal::for_field(&field, &options(1.0)).unwrap(),
            ));
        }
        let rays = rays_for(&field, &mut rng, 120);
        for (merged, split) in &paths {
            for (ray, tmin, tmax) in &rays {
                let m = merged.segments(ray, *tmin, *tmax);
                let s = split.segments(ray, *tmin, *tmax);
                assert!(m.len() <= 1, "{name}: fully occupied volume gave {} segments: {m:?}", m.len());
                if let Some(m) = m.first() {
                    assert_eq!(s.first().unwrap().t0, m.t0, "{name}");
                    assert_eq!(s.last().unwrap().t1, m.t1, "{name}");
                    for w in s.windows(2) {
                        assert_eq!(
                            w[0].t1, w[1].t0,
                            "{name}: gap or overlap between {:?} and {:?}",
                            w[0], w[1]
                        );
                    }
                } else {
                    assert!(s.is_empty(), "{name}");
                }
            }
        }
    }
}

/// Midpoint rule of the density along the ray, `n` steps per unit of `t`
/// over each interval.
fn integrate(field: &Field, at: &MappingAt, ray: &Ray, ivals: &[(f64, f64)], h: f64) -> f64 {
    let mut sum = 0.0;
    for &(a, b) in ivals {
        let n = ((b - a) / h).ceil().max(1.0) as usize;
        let dt = (b - a) / n as f64;
        for i in 0..n {
            let t = a + (i as f64 + 0.5) * dt;
            sum += density(field, at, ray.at(t)).unwrap_or(0.0) * dt;
        }
    }
    sum
}

/// Optical depth through the kd-tree's segments equals a fine march of the
/// whole bounds (the curved voxel-space ray) to 1e-4 relative.
#[test]
fn kd_optical_depth_matches_curved_march() {
    let mut checked = 0;
    for (seed, (name, mapping)) in mappings().into_iter().enumerate() {
        if !matches!(mapping, Mapping::Frustum(_)) {
            continue;
        }
        let field = Field::new("f", "density", mapping, sparse_density(seed as u64 + 40));
        let tr = Traversal::for_field(&field, &options(1.5)).unwrap();
        let mut rng = Rng(500 + seed as u64);
        for (ray, tmin, tmax) in rays_for(&field, &mut rng, 35) {
            let Some((a, b)) = bounds_interval(&field, &ray, tmin, tmax) else { continue };
            let at = field.mapping_at(ray.time);
            // The reference finds where the curved voxel-space path is
            // inside the volume by marching it and bisecting the crossings
            // (the inside set of a line is one interval: the frustum is
            // convex), then integrates the continuous field over it.
            let inside = |t: f64| inside_volume(&field, at.world_to_voxel(ray.at(t)));
            let n = 4000;
            let ts: Vec<f64> = (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect();
            let Some(first) = ts.iter().position(|&t| inside(t)) else { continue };
            let last = ts.iter().rposition(|&t| inside(t)).unwrap();
            let bisect = |mut out: f64, mut inn: f64| {
                for _ in 0..80 {
                    let m = 0.5 * (out + inn);
                    if inside(m) { inn = m } else { out = m }
                }
                inn
            };
            let ta = if first == 0 { a } else { bisect(ts[first - 1], ts[first]) };
            let tb = if last == n { b } else { bisect(ts[last + 1], ts[last]) };
            let h = (b - a) / 40_000.0;
            let reference = integrate(&field, &at, &ray, &[(ta, tb)], h);
            let segs: Vec<(f64, f64)> = tr.segments(&ray, tmin, tmax).iter().map(|s| (s.t0, s.t1)).collect();
            let kd = integrate(&field, &at, &ray, &segs, h);
            if reference < 1e-3 {
                assert!(kd <= reference + 1e-9, "{name}: {kd} vs {reference}");
                continue;
            }
            checked += 1;
            let rel = (kd - reference).abs() / reference;
            assert!(rel < 1e-4, "{name}: kd {kd} vs march {reference} (rel {rel}) for {ray:?}");
        }
    }
    assert!(checked >= 20, "only {checked} rays with density");
}

/// Frustum rays from behind the camera apex, from between the apex and the
/// near plane, and pointing away from the frustum.
#[test]
fn frustum_rays_behind_apex_and_through_near_plane() {
    let mut hits = 0;
    let mut seen = 0;
    for (seed, (name, mapping)) in mappings().into_iter().enumerate() {
        let Mapping::Frustum(f) = &mapping else { continue };
        let field = Field::new("f", "density", mapping.clone(), sparse_density(seed as u64 + 90));
        let tr = Traversal::for_field(&field, &options(1.5)).unwrap();
        let mut rng = Rng(900 + seed as u64);
        for i in 0..300 {
            let time = rng.range(0.0, 1.0);
            let at = field.mapping_at(time);
            // The apex: the camera origin at that time.
            let cam = f.samples();
            let eye0 = cam[0].2.transform_point3(DVec3::ZERO);
            let eye1 = cam[1].2.transform_point3(DVec3::ZERO);
            let eye = eye0.lerp(eye1, time.clamp(0.0, 1.0));
            let centre = at.voxel_to_world(DVec3::new(10.0, 9.0, 11.0));
            let fwd = (centre - eye).normalize();
            let dw = field.data_window();
            let target = at.voxel_to_world(DVec3::new(
                rng.range(f64::from(dw.min[0]), f64::from(dw.max[0] + 1)),
                rng.range(f64::from(dw.min[1]), f64::from(dw.max[1] + 1)),
                rng.range(f64::from(dw.min[2]), f64::from(dw.max[2] + 1)),
            ));
            let (o, d) = match i % 4 {
                // Behind the apex, through the apex region into the volume.
                0 => {
                    let o = eye - fwd * rng.range(0.5, 8.0);
                    (o, target - o)
                }
                // Behind the apex, pointing away.
                1 => {
                    let o = eye - fwd * rng.range(0.5, 8.0);
                    (o, o - target)
                }
                // Between the apex and the near plane.
                2 => {
                    let o = eye + fwd * rng.range(0.1, 1.5);
                    (o, target - o)
                }
                // Across the apex sideways, lines through the region behind
                // the camera where projected coordinates wrap around.
                _ => {
                    let side = fwd.cross(DVec3::Y).normalize();
                    let o = eye - fwd * rng.range(0.0, 3.0) + side * rng.range(-5.0, 5.0);
                    (o, target - o + side * rng.range(-0.5, 0.5))
                }
            };
            let ray = Ray::new(o, d, time);
            let what = format!("{name} special ray {i} {ray:?}");
            let segs = tr.segments(&ray, f64::NEG_INFINITY, f64::INFINITY);
            if i % 4 == 1 {
                // Away from the volume: nothing ahead (t > 0).
                assert!(segs.iter().all(|s| s.t1 <= 1e-9), "{what}: {segs:?}");
            }
            if !segs.is_empty() {
                seen += 1;
            }
            hits += check_ray(&field, &tr, &ray, f64::NEG_INFINITY, f64::INFINITY, &what);
        }
    }
    assert!(hits > 2_000 && seen > 100, "hits {hits}, rays with segments {seen}");
}

#[test]
fn empty_space_yields_nothing_and_bad_input_is_refused() {
    // An all-empty sparse field.
    let s = SparseField::new(EXTENTS, DATA_WINDOW, 1, Precision::F32, 3).unwrap();
    for (_, mapping) in mappings() {
        let field = Field::new("f", "density", mapping, FieldData::Sparse(s.clone()));
        let tr = Traversal::for_field(&field, &TraversalOptions::default()).unwrap();
        let mut rng = Rng(3);
        for (ray, tmin, tmax) in rays_for(&field, &mut rng, 30) {
            assert!(tr.segments(&ray, tmin, tmax).is_empty());
        }
    }
    let field = Field::new("f", "density", Mapping::Null, sparse_density(1));
    for bad in [
        TraversalOptions { scale: -1.0, merge_ratio: 1.5 },
        TraversalOptions { scale: f64::NAN, merge_ratio: 1.5 },
        TraversalOptions { scale: 1.0, merge_ratio: 0.5 },
        TraversalOptions { scale: 1.0, merge_ratio: f64::INFINITY },
    ] {
        let e: TraversalError = Traversal::for_field(&field, &bad).unwrap_err();
        assert!(e.0.contains("must be"), "{e}");
    }
    let tr = Traversal::for_field(&field, &options(1.5)).unwrap();
    let c = DVec3::new(9.0, 9.0, 11.0);
    for ray in [
        Ray::new(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::X, 0.0),
        Ray::new(c, DVec3::ZERO, 0.0),
        Ray::new(c, DVec3::new(f64::INFINITY, 0.0, 0.0), 0.0),
    ] {
        assert!(tr.segments(&ray, 0.0, 100.0).is_empty(), "{ray:?}");
    }
    let ray = Ray::new(DVec3::new(-5.0, 9.0, 11.0), DVec3::X, 0.0);
    assert!(!tr.segments(&ray, 0.0, 100.0).is_empty());
    assert!(tr.segments(&ray, 5.0, 5.0).is_empty());
    assert!(tr.segments(&ray, 6.0, 2.0).is_empty());
    assert!(tr.segments(&ray, f64::NAN, 2.0).is_empty());
}

#[test]
fn early_break_stops_the_walk() {
    let field = Field::new("f", "density", Mapping::Null, sparse_density(5));
    let mut rng = Rng(8);
    for tr in [
        Traversal::for_field(&field, &options(1.0)).unwrap(),
        Traversal::kd_for_field(&field, &options(1.0)).unwrap(),
    ] {
        for (ray, tmin, tmax) in rays_for(&field, &mut rng, 50) {
            let all = tr.segments(&ray, tmin, tmax);
            let mut got = Vec::new();
            tr.walk(&ray, tmin, tmax, &mut |s| {
                got.push(s);
                if got.len() == 2 {
                    std::ops::ControlFlow::Break(())
                } else {
                    std::ops::ControlFlow::Continue(())
                }
            });
            assert_eq!(got, all[..all.len().min(2)]);
        }
    }
}

#[test]
fn bounded_box_and_sphere_are_one_analytic_segment() {
    let b = Traversal::Bounded(
        Bounded::new(Shape::Box { min: DVec3::new(-1.0, -2.0, -3.0), max: DVec3::new(1.0, 2.0, 3.0) }, 4.0)
            .unwrap(),
    );
    let r = Ray::new(DVec3::new(-5.0, 0.5, 0.5), DVec3::X * 2.0, 0.3);
    assert_eq!(b.segments(&r, 0.0, f64::INFINITY), vec![Segment { t0: 2.0, t1: 3.0, majorant: 4.0 }]);
    assert_eq!(b.segments(&r, 2.5, 10.0), vec![Segment { t0: 2.5, t1: 3.0, majorant: 4.0 }]);
    assert!(b.segments(&r, 3.5, 10.0).is_empty());
    // Parallel to a face, outside it.
    assert!(b.segments(&Ray::new(DVec3::new(-5.0, 2.5, 0.0), DVec3::X, 0.0), 0.0, 99.0).is_empty());
    let s = Traversal::Bounded(
        Bounded::new(Shape::Sphere { center: DVec3::new(1.0, 2.0, 3.0), radius: 2.0 }, 0.5).unwrap(),
    );
    let mut rng = Rng(4);
    for _ in 0..500 {
        let o = DVec3::new(rng.range(-6.0, 8.0), rng.range(-5.0, 9.0), rng.range(-4.0, 10.0));
        let d = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        let ray = Ray::new(o, d, 0.0);
        let segs = s.segments(&ray, f64::NEG_INFINITY, f64::INFINITY);
        // Brute force: the points inside the sphere are exactly the segment.
        let c = DVec3::new(1.0, 2.0, 3.0);
        let tc = (c - o).dot(d) / d.length_squared();
        let dist = (o + d * tc - c).length();
        if dist >= 2.0 {
            assert!(segs.is_empty());
            continue;
        }
        let half = (4.0 - dist * dist).sqrt() / d.length();
        assert_eq!(segs.len(), 1);
        assert!((segs[0].t0 - (tc - half)).abs() < 1e-9 && (segs[0].t1 - (tc + half)).abs() < 1e-9);
        assert_eq!(segs[0].majorant, 0.5);
        for t in [segs[0].t0, segs[0].t1] {
            assert!(((o + d * t - c).length() - 2.0).abs() < 1e-9);
        }
    }
    assert!(Bounded::new(Shape::Sphere { center: DVec3::ZERO, radius: 0.0 }, 1.0).is_err());
    assert!(Bounded::new(Shape::Box { min: DVec3::ONE, max: DVec3::ZERO }, 1.0).is_err());
    assert!(Bounded::new(Shape::Box { min: DVec3::ZERO, max: DVec3::ONE }, f64::NAN).is_err());
    // A zero majorant is empty space.
    let z = Traversal::Bounded(Bounded::new(Shape::Box { min: DVec3::ZERO, max: DVec3::ONE }, 0.0).unwrap());
    assert!(z.segments(&Ray::new(DVec3::splat(-1.0), DVec3::ONE, 0.0), 0.0, 9.0).is_empty());
    let _ = Vec3::ZERO;
}

/// The benchmark's exact columns on cloud64 and the synthetic frustum
/// buffer: most of the bounding box is skipped (cloud64's outer voxels are
/// zero and its 16^3 blocks near the corners empty), and the DDA and the
/// kd-tree skip the same length on the same rays.
#[test]
fn bench_rows_are_consistent() {
    let path = field_common::reference("cloud64").join("density_64.raw");
    let rows = nimbus_runtime::traversal::bench::traversal_bench(&path, 300).unwrap();
    assert_eq!(rows.len(), 3);
    for r in &rows {
        assert_eq!(r.rays, 300);
        assert!(r.segments_per_ray >= 0.5 && r.segments_per_ray < 50.0, "{r:?}");
        assert!(r.skipped_fraction > 0.0 && r.skipped_fraction < 1.0, "{r:?}");
        assert!(r.rays_per_second > 0.0);
    }
    let (dda, kd) = (&rows[0], &rows[1]);
    assert_eq!((dda.volume.as_str(), dda.path, kd.path), ("cloud64", "dda", "kd"));
    assert!((dda.skipped_fraction - kd.skipped_fraction).abs() < 1e-9, "{dda:?} {kd:?}");
    // The frustum buffer's puffs fill a small part of it.
    assert!(rows[2].skipped_fraction > 0.5, "{:?}", rows[2]);
}

/// A refined occupancy grid (2^3 blocks of a field stored in 4^3 blocks)
/// is never looser than the field's own blocks: each fine block's bound is
/// at most the statistics bound of the block holding it, since its voxels
/// grown by one are among those. On this field it is tighter in total.
#[test]
fn refined_grid_is_never_looser_than_the_fields_blocks() {
    use nimbus_runtime::traversal::BlockGrid;
    let field = Field::new("f", "density", Mapping::Null, sparse_density(3));
    let coarse = BlockGrid::from_stats(&field, SCALE).unwrap();
    let fine = BlockGrid::refined(&field, SCALE, 1).unwrap();
    assert_eq!(fine.size * 2.0, coarse.size);
    let (mut fine_sum, mut coarse_sum) = (0.0, 0.0);
    for k in 0..fine.res[2] {
        for j in 0..fine.res[1] {
            for i in 0..fine.res[0] {
                let m = fine.majorant[fine.index([i, j, k])];
                let c = coarse.majorant[coarse.index([i / 2, j / 2, k / 2])];
                assert!(
                    m <= c * (1.0 + 1e-6),
                    "fine block {:?}: {m} above its coarse block's {c}",
                    [i, j, k]
                );
                fine_sum += m;
                coarse_sum += c;
            }
        }
    }
    assert!(fine_sum < 0.9 * coarse_sum, "refined {fine_sum} vs {coarse_sum}");
}
