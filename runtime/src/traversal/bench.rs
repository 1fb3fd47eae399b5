//! The traversal benchmark behind `nimbus bench traversal`: segments per
//! ray, the fraction of ray length skipped against marching the volume's
//! bounding box, and rays per second, for the DDA and the kd-tree paths, on
//! the cloud64 field and on a synthetic sparse frustum buffer.
//!
//! Rays are deterministic (a fixed SplitMix64 sequence): each starts on a
//! sphere around the volume's world bounds and aims at a uniform point inside
//! them, so every ray crosses the bounding box. Timings are wall-clock and
//! vary between runs; the other columns are exact and repeatable.

use std::hint::black_box;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use super::{Bounded, Ray, Shape, Traversal, TraversalOptions};
use crate::field::mapping::frustum_matrices;
use crate::field::{Box3i, Field, FieldData, FrustumMapping, Mapping, Precision, SparseField, ZDistribution};
use crate::io::FormatReader;
use crate::io::raw::RawReader;

/// One row of the table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BenchRow {
    /// Volume name (`cloud64`, `frustum_sparse`).
    pub volume: String,
    /// `dda` or `kd`.
    pub path: &'static str,
    pub rays: usize,
    /// Occupied blocks / all blocks.
    pub occupied_blocks: String,
    pub segments_per_ray: f64,
    /// 1 - (length inside segments) / (length inside the world bounds).
    pub skipped_fraction: f64,
    pub rays_per_second: f64,
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` rays from a sphere around `[lo, hi]` through uniform points inside.
pub fn rays_through(lo: DVec3, hi: DVec3, n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = Rng(seed);
    let c = (lo + hi) * 0.5;
    let r = (hi - lo).length();
    (0..n)
        .map(|_| {
            let z = rng.next() * 2.0 - 1.0;
            let phi = rng.next() * std::f64::consts::TAU;
            let s = (1.0 - z * z).sqrt();
            let o = c + DVec3::new(s * phi.cos(), s * phi.sin(), z) * r;
            let target = lo + (hi - lo) * DVec3::new(rng.next(), rng.next(), rng.next());
            Ray::new(o, (target - o).normalize(), rng.next())
        })
        .collect()
}

/// The cloud64 field from its raw file.
pub fn load_cloud64(path: &Path) -> Result<Field, String> {
    let r = RawReader::open(path).map_err(|e| e.to_string())?;
    r.load(0).map_err(|e| e.to_string())
}

/// A sparse frustum buffer of `res` voxels (blocks of 8^3) whose allocated
/// blocks hold a few spherical puffs in voxel space; values in `[0, 1]`.
pub fn synthetic_frustum_buffer(res: [u32; 3]) -> Result<Field, String> {
    let ext = Box3i::from_res(res);
    let mut s = SparseField::new(ext, ext, 1, Precision::F32, 3).map_err(|e| e.0)?;
    let puffs = [([0.3, 0.4, 0.3], 0.15), ([0.7, 0.6, 0.5], 0.12), ([0.5, 0.3, 0.8], 0.1)];
    let bs = 8u32;
    let br = s.block_res();
    for bk in 0..br[2] {
        for bj in 0..br[1] {
            for bi in 0..br[0] {
                let mut vals = vec![0.0f32; (bs * bs * bs) as usize];
                let mut any = false;
                for k in 0..bs {
                    for j in 0..bs {
                        for i in 0..bs {
                            let v = [bi * bs + i, bj * bs + j, bk * bs + k];
                            let p = [0, 1, 2].map(|a| (f64::from(v[a]) + 0.5) / f64::from(res[a]));
                            let mut d = 0.0f64;
                            for (c, r) in puffs {
                                let q: f64 = (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>().sqrt();
                                d = d.max(1.0 - q / r);
                            }
                            if d > 0.0 {
                                any = true;
                                vals[((k * bs + j) * bs + i) as usize] = d as f32;
                            }
                        }
                    }
                }
                if any {
                    s.set_block([bi, bj, bk], &vals).map_err(|e| e.0)?;
                }
            }
        }
    }
    let (ss0, cs0) = frustum_matrices(DVec3::new(0.0, 1.0, 10.0), 2.0, 20.0, 0.8);
    let (ss1, cs1) = frustum_matrices(DVec3::new(0.5, 1.2, 9.5), 2.0, 19.0, 0.8);
    let m = FrustumMapping::new(vec![(0.0, ss0, cs0), (1.0, ss1, cs1)], ZDistribution::Perspective)
        .map_err(|e| e.0)?;
    Ok(Field::new("frustum", "density", Mapping::Frustum(m), FieldData::Sparse(s)))
}

/// Measures one traversal over `rays`.
fn measure(volume: &str, path: &'static str, field: &Field, tr: &Traversal, rays: &[Ray]) -> BenchRow {
    let (mut segs, mut inside, mut bounded) = (0usize, 0.0f64, 0.0f64);
    for r in rays {
        let (lo, hi) = field.world_bounds(r.time);
        if let Ok(b) = Bounded::new(Shape::Box { min: DVec3::from(lo), max: DVec3::from(hi) }, 1.0)
            && let Some((a, b)) = b.clip(r, 0.0, f64::INFINITY)
        {
            bounded += b - a;
        }
        for s in tr.segments(r, 0.0, f64::INFINITY) {
            segs += 1;
            inside += s.t1 - s.t0;
        }
    }
    // Timed pass: the walk alone, consumer doing only a sum.
    let start = Instant::now();
    let mut acc = 0.0;
    for r in rays {
        tr.walk(r, 0.0, f64::INFINITY, &mut |s| {
            acc += s.majorant * (s.t1 - s.t0);
            ControlFlow::Continue(())
        });
    }
    black_box(acc);
    let secs = start.elapsed().as_secs_f64().max(1e-9);
    let g = match tr {
        Traversal::Grid(g) => Some(&g.grid),
        _ => None,
    };
    let grid = g.cloned().or_else(|| super::BlockGrid::from_field(field, 1.0).ok());
    let occupied_blocks = grid.map(|g| format!("{}/{}", g.occupied(), g.majorant.len())).unwrap_or_default();
    BenchRow {
        volume: volume.into(),
        path,
        rays: rays.len(),
        occupied_blocks,
        segments_per_ray: segs as f64 / rays.len().max(1) as f64,
        skipped_fraction: if bounded > 0.0 { 1.0 - inside / bounded } else { 0.0 },
        rays_per_second: rays.len() as f64 / secs,
    }
}

/// Runs the benchmark with `n` rays per row. `cloud64` is the path of
/// `density_64.raw` (or its `.json`); its rows are skipped with an error
/// message when it cannot be loaded.
pub fn traversal_bench(cloud64: &Path, n: usize) -> Result<Vec<BenchRow>, String> {
    let opts = TraversalOptions { scale: 20.0, merge_ratio: 1.5 };
    let mut rows = Vec::new();
    let cloud = load_cloud64(cloud64)?;
    let (lo, hi) = cloud.world_bounds(0.0);
    let rays = rays_through(DVec3::from(lo), DVec3::from(hi), n, 1);
    let dda = Traversal::for_field(&cloud, &opts).map_err(|e| e.0)?;
    rows.push(measure("cloud64", "dda", &cloud, &dda, &rays));
    let kd = Traversal::kd_for_field(&cloud, &opts).map_err(|e| e.0)?;
    rows.push(measure("cloud64", "kd", &cloud, &kd, &rays));
    let fr = synthetic_frustum_buffer([128, 128, 64])?;
    let (lo, hi) = fr.world_bounds(0.5);
    let rays = rays_through(DVec3::from(lo), DVec3::from(hi), n, 2);
    let kd = Traversal::for_field(&fr, &opts).map_err(|e| e.0)?;
    rows.push(measure("frustum_sparse", "kd", &fr, &kd, &rays));
    Ok(rows)
}
