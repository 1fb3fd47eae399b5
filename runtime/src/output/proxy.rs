//! Geometric proxies of volumes for layout: the occupied blocks of a field
//! as boxes in world space, written as an OBJ mesh (`nimbus proxy`).
//!
//! # What the proxy is
//!
//! * **Occupied** blocks are the blocks of the field's [`BlockStats`] grid
//!   (the sparse field's own blocks; 16^3 for dense and MAC fields) that
//!   hold a voxel with a non-zero component. So every non-zero voxel lies in
//!   an occupied block, and the proxy is tight to the data. (Traversal's
//!   notion is wider: its per-block bounds include the neighbours' first
//!   voxel layer, which trilinear sampling reads, so a block next to smoke
//!   counts as occupied there; for a layout proxy that would grow every
//!   cloud by a block on each side.) Blocks whose stats bound every channel
//!   to exactly 0 are skipped without reading their voxels.
//! * **Boxes** are unions of occupied blocks, merged greedily in voxel
//!   space: runs along x, then rows of equal runs along y, then slabs of
//!   equal rows along z. The union of the boxes is exactly the union of the
//!   occupied blocks (no empty block is covered, none is left out), and the
//!   boxes are disjoint. A box covers the blocks' voxels clipped to the data
//!   window, in continuous voxel coordinates `[i, i + 1)` per voxel.
//! * **World space**: each box's eight corners go through the field's
//!   mapping (matrix or frustum) at **shutter open**, the first time sample
//!   of the mapping. A matrix sends a box to a parallelepiped; a frustum
//!   mapping is projective, which sends planes to planes, so the eight
//!   mapped corners with the box's six quads are the exact image of the box
//!   in both cases.
//! * **Faces** are oriented outwards (counter-clockwise seen from outside)
//!   in world space, whatever the handedness of the mapping.
//!
//! The OBJ is written atomically (temporary file + rename), so a layout
//! tool never reads half a proxy.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use crate::field::{BlockStats, Field, Mapping};

/// A box in continuous voxel coordinates: `[min, max)` per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoxelBox {
    pub min: [i64; 3],
    pub max: [i64; 3],
}

/// A field's proxy: its occupied boxes, in voxel space and in world space.
#[derive(Debug, Clone)]
pub struct Proxy {
    /// The time the mapping was resolved at (the first time sample).
    pub time: f64,
    /// Occupied blocks of the field (before merging).
    pub occupied_blocks: usize,
    /// The merged boxes, in voxel space.
    pub voxel_boxes: Vec<VoxelBox>,
    /// The eight world-space corners of each box, corner `k` at voxel
    /// `(x_k, y_k, z_k)` with `x_k = if k & 1 { max } else { min }`, `y` from
    /// bit 1, `z` from bit 2.
    pub corners: Vec<[DVec3; 8]>,
}

/// Shutter open: the first time sample of the mapping (0 for mappings
/// without samples).
pub fn shutter_open(mapping: &Mapping) -> f64 {
    match mapping {
        Mapping::Null => 0.0,
        Mapping::Matrix(m) => m.samples().first().map_or(0.0, |s| s.0),
        Mapping::Frustum(f) => f.samples().first().map_or(0.0, |s| s.0),
    }
}

/// Whether block `b` (flat index `index`) of `field`'s stats grid holds a
/// voxel with a non-zero component (see the module docs).
fn occupied(field: &Field, stats: &BlockStats, b: [u32; 3], index: usize) -> bool {
    let zero = (0..stats.channels()).all(|c| stats.range(index, c) == (0.0, 0.0));
    if zero {
        return false;
    }
    let dw = field.data_window();
    let side = 1i64 << stats.order();
    let lo: [i64; 3] = std::array::from_fn(|a| i64::from(stats.origin()[a]) + i64::from(b[a]) * side);
    let hi: [i64; 3] = std::array::from_fn(|a| (lo[a] + side).min(i64::from(dw.max[a]) + 1));
    let comps = field.components();
    for k in lo[2]..hi[2] {
        for j in lo[1]..hi[1] {
            for i in lo[0]..hi[0] {
                let ijk = [i as i32, j as i32, k as i32];
                if (0..comps).any(|c| field.voxel_f64(ijk, c) != 0.0) {
                    return true;
                }
            }
        }
    }
    false
}

