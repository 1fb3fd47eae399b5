//! Emitting media as a light: next-event estimation toward volume
//! emission (a fire lights its smoke and the ground around it).
//!
//! Emission in Nimbus is a radiance per unit length `Le(x)` (the
//! `emission` closure; a homogeneous medium's `emission`): a point `p`
//! receives `integral over V of Le(x) T(p, x) / |x - p|^2 dV` from it.
//! Without a light for it, that integral was found only by phase- and
//! BSDF-sampled rays that happened to cross the emitter (155% relative
//! RMSE at 16 spp for a glowing sphere over a plane, issue 16).
//!
//! [`MediaLight`] samples points `x` of emitting space with a density
//! `q(x | p)` (per unit volume) that follows the emitted power seen from
//! the shading point `p`:
//! - each emitting medium gets a grid of cells ([`CELLS_LONG`] along its
//!   longest axis) over the box where a coarse pass of probes saw it emit
//!   ([`TIGHT_SHARE`]); a cell's weight is the
//!   largest emitted luminance over [`PROBES`] stratified jittered probes
//!   in it (the shader's own values, at times spread over the shutter),
//!   raised to [`DILATE`] times its largest face neighbour's, so that
//!   emission the probes missed at an edge keeps some density; its power
//!   is that weight times its volume;
//! - the cells of positive power are the leaves of a binary tree (median
//!   splits of their centres along the longest axis), each node holding
//!   its power and bounds: a light BVH as pbrt-v4's `BVHLightSampler` and
//!   Cycles' light tree build, over emitting cells instead of lights;
//! - a sample descends the tree, taking a child with probability
//!   proportional to its importance `power / max(d^2, (diagonal / 2)^2)`
//!   (`d` from `p` to the node's centre; the clamp keeps a node that
//!   contains `p` finite), then is uniform in the leaf's cell. Uniform
//!   sampling by power alone left the `1/r^2` falloff across a nearby
//!   emitter in the estimate: directly under the glowing sphere of issue
//!   16, 24.6% relative RMSE per 16 samples (10.2% with the tree; BSDF
//!   sampling alone 26%).
//!
//! The integrator connects `x` to `p` by a shadow ray through the media
//! and evaluates `Le(x)` there (the sum over all media, so overlapping
//! emitters are one light: [`MediaLight::lookup`] sums the densities of
//! every grid's cell that holds `x`). The density of a point is the
//! product of the child probabilities on its leaf's path to the root,
//! walked upward.
//!
//! Unbiasedness never depends on the probes: the sampled emission is the
//! shader's value at `x`, and the MIS weights of the light sample and of
//! emission gathered along phase- or BSDF-sampled rays are computed from
//! the same functions of `x` ([`MediaLight::lookup`]), so they sum to one
//! everywhere; where `q(x) = 0` (emission no probe saw) the rays keep
//! weight 1. The probes only decide how well the light sample is spent.
//!
//! The MIS "density" of the ray side at `x` is `p_dir(w) mu(x) / r^2`: the
//! direction's pdf times the rate at which a free flight gathers emission
//! there (its collision rate, for which the cell's largest probed
//! extinction stands in), in the same volume measure as `q(x)`. Near the
//! shading point `q` in solid angle (`q r^2`) goes to 0 while the ray
//! side's stays finite, so the power heuristic removes the `1/r^2`
//! singularity a volume sample has where the shading point sits inside
//! the emitter (fire lighting the smoke inside it).
//!
//! The same grids place emission samples along rays ([`RayEmission`]):
//! where a cell has weight, the integrator's ratio estimator gathers the
//! emission a ray crosses ([`MediaLight::along`], [`MediaLight::covers`]),
//! elsewhere the free flights' collisions do.
//!
//! Invariants: a grid's `weight`, `mu` and `leaf` hold one entry per
//! cell, `leaf` naming the tree's leaf of every cell of positive weight;
//! node 0 is the root, every inner node has two children whose parent it
//! is, and a node's power is its children's sum; the light exists only
//! when some probe saw emission.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::sync::Arc;

