//! Advection: semi-Lagrangian with a second-order (midpoint) backtrace, and
//! MacCormack's correction with Selle et al.'s clamp (2008).
//!
//! Semi-Lagrangian: `q_new(x) = q(x - dt u(x))`, unconditionally stable and
//! diffusive. MacCormack runs it forward (`q^`) and back (`q~`, from `q^`
//! with `-dt`) and adds half the round trip's error, `q^ + (q - q~) / 2`;
//! where the result leaves the range of the 8 values `q^` interpolated it
//! falls back to `q^`, which keeps it stable and free of new extrema.
//!
//! The scalars share one velocity, so their backtraced points are computed
//! once per step ([`Traces`]) and every scalar reuses them.

use crate::grid::{Array3, CellBox, Velocity, for_slices};

/// Position of `p` traced through `vel` over `dt` seconds (negative: back),
/// in grid units, by the midpoint rule.
#[inline]
fn trace(vel: &Velocity, p: [f32; 3], dt_cells: f32) -> [f32; 3] {
    let v0 = vel.sample(p);
    let pm = [0, 1, 2].map(|a| p[a] + 0.5 * dt_cells * v0[a]);
    let vm = vel.sample(pm);
    [0, 1, 2].map(|a| p[a] + dt_cells * vm[a])
}

/// Backward and forward traced positions of every cell centre in a box.
pub struct Traces {
    pub cells: CellBox,
    back: Vec<[f32; 3]>,
    fwd: Vec<[f32; 3]>,
}

impl Traces {
    /// Traces the centres of `cells` through `vel` (world units per second)
    /// over `dt` seconds, with cells of size `h`.
    pub fn new(vel: &Velocity, cells: CellBox, dt: f32, h: f32) -> Traces {
        Traces::at_offset(vel, cells, [0.5; 3], dt, h)
    }

    /// Traces the elements `cells` of an array whose element (0, 0, 0) sits
    /// at `offset` (grid units): cell centres or the faces of one axis.
    pub fn at_offset(vel: &Velocity, cells: CellBox, offset: [f32; 3], dt: f32, h: f32) -> Traces {
        use rayon::prelude::*;
        let s = cells.size();
        let dtc = dt / h;
        let per_slice = s[0] * s[1];
        let mut back = vec![[0.0f32; 3]; cells.cells()];
        let mut fwd = vec![[0.0f32; 3]; cells.cells()];
        back.par_chunks_mut(per_slice.max(1)).zip(fwd.par_chunks_mut(per_slice.max(1))).enumerate().for_each(
            |(dk, (b, f))| {
                let k = cells.lo[2] + dk;
                for j in 0..s[1] {
                    for i in 0..s[0] {
                        let p = [
                            (cells.lo[0] + i) as f32 + offset[0],
                            (cells.lo[1] + j) as f32 + offset[1],
                            k as f32 + offset[2],
                        ];
                        b[j * s[0] + i] = trace(vel, p, -dtc);
                        f[j * s[0] + i] = trace(vel, p, dtc);
                    }
                }
            },
        );
        Traces { cells, back, fwd }
    }

    #[inline]
    fn at(&self, v: &[[f32; 3]], i: usize, j: usize, k: usize) -> [f32; 3] {
        let s = self.cells.size();
        v[(k - self.cells.lo[2]) * s[0] * s[1] + (j - self.cells.lo[1]) * s[0] + (i - self.cells.lo[0])]
    }
}