/// The greedy merge of the occupied blocks into disjoint boxes, in block
/// coordinates `[min, max)`.
fn merge_blocks(res: [u32; 3], occ: &[bool]) -> Vec<([u32; 3], [u32; 3])> {
    let [nx, ny, nz] = res.map(|r| r as usize);
    let idx = |x: usize, y: usize, z: usize| (z * ny + y) * nx + x;
    let mut taken = vec![false; occ.len()];
    let free = |taken: &[bool], x: usize, y: usize, z: usize| occ[idx(x, y, z)] && !taken[idx(x, y, z)];
    let mut boxes = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                if !free(&taken, x, y, z) {
                    continue;
                }
                let mut x1 = x + 1;
                while x1 < nx && free(&taken, x1, y, z) {
                    x1 += 1;
                }
                let row_free =
                    |taken: &[bool], yy: usize, zz: usize| (x..x1).all(|xx| free(taken, xx, yy, zz));
                let mut y1 = y + 1;
                while y1 < ny && row_free(&taken, y1, z) {
                    y1 += 1;
                }
                let mut z1 = z + 1;
                while z1 < nz && (y..y1).all(|yy| row_free(&taken, yy, z1)) {
                    z1 += 1;
                }
                for zz in z..z1 {
                    for yy in y..y1 {
                        for xx in x..x1 {
                            taken[idx(xx, yy, zz)] = true;
                        }
                    }
                }
                boxes.push(([x, y, z].map(|v| v as u32), [x1, y1, z1].map(|v| v as u32)));
            }
        }
    }
    boxes
}

impl Proxy {
    /// The proxy of `field` at shutter open.
    pub fn of_field(field: &Field) -> Proxy {
        let time = shutter_open(&field.mapping);
        let stats = field.stats();
        let res = stats.res();
        let mut occ = vec![false; stats.block_count()];
        for z in 0..res[2] {
            for y in 0..res[1] {
                for x in 0..res[0] {
                    if let Some(i) = stats.block_index([x, y, z]) {
                        occ[i] = occupied(field, stats, [x, y, z], i);
                    }
                }
            }
        }
        let occupied_blocks = occ.iter().filter(|&&o| o).count();
        let side = 1i64 << stats.order();
        let origin = stats.origin().map(i64::from);
        let dw = field.data_window();
        let voxel_boxes: Vec<VoxelBox> = merge_blocks(res, &occ)
            .into_iter()
            .map(|(b0, b1)| {
                let mut min = [0i64; 3];
                let mut max = [0i64; 3];
                for a in 0..3 {
                    // Blocks on the far side may stick out of the data window.
                    min[a] = origin[a] + i64::from(b0[a]) * side;
                    max[a] = (origin[a] + i64::from(b1[a]) * side).min(i64::from(dw.max[a]) + 1);
                }
                VoxelBox { min, max }
            })
            .collect();
        let at = field.mapping_at(time);
        let corners = voxel_boxes
            .iter()
            .map(|b| {
                std::array::from_fn(|k| {
                    let pick = |a: usize| if k >> a & 1 == 1 { b.max[a] } else { b.min[a] } as f64;
                    at.voxel_to_world(DVec3::new(pick(0), pick(1), pick(2)))
                })
            })
            .collect();
        Proxy { time, occupied_blocks, voxel_boxes, corners }
    }