use glam::Vec3;
use rayon::prelude::*;

use crate::geometry::{Aabb, Ray};
use crate::math::{PI, Rgb, luminance, mix64};
use crate::media::Medium;
use crate::media::volume::ray::RayContext;

/// Cells along a grid's longest axis.
pub const CELLS_LONG: u32 = 32;
/// Cells along the longest axis of the coarse pass that finds where a
/// medium emits.
pub const COARSE_CELLS_LONG: u32 = 16;
/// The grid covers the coarse cells whose emission exceeds this share of
/// the brightest's: a fire shader's faint glow at heat 0 over the whole
/// smoke column (blackbody at `min_kelvin`) would otherwise stretch it.
/// Emission outside the grid is left to the free flights' collisions.
pub const TIGHT_SHARE: f32 = 1e-3;
/// Probes per cell (2^3 strata, jittered; 27 measured no better on
/// fire.toml).
pub const PROBES: u32 = 8;
/// A cell's weight is at least this share of its largest face
/// neighbour's (module docs).
pub const DILATE: f32 = 0.25;

/// One emitting medium's grid of cells.
#[derive(Debug)]
struct EmissionGrid {
    bounds: Aabb,
    res: [u32; 3],
    /// Cells per unit length along each axis.
    inv_cell: Vec3,
    cell_volume: f32,
    /// Per cell: the sampling weight (a bound on the emitted luminance per
    /// unit length; times the cell's volume, its leaf's power).
    weight: Vec<f32>,
    /// Per cell: the largest probed mean extinction, the ray side's
    /// collision rate in the MIS weights.
    mu: Vec<f32>,
    /// Per cell: its leaf in the tree ([`NO_LEAF`] for cells of weight 0).
    leaf: Vec<u32>,
}

const NO_LEAF: u32 = u32::MAX;

/// A node of the tree over emitting cells (module docs).
#[derive(Debug, Clone, Copy)]
struct Node {
    min: Vec3,
    max: Vec3,
    power: f32,
    parent: u32,
    /// Children `[a, b]` of an inner node; for a leaf `[grid, cell]`.
    kids: [u32; 2],
    is_leaf: bool,
}

impl Node {
    /// `power / max(d^2, (diagonal / 2)^2)` seen from `p`.
    fn importance(&self, p: Vec3) -> f32 {
        let c = 0.5 * (self.min + self.max);
        let half_diag2 = 0.25 * (self.max - self.min).length_squared();
        self.power / (p - c).length_squared().max(half_diag2)
    }
}

impl EmissionGrid {
    /// An empty grid over `b`, `cells_long` cells along its longest axis
    /// (cells about cubic); `None` for an empty or degenerate box.
    fn over(b: Aabb, cells_long: u32) -> Option<EmissionGrid> {
        let size = b.max - b.min;
        let long = size.max_element();
        if b.is_empty() || !(long > 0.0) || !long.is_finite() {
            return None;
        }
        let res =
            size.to_array().map(|s| ((cells_long as f32 * s / long).ceil() as u32).clamp(1, cells_long));
        let cell = size / Vec3::new(res[0] as f32, res[1] as f32, res[2] as f32);
        let n = (res[0] * res[1] * res[2]) as usize;
        let grid = EmissionGrid {
            bounds: b,
            res,
            inv_cell: Vec3::ONE / cell,
            cell_volume: cell.x * cell.y * cell.z,
            weight: vec![0.0; n],
            mu: vec![0.0; n],
            leaf: vec![NO_LEAF; n],
        };
        (grid.cell_volume > 0.0 && grid.inv_cell.is_finite()).then_some(grid)
    }