/// MacCormack advection of array `q` along `tr` (traced at `q`'s element
/// positions) into `out` (inside the traced box; zero outside it).
/// `scratch` (shaped as `q`) holds the forward step.
pub fn advect_scalar(q: &Array3, tr: &Traces, out: &mut Array3, scratch: &mut Array3) {
    let b = tr.cells;
    // q^ = q(back).
    scratch.fill(0.0);
    for_slices(scratch, b.lo[2], b.hi[2], |k, s| {
        for j in b.lo[1]..b.hi[1] {
            for i in b.lo[0]..b.hi[0] {
                s[j * q.n[0] + i] = q.sample(tr.at(&tr.back, i, j, k));
            }
        }
    });
    // q~ = q^(fwd); result q^ + (q - q~)/2, clamped.
    out.fill(0.0);
    let fwd_step = &*scratch;
    for_slices(out, b.lo[2], b.hi[2], |k, s| {
        for j in b.lo[1]..b.hi[1] {
            for i in b.lo[0]..b.hi[0] {
                let hat = fwd_step.at(i, j, k);
                let tilde = fwd_step.sample(tr.at(&tr.fwd, i, j, k));
                let v = hat + 0.5 * (q.at(i, j, k) - tilde);
                let (_, lo, hi) = q.sample_bounds(tr.at(&tr.back, i, j, k));
                s[j * q.n[0] + i] = if v >= lo && v <= hi { v } else { hat };
            }
        }
    });
}

/// MacCormack self-advection of the velocity's face arrays (each traced
/// from its own face positions), inside the faces of `cells`. `scratch`
/// holds each component's forward step.
pub fn advect_velocity(
    vel: &Velocity,
    cells: CellBox,
    dt: f32,
    h: f32,
    out: &mut Velocity,
    scratch: &mut Velocity,
) {
    for axis in 0..3 {
        let mut hi = cells.hi;
        hi[axis] += 1;
        let q = &vel.c[axis];
        let tr = Traces::at_offset(vel, CellBox::new(cells.lo, hi), q.offset, dt, h);
        advect_scalar(q, &tr, &mut out.c[axis], &mut scratch.c[axis]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_flow_translates_a_linear_ramp_exactly() {
        // A ramp in x moved by a uniform u: q(x - u dt), away from the edges.
        let n = [16, 8, 8];
        let mut vel = Velocity::new(n);
        vel.c[0].fill(2.0);
        let mut q = Array3::cells(n);
        for k in 0..8 {
            for j in 0..8 {
                for i in 0..16 {
                    let idx = q.idx(i, j, k);
                    q.data[idx] = i as f32 + 0.5;
                }
            }
        }
        let cells = CellBox::new([0; 3], n);
        let tr = Traces::new(&vel, cells, 0.25, 1.0);
        let (mut out, mut s) = (Array3::cells(n), Array3::cells(n));
        advect_scalar(&q, &tr, &mut out, &mut s);
        for i in 2..14 {
            assert!((out.at(i, 3, 3) - (i as f32 + 0.5 - 0.5)).abs() < 1e-5, "{i}: {}", out.at(i, 3, 3));
        }
    }

    #[test]
    fn maccormack_makes_no_new_extrema() {
        let n = [24, 24, 4];
        let mut vel = Velocity::new(n);
        vel.c[0].fill(1.7);
        vel.c[1].fill(-0.9);
        let mut q = Array3::cells(n);
        for k in 0..4 {
            for j in 8..14 {
                for i in 8..14 {
                    let idx = q.idx(i, j, k);
                    q.data[idx] = 1.0;
                }
            }
        }
        let cells = CellBox::new([0; 3], n);
        let (mut out, mut s) = (Array3::cells(n), Array3::cells(n));
        for _ in 0..10 {
            let tr = Traces::new(&vel, cells, 0.5, 1.0);
            advect_scalar(&q, &tr, &mut out, &mut s);
            std::mem::swap(&mut q, &mut out);
        }
        assert!(q.data.iter().all(|&x| (-1e-6..=1.0 + 1e-6).contains(&x)));
        // Mass is roughly kept (the square moved 8.5 x -4.5 cells, inside the grid).
        let mass: f32 = q.data.iter().sum();
        assert!((mass - 36.0 * 4.0).abs() < 0.1 * 36.0 * 4.0, "{mass}");
    }
}