    /// World-space axis-aligned bounds of all boxes (`None` if the field has
    /// no occupied block).
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let mut it = self.corners.iter().flatten();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// The proxy as OBJ text: one object `o box_K` per box, 8 vertices and
    /// 6 outward quads each, after a comment header naming `source`.
    pub fn to_obj(&self, source: &str) -> String {
        // The six faces as corner indices, counter-clockwise seen from
        // outside for a right-handed (positive determinant) box.
        const FACES: [[usize; 4]; 6] =
            [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let mut s = String::new();
        s.push_str(&format!("# nimbus proxy of {source}\n"));
        s.push_str(&format!(
            "# {} boxes merged from {} occupied blocks, world space at time {}\n",
            self.voxel_boxes.len(),
            self.occupied_blocks,
            self.time
        ));
        for (k, c) in self.corners.iter().enumerate() {
            s.push_str(&format!("o box_{k}\n"));
            for p in c {
                s.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
            }
            let centre = c.iter().copied().sum::<DVec3>() / 8.0;
            let base = 8 * k + 1;
            for f in FACES {
                let [a, b, cc, d] = f.map(|i| c[i]);
                // Outward if the face normal points away from the centre;
                // a mirroring mapping flips it, so test rather than assume.
                let n = (b - a).cross(cc - a) + (cc - a).cross(d - a);
                let q =
                    if n.dot((a + b + cc + d) * 0.25 - centre) >= 0.0 { f } else { [f[3], f[2], f[1], f[0]] };
                s.push_str(&format!("f {} {} {} {}\n", base + q[0], base + q[1], base + q[2], base + q[3]));
            }
        }
        s
    }

    /// Writes [`Proxy::to_obj`] to `path` atomically.
    pub fn write_obj(&self, path: &Path, source: &str) -> Result<(), String> {
        let text = self.to_obj(source);
        crate::output::atomic(path, |w| w.write_all(text.as_bytes()).map_err(|e| e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_cover(res: [u32; 3], occ: &[bool], boxes: &[([u32; 3], [u32; 3])]) -> Vec<u32> {
        let mut cover = vec![0u32; occ.len()];
        for (b0, b1) in boxes {
            for z in b0[2]..b1[2] {
                for y in b0[1]..b1[1] {
                    for x in b0[0]..b1[0] {
                        cover[((z * res[1] + y) * res[0] + x) as usize] += 1;
                    }
                }
            }
        }
        cover
    }

    #[test]
    fn merged_boxes_cover_exactly_the_occupied_blocks_once() {
        let res = [7, 5, 4];
        let n = (res[0] * res[1] * res[2]) as usize;
        // A deterministic pseudo-random pattern with runs and holes.
        let occ: Vec<bool> = (0..n).map(|i| (i * 2654435761usize) % 7 < 4).collect();
        let boxes = merge_blocks(res, &occ);
        let cover = brute_cover(res, &occ, &boxes);
        for i in 0..n {
            assert_eq!(cover[i], u32::from(occ[i]), "block {i}");
        }
        assert!(boxes.len() < occ.iter().filter(|&&o| o).count(), "nothing merged");
    }

    /// Whether world point `w` is inside the hexahedron `c` (corners as in
    /// [`Proxy::corners`]), by its six outward face planes from the OBJ
    /// orientation: the image of a voxel box is convex with planar faces
    /// under matrix and frustum mappings alike.
    fn inside(c: &[DVec3; 8], w: DVec3) -> bool {
        let obj = Proxy { time: 0.0, occupied_blocks: 1, voxel_boxes: vec![], corners: vec![*c] }.to_obj("t");
        let faces: Vec<[usize; 4]> = obj
            .lines()
            .filter_map(|l| l.strip_prefix("f "))
            .map(|l| {
                let v: Vec<usize> = l.split(' ').map(|x| x.parse::<usize>().unwrap() - 1).collect();
                [v[0], v[1], v[2], v[3]]
            })
            .collect();
        assert_eq!(faces.len(), 6);
        let scale = (c[7] - c[0]).length().max(1e-9);
        faces.iter().all(|f| {
            let [a, b, cc, d] = f.map(|i| c[i]);
            let n = ((b - a).cross(cc - a) + (cc - a).cross(d - a)).normalize();
            n.dot(w - a) <= 1e-9 * scale
        })
    }

    #[test]
    fn frustum_proxy_is_in_world_space_at_shutter_open_and_holds_every_voxel() {
        let field = crate::traversal::bench::synthetic_frustum_buffer([64, 64, 32]).unwrap();
        let proxy = Proxy::of_field(&field);
        assert_eq!(proxy.time, 0.0, "shutter open is the first time sample");
        assert!(!proxy.corners.is_empty());
        let at0 = field.mapping_at(0.0);
        let at1 = field.mapping_at(1.0);
        // Corners are the voxel boxes' corners through the mapping at time 0.
        let b = proxy.voxel_boxes[0];
        let far = DVec3::new(b.max[0] as f64, b.max[1] as f64, b.max[2] as f64);
        assert!((proxy.corners[0][7] - at0.voxel_to_world(far)).length() < 1e-9);
        assert!((proxy.corners[0][7] - at1.voxel_to_world(far)).length() > 1e-3, "motion ignored");
        // Every non-zero voxel centre, in world space at time 0, is inside a box.
        let dw = field.data_window();
        let mut checked = 0;
        for k in dw.min[2]..=dw.max[2] {
            for j in dw.min[1]..=dw.max[1] {
                for i in dw.min[0]..=dw.max[0] {
                    if field.voxel_f64([i, j, k], 0) == 0.0 {
                        continue;
                    }
                    let w = at0.voxel_to_world(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5));
                    assert!(
                        proxy.corners.iter().any(|c| inside(c, w)),
                        "voxel {i} {j} {k} outside the proxy"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "only {checked} voxels");
        // And a point far outside the frustum is in no box.
        assert!(!proxy.corners.iter().any(|c| inside(c, DVec3::new(0.0, 100.0, 0.0))));
    }

    #[test]
    fn a_full_grid_is_one_box_and_an_empty_one_none() {
        let res = [3, 4, 2];
        assert_eq!(merge_blocks(res, &[true; 24]), vec![([0, 0, 0], [3, 4, 2])]);
        assert!(merge_blocks(res, &[false; 24]).is_empty());
    }
}