    /// The cell holding `x`: the grid is closed, like the regions of
    /// media (a point on the far face is in the last cell), so that every
    /// point a medium's region holds and the grid's bounds cover is in a
    /// cell. Half-open, a dense emitter's collisions rounded onto its face
    /// fell outside and gathered emission twice (1.2% too bright at
    /// sigma_a 1e5).
    fn index(&self, x: Vec3) -> Option<usize> {
        let f = (x - self.bounds.min) * self.inv_cell;
        let [nx, ny, nz] = self.res;
        let n = Vec3::new(nx as f32, ny as f32, nz as f32);
        if !(f.cmpge(Vec3::ZERO).all() && f.cmple(n).all()) {
            return None;
        }
        let (i, j, k) = ((f.x as u32).min(nx - 1), (f.y as u32).min(ny - 1), (f.z as u32).min(nz - 1));
        Some(((k * ny + j) * nx + i) as usize)
    }

    /// Appends a [`Span`] for each cell `ray` crosses within `[t0, t1]`
    /// (a grid DDA), in order.
    fn spans(&self, ray: &Ray, t0: f32, t1: f32, out: &mut Vec<Span>) {
        let Some((ta, tb)) = self.bounds.intersect(ray.o, ray.d.recip(), t0, t1) else {
            return;
        };
        let res = self.res.map(|r| r as i32);
        // The entry cell, from a point just inside the clipped range.
        let f = (ray.at(ta + 1e-4 * (tb - ta)) - self.bounds.min) * self.inv_cell;
        let mut cell = [0usize, 1, 2].map(|a| (f[a].floor() as i32).clamp(0, res[a] - 1));
        let size = Vec3::ONE / self.inv_cell;
        let mut step = [0i32; 3];
        let mut t_next = [f32::INFINITY; 3];
        let mut t_delta = [f32::INFINITY; 3];
        for a in 0..3 {
            let d = ray.d[a];
            if d > 0.0 {
                step[a] = 1;
                let edge = self.bounds.min[a] + (cell[a] + 1) as f32 * size[a];
                t_next[a] = (edge - ray.o[a]) / d;
                t_delta[a] = size[a] / d;
            } else if d < 0.0 {
                step[a] = -1;
                let edge = self.bounds.min[a] + cell[a] as f32 * size[a];
                t_next[a] = (edge - ray.o[a]) / d;
                t_delta[a] = -size[a] / d;
            }
        }
        let mut t = ta;
        // A ray crosses at most the sum of the resolutions (plus slack for
        // rounding at cell corners).
        for _ in 0..(res[0] + res[1] + res[2] + 3) {
            let a = if t_next[0] <= t_next[1] && t_next[0] <= t_next[2] {
                0
            } else if t_next[1] <= t_next[2] {
                1
            } else {
                2
            };
            let exit = t_next[a].min(tb);
            let idx = ((cell[2] * res[1] + cell[1]) * res[0] + cell[0]) as usize;
            if exit > t {
                out.push(Span {
                    t0: t,
                    t1: exit,
                    weight: self.weight[idx],
                    mu: self.mu[idx],
                    ..Span::default()
                });
            }
            if !(t_next[a] < tb) {
                return;
            }
            t = exit;
            cell[a] += step[a];
            if cell[a] < 0 || cell[a] >= res[a] {
                return;
            }
            t_next[a] += t_delta[a];
        }
    }

    fn cell_box(&self, idx: usize) -> (Vec3, Vec3) {
        let [nx, ny, _] = self.res;
        let idx = idx as u32;
        let c = Vec3::new((idx % nx) as f32, ((idx / nx) % ny) as f32, (idx / (nx * ny)) as f32);
        let size = Vec3::ONE / self.inv_cell;
        (self.bounds.min + c * size, size)
    }
}

/// The emission of a scene's media as one light (module docs).
#[derive(Debug)]
pub struct MediaLight {
    grids: Vec<EmissionGrid>,
    nodes: Vec<Node>,
    /// Estimated emitted power, `4 pi integral Le dV` (RGB).
    power: Rgb,
}

/// What a point of emitting space looks like to the light from a shading
/// point: its density and the ray side's collision rate there.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct MediaLookup {
    /// `q(x | p)`, per unit volume.
    pub density: f32,
    /// `mu(x)`, per unit length.
    pub mu: f32,
}

/// One grid cell a ray crosses (for [`RayEmission`]).
#[derive(Copy, Clone, Debug, Default)]
pub struct Span {
    pub t0: f32,
    pub t1: f32,
    /// The cell's sampling weight and proxy extinction.
    pub weight: f32,
    pub mu: f32,
    /// The proxy optical depth from where the ray enters the grid to `t0`.
    pub tau0: f32,
    /// The span's mass in the uniform and in the attenuated part.
    pub mass_u: f32,
    pub mass_e: f32,
}

/// Where a ray samples the emission it crosses: the mixture
/// `F weight(t) / W_u + (1 - F) weight(t) exp(-tau(t)) / W_e`, `F` =
/// [`ALONG_FLOOR`], with `weight` the cells' sampling weights, `tau` the
/// optical depth of their probed extinction from where the ray enters
/// the grid, and `W_u`, `W_e` the two parts' integrals along the ray:
/// emission behind a dense flame is sampled less, and the uniform part
/// keeps every emitting cell reachable whatever the proxy says (the
/// estimate divides by this density, so it stays unbiased). Summed over
/// overlapping grids. Built by [`MediaLight::along`]; scratch owned by
/// the caller.
#[derive(Clone, Debug, Default)]
pub struct RayEmission {
    spans: Vec<Span>,
    /// `W_u` and `W_e`.
    uniform: f32,
    attenuated: f32,
}

/// The uniform share of [`RayEmission`]'s density.
pub const ALONG_FLOOR: f32 = 0.2;

impl RayEmission {
    /// A distance for `u` in [0, 1): `u` below `F` picks the uniform part.
    pub fn sample(&self, u: f32) -> Option<f32> {
        let uniform = u < ALONG_FLOOR;
        let (v, total) = if uniform {
            (u / ALONG_FLOOR, self.uniform)
        } else {
            ((u - ALONG_FLOOR) / (1.0 - ALONG_FLOOR), self.attenuated)
        };
        let mut target = v.clamp(0.0, ONE_BELOW) * total;
        let sp = self.spans.iter().find(|sp| {
            let m = if uniform { sp.mass_u } else { sp.mass_e };
            let hit = target < m;
            if !hit {
                target -= m;
            }
            hit
        })?;
        let len = sp.t1 - sp.t0;
        let x = if uniform || !(sp.mu * len >= 1e-4) {
            (target / if uniform { sp.mass_u } else { sp.mass_e }).clamp(0.0, 1.0) * len
        } else {
            // The truncated exponential's inverse CDF.
            let w = (target / sp.mass_e).clamp(0.0, 1.0);
            -(-w * -(-sp.mu * len).exp_m1()).ln_1p() / sp.mu
        };
        Some((sp.t0 + x).clamp(sp.t0, sp.t1))
    }

    /// The density of [`Self::sample`] at `t`.
    pub fn pdf(&self, t: f32) -> f32 {
        let (mut fu, mut fe) = (0.0f32, 0.0f32);
        for sp in self.spans.iter().filter(|sp| sp.t0 <= t && t <= sp.t1 && sp.weight > 0.0) {
            fu += sp.weight;
            fe += sp.weight * (-(sp.tau0 + sp.mu * (t - sp.t0))).exp();
        }
        let u = if self.uniform > 0.0 { ALONG_FLOOR * fu / self.uniform } else { 0.0 };
        let e = if self.attenuated > 0.0 { (1.0 - ALONG_FLOOR) * fe / self.attenuated } else { 0.0 };
        u + e
    }
}

/// A probe's place in its cell: stratum `s` of the `k`^3 (`probes` =
/// `k`^3), jittered by the hash `h`.
fn probe_point(origin: Vec3, size: Vec3, probes: u32, s: u32, h: u64) -> Vec3 {
    let k = (1..=4).find(|k| k * k * k >= probes).unwrap_or(4);
    let jit = Vec3::new(
        (h & 0xffff) as f32 / 65536.0,
        ((h >> 16) & 0xffff) as f32 / 65536.0,
        ((h >> 32) & 0xffff) as f32 / 65536.0,
    );
    let st = Vec3::new((s % k) as f32, ((s / k) % k) as f32, (s / (k * k)) as f32);
    origin + size * (st + jit) / k as f32
}

/// Per cell of one grid: (largest emitted luminance, summed emission,
/// largest mean extinction) over its probes.
fn probe_cells(
    m: &Medium,
    grid: &EmissionGrid,
    shutter: [f32; 2],
    probes: u32,
    salt: u64,
) -> Vec<(f32, Rgb, f32)> {
    let n = grid.weight.len();
    (0..n)
        .into_par_iter()
        .map(|idx| {
            let (origin, size) = grid.cell_box(idx);
            let mut out = (0.0f32, Rgb::ZERO, 0.0f32);
            for s in 0..probes {
                let h = mix64(salt ^ ((idx as u64) << 8 | u64::from(s)));
                let p = probe_point(origin, size, probes, s, h);
                let tu = ((h >> 48) & 0xffff) as f32 / 65536.0;
                let time = shutter[0] + tu * (shutter[1] - shutter[0]);
                let Some(c) = m.coefficients_dir(p, Vec3::NEG_Z, time, &RayContext::NONE) else {
                    continue;
                };
                let e = c.emission.max(Rgb::ZERO);
                let lum = luminance(e);
                if lum.is_finite() && lum > 0.0 {
                    out.0 = out.0.max(lum);
                    out.1 += e;
                }
                let st = crate::math::average(c.sigma_t());
                if st.is_finite() && st > out.2 {
                    out.2 = st;
                }
            }
            out
        })
        .collect()
}

impl MediaLight {
    /// The light over the emission of `media` probed over `shutter`, or
    /// `None` when no probe saw emission. Deterministic (hashed probes);
    /// probes run in parallel.
    pub fn build(media: &[Medium], shutter: [f32; 2]) -> Option<Arc<MediaLight>> {
        let mut grids = Vec::new();
        let mut power = Rgb::ZERO;
        for (mi, m) in media.iter().enumerate() {
            // A coarse pass finds where the medium emits (nothing: it costs
            // no more, as in cloud64 or the smoke examples); the grid is
            // then built over that box ([`TIGHT_SHARE`]), one coarse cell
            // wider, so that a
            // flame at the foot of a tall smoke column gets the grid's
            // resolution rather than a few cells of the column's.
            let salt = mix64(0x6d65_6469_615f_6c74 ^ mi as u64);
            let Some(coarse) = EmissionGrid::over(m.bounds(), COARSE_CELLS_LONG) else {
                continue;
            };
            let seen = probe_cells(m, &coarse, shutter, PROBES, salt ^ 1);
            let mut tight = Aabb::EMPTY;
            let pad = Vec3::ONE / coarse.inv_cell;
            let brightest = seen.iter().map(|c| c.0).fold(0.0f32, f32::max);
            for (idx, c) in seen.iter().enumerate() {
                if c.0 > TIGHT_SHARE * brightest {
                    let (lo, size) = coarse.cell_box(idx);
                    tight = tight.union(&Aabb::new(lo - pad, lo + size + pad));
                }
            }
            if tight.is_empty() {
                continue;
            }
            let tight = Aabb::new(tight.min.max(coarse.bounds.min), tight.max.min(coarse.bounds.max));
            let Some(mut grid) = EmissionGrid::over(tight, CELLS_LONG) else {
                continue;
            };
            let (n, res) = (grid.weight.len(), grid.res);
            let probed = probe_cells(m, &grid, shutter, PROBES, salt);
            let mut raw = vec![0.0f32; n];
            for (idx, &(lum, sum, st)) in probed.iter().enumerate() {
                raw[idx] = lum;
                grid.mu[idx] = st;
                power += sum * (grid.cell_volume / PROBES as f32);
            }
            dilate(&raw, res, &mut grid.weight);
            grids.push(grid);
        }
        let mut leaves = Vec::new();
        for (gi, g) in grids.iter().enumerate() {
            for (ci, &w) in g.weight.iter().enumerate() {
                let power = w * g.cell_volume;
                if power > 0.0 && power.is_finite() {
                    let (min, size) = g.cell_box(ci);
                    let kids = [gi as u32, ci as u32];
                    leaves.push(Node { min, max: min + size, power, parent: 0, kids, is_leaf: true });
                }
            }
        }
        if leaves.is_empty() {
            return None;
        }
        let mut nodes = Vec::with_capacity(2 * leaves.len());
        build_tree(&mut leaves, 0, &mut nodes);
        for (i, n) in nodes.iter().enumerate() {
            if n.is_leaf {
                grids[n.kids[0] as usize].leaf[n.kids[1] as usize] = i as u32;
            }
        }
        if !(nodes[0].power > 0.0 && nodes[0].power.is_finite()) {
            return None;
        }
        Some(Arc::new(MediaLight { grids, nodes, power: power * (4.0 * PI) }))
    }

    /// Estimated emitted power `4 pi integral Le dV` (RGB; self-absorption
    /// not taken off).
    pub fn power(&self) -> Rgb {
        self.power
    }

    /// A point of emitting space seen from `p`, for `u` in [0, 1)^3: down
    /// the tree by importance with `u[0]` (rescaled at each node), then
    /// uniform in the leaf's cell with `u[1]`, `u[2]` and the rest of
    /// `u[0]`. Its density is [`Self::lookup`]'s.
    pub fn sample(&self, p: Vec3, u: [f32; 3]) -> Option<Vec3> {
        let mut n = &self.nodes[0];
        let mut v = u[0];
        while !n.is_leaf {
            let (a, b) = (&self.nodes[n.kids[0] as usize], &self.nodes[n.kids[1] as usize]);
            let (ia, ib) = (a.importance(p), b.importance(p));
            let pa = ia / (ia + ib);
            if !pa.is_finite() {
                return None;
            }
            if v < pa {
                v = (v / pa).min(ONE_BELOW);
                n = a;
            } else {
                v = ((v - pa) / (1.0 - pa)).clamp(0.0, ONE_BELOW);
                n = b;
            }
        }
        Some(n.min + (n.max - n.min) * Vec3::new(v, u[1], u[2]))
    }

    /// The sampling density at `x` seen from `p`, and the collision rate
    /// at `x` (zero outside every grid): the functions both sides of the
    /// MIS weights use.
    pub fn lookup(&self, p: Vec3, x: Vec3) -> MediaLookup {
        let mut out = MediaLookup::default();
        for g in &self.grids {
            let Some(i) = g.index(x) else {
                continue;
            };
            out.mu += g.mu[i];
            if g.leaf[i] != NO_LEAF {
                out.density += self.leaf_probability(p, g.leaf[i]) / g.cell_volume;
            }
        }
        out
    }

    /// Whether some grid's cell of positive weight holds `x`: where
    /// [`Self::along`] and [`Self::sample`] reach.
    pub fn covers(&self, x: Vec3) -> bool {
        self.grids.iter().any(|g| g.index(x).is_some_and(|i| g.leaf[i] != NO_LEAF))
    }

    /// The distribution of emission samples along `ray` within
    /// `[t0, t1]`, into `d` (see [`RayEmission`]); `false` where the ray
    /// crosses no emitting cell.
    pub fn along(&self, ray: &Ray, t0: f32, t1: f32, d: &mut RayEmission) -> bool {
        d.spans.clear();
        for g in &self.grids {
            let first = d.spans.len();
            g.spans(ray, t0, t1, &mut d.spans);
            // The proxy optical depth from where the ray enters this grid.
            let mut tau = 0.0f32;
            for sp in &mut d.spans[first..] {
                sp.tau0 = tau;
                let len = sp.t1 - sp.t0;
                sp.mass_u = sp.weight * len;
                sp.mass_e = sp.weight * (-tau).exp() * crate::math::exp_integral(sp.mu, len);
                tau += sp.mu * len;
            }
        }
        d.uniform = d.spans.iter().map(|s| s.mass_u).sum();
        d.attenuated = d.spans.iter().map(|s| s.mass_e).sum();
        // Without attenuated mass (every emitting cell behind an opaque
        // proxy) the uniform part takes all samples.
        if !(d.attenuated > 0.0 && d.attenuated.is_finite()) {
            d.attenuated = 0.0;
        }
        d.uniform > 0.0 && d.uniform.is_finite()
    }

    /// The probability that [`Self::sample`] from `p` picks leaf `leaf`.
    fn leaf_probability(&self, p: Vec3, leaf: u32) -> f32 {
        let mut prob = 1.0f32;
        let mut i = leaf;
        while i != 0 {
            let parent = &self.nodes[self.nodes[i as usize].parent as usize];
            let (ia, ib) = (
                self.nodes[parent.kids[0] as usize].importance(p),
                self.nodes[parent.kids[1] as usize].importance(p),
            );
            let mine = if parent.kids[0] == i { ia } else { ib };
            prob *= mine / (ia + ib);
            i = self.nodes[i as usize].parent;
        }
        if prob.is_finite() { prob } else { 0.0 }
    }
}

/// The largest f32 below 1.
const ONE_BELOW: f32 = 1.0 - f32::EPSILON / 2.0;

/// Appends the subtree over `leaves` to `nodes` with parent `parent`
/// (median split of the centres along the longest axis of their bounds);
/// returns its index.
fn build_tree(leaves: &mut [Node], parent: u32, nodes: &mut Vec<Node>) -> u32 {
    let me = nodes.len() as u32;
    if leaves.len() == 1 {
        nodes.push(Node { parent, ..leaves[0] });
        return me;
    }
    let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    let (mut cmin, mut cmax) = (min, max);
    let mut power = 0.0f32;
    for l in leaves.iter() {
        min = min.min(l.min);
        max = max.max(l.max);
        let c = 0.5 * (l.min + l.max);
        cmin = cmin.min(c);
        cmax = cmax.max(c);
        power += l.power;
    }
    nodes.push(Node { min, max, power, parent, kids: [0, 0], is_leaf: false });
    let ext = cmax - cmin;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = leaves.len() / 2;
    leaves.select_nth_unstable_by(mid, |a, b| {
        let (ca, cb) = (a.min[axis] + a.max[axis], b.min[axis] + b.max[axis]);
        ca.total_cmp(&cb)
    });
    let (lo, hi) = leaves.split_at_mut(mid);
    let a = build_tree(lo, me, nodes);
    let b = build_tree(hi, me, nodes);
    nodes[me as usize].kids = [a, b];
    me
}

/// `out[c] = max(raw[c], DILATE * max over c's face neighbours of raw)`.
fn dilate(raw: &[f32], res: [u32; 3], out: &mut [f32]) {
    let [nx, ny, nz] = res.map(|r| r as i64);
    let at = |i: i64, j: i64, k: i64| -> f32 {
        if i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz {
            0.0
        } else {
            raw[((k * ny + j) * nx + i) as usize]
        }
    };
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let n = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
                    .iter()
                    .map(|&(a, b, c)| at(i + a, j + b, k + c))
                    .fold(0.0f32, f32::max);
                out[((k * ny + j) * nx + i) as usize] = at(i, j, k).max(DILATE * n);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::media::{HomogeneousMedium, MediumRegion, MsParams};

    fn glowing_box(h: f32, le: Rgb) -> Medium {
        Medium::Homogeneous(HomogeneousMedium {
            region: MediumRegion::Box(Aabb::new(Vec3::splat(-h), Vec3::splat(h))),
            sigma_a: Rgb::splat(2.0),
            sigma_s: Rgb::ZERO,
            g: 0.0,
            emission: le,
            ms: MsParams::default(),
        })
    }

    /// A uniform box seen from far away: nearly uniform density `1 / V`
    /// (the cells' importances differ by their distance), power
    /// `4 pi Le V`; no light for a medium that does not emit.
    #[test]
    fn uniform_box() {
        let le = Rgb::new(1.0, 2.0, 3.0);
        let l = MediaLight::build(&[glowing_box(0.5, le)], [0.0, 0.0]).unwrap();
        let far = Vec3::new(0.0, 0.0, 1e4);
        let q = l.lookup(far, Vec3::new(0.1, -0.3, 0.2));
        assert!((q.density - 1.0).abs() < 1e-3, "{q:?}");
        assert_eq!(q.mu, 2.0);
        assert_eq!(l.lookup(far, Vec3::splat(0.6)), MediaLookup::default());
        let want = le * 4.0 * PI;
        assert!((l.power() - want).abs().max_element() < 1e-3 * want.max_element(), "{}", l.power());
        assert!(MediaLight::build(&[glowing_box(0.5, Rgb::ZERO)], [0.0, 0.0]).is_none());
    }

    /// Sampled points follow `lookup`'s density from a shading point
    /// inside the emitter and from one outside: a histogram over 4^3 bins
    /// of two overlapping boxes of different emission matches the density
    /// integrated over each bin (every bin within 5 standard errors), and
    /// the density integrates to 1.
    #[test]
    fn sampling_matches_lookup() {
        let a = glowing_box(0.5, Rgb::splat(1.0));
        let mut b = glowing_box(0.25, Rgb::splat(8.0));
        if let Medium::Homogeneous(h) = &mut b {
            h.region = MediumRegion::Box(Aabb::new(Vec3::new(0.0, -0.25, -0.25), Vec3::new(0.5, 0.25, 0.25)));
        }
        let l = MediaLight::build(&[a, b], [0.0, 0.0]).unwrap();
        let bins = 4usize;
        let bin = |x: Vec3| {
            let f = ((x + Vec3::splat(0.5)) * bins as f32).floor();
            (f.z as usize * bins + f.y as usize) * bins + f.x as usize
        };
        for p in [Vec3::new(0.1, 0.05, -0.2), Vec3::new(-1.5, 0.7, 0.4)] {
            let n = 200_000u32;
            let mut hist = vec![0u32; bins * bins * bins];
            for k in 0..n {
                let h = mix64(u64::from(k));
                let u = [
                    (k as f32 + 0.5) / n as f32,
                    (h & 0xffffff) as f32 / 16777216.0,
                    ((h >> 24) & 0xffffff) as f32 / 16777216.0,
                ];
                let x = l.sample(p, u).unwrap();
                assert!(l.lookup(p, x).density > 0.0);
                hist[bin(x)] += 1;
            }
            // Expected mass per bin by a midpoint quadrature of lookup
            // (exact: the density is constant on the cells, which the
            // quadrature points resolve).
            let m = 32usize;
            let cell = 1.0 / (bins * m) as f32;
            let mut want = vec![0.0f64; hist.len()];
            for k in 0..bins * m {
                for j in 0..bins * m {
                    for i in 0..bins * m {
                        let x = Vec3::new(i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5) * cell
                            - Vec3::splat(0.5);
                        want[bin(x)] += f64::from(l.lookup(p, x).density) * f64::from(cell.powi(3));
                    }
                }
            }
            let sum: f64 = want.iter().sum();
            assert!((sum - 1.0).abs() < 1e-3, "from {p}: density integrates to {sum}");
            for (i, (&h, &w)) in hist.iter().zip(&want).enumerate() {
                let e = w * f64::from(n);
                let se = e.sqrt().max(1.0);
                assert!((f64::from(h) - e).abs() < 5.0 * se, "from {p}: bin {i}: {h} vs {e:.1}");
            }
        }
    }
}
