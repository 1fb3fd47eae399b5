//! Pressure projection: makes the velocity divergence-free (or equal to a
//! combustion expansion source) by solving a Poisson equation with
//! multigrid-preconditioned conjugate gradients (MGPCG, McAdams, Sifakis and
//! Teran 2010).
//!
//! Discretisation (Bridson's): on the active box, every cell is fluid (a gas
//! fills the domain). Unknown `phi = dt p / rho` per cell; the new velocity is
//! `u - grad phi`, and `div(u - grad phi) = s` becomes `A phi = b` with
//! `(A phi)_c = sum over non-solid neighbours n of (phi_c - phi_n)` (a
//! neighbour outside the box is open air, `phi = 0`; the domain floor is a
//! solid wall, no term) and
//! `b_c = -h (sum of the face velocity differences) + h^2 s_c`. `A` is symmetric positive definite (every cell reaches an
//! open face).
//!
//! Preconditioner: one multigrid V-cycle from a zero guess. Levels halve the
//! box (its sides are multiples of 16, so four halvings are exact); each
//! level rediscretises the same stencil, restriction sums the 8 children and
//! halves (residuals are in h^2 units), prolongation is piecewise constant
//! (`R = P^T / 2`), smoothing is red-black Gauss-Seidel, forward before the
//! coarse correction and reversed after, and the coarsest level runs a
//! palindromic sequence of sweeps. So the V-cycle is a fixed symmetric
//! positive operator, as CG needs.
//!
//! Determinism: red-black sweeps update one colour from the other (disjoint
//! writes), and dot products add per-slice partials in slice order.

use crate::grid::{Array3, CellBox, SharedMut, Velocity, for_slices, max_slices, sum_slices};

/// How the solve went.
#[derive(Copy, Clone, Debug, Default)]
pub struct SolveStats {
    pub iterations: u32,
    /// max |r| / max |b| at the end.
    pub relative_residual: f64,
}

/// Solver controls.
#[derive(Copy, Clone, Debug)]
pub struct SolveOptions {
    /// Stop when max |r| <= tolerance * max |b|.
    pub tolerance: f64,
    pub max_iterations: u32,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions { tolerance: 1e-4, max_iterations: 60 }
    }
}

/// One level of the hierarchy: the box's cells at this level.
struct Level {
    n: [usize; 3],
    /// The floor (the box's y = 0 face) is a solid wall.
    floor: bool,
    x: Vec<f32>,
    b: Vec<f32>,
    r: Vec<f32>,
}

impl Level {
    fn new(n: [usize; 3], floor: bool) -> Level {
        let len = n[0] * n[1] * n[2];
        Level { n, floor, x: vec![0.0; len], b: vec![0.0; len], r: vec![0.0; len] }
    }

    fn slice(&self) -> usize {
        self.n[0] * self.n[1]
    }
}

/// `sum of in-box neighbours of (i, j, k)` read through `get`.
#[inline]
fn neighbours(n: [usize; 3], i: usize, j: usize, k: usize, get: impl Fn(usize) -> f32) -> f32 {
    let c = i + n[0] * (j + n[1] * k);
    let (sy, sz) = (n[0], n[0] * n[1]);
    let mut s = 0.0;
    if i > 0 {
        s += get(c - 1);
    }
    if i + 1 < n[0] {
        s += get(c + 1);
    }
    if j > 0 {
        s += get(c - sy);
    }
    if j + 1 < n[1] {
        s += get(c + sy);
    }
    if k > 0 {
        s += get(c - sz);
    }
    if k + 1 < n[2] {
        s += get(c + sz);
    }
    s
}

/// `y = A x` on a level's grid.
fn apply(n: [usize; 3], floor: bool, x: &[f32], y: &mut [f32]) {
    use rayon::prelude::*;
    let sl = n[0] * n[1];
    y.par_chunks_mut(sl).enumerate().for_each(|(k, ys)| {
        for j in 0..n[1] {
            let d = if floor && j == 0 { 5.0 } else { 6.0 };
            for i in 0..n[0] {
                let c = i + n[0] * (j + n[1] * k);
                ys[j * n[0] + i] = d * x[c] - neighbours(n, i, j, k, |m| x[m]);
            }
        }
    });
}

/// One red-black half sweep of colour `colour` on `lv` (x from b).
fn gs_colour(lv: &mut Level, colour: usize) {
    use rayon::prelude::*;
    let n = lv.n;
    let floor = lv.floor;
    let b = &lv.b;
    // SAFETY: a task of slice k writes only cells of `colour` in slice k and
    // reads only cells of the other colour (every neighbour of a cell has
    // the other colour), which no task writes in this half sweep.
    let x = unsafe { SharedMut::new(&mut lv.x) };
    (0..n[2]).into_par_iter().for_each(|k| {
        for j in 0..n[1] {
            let d = if floor && j == 0 { 5.0 } else { 6.0 };
            let i0 = (colour + j + k) % 2;
            for i in (i0..n[0]).step_by(2) {
                let c = i + n[0] * (j + n[1] * k);
                let v = (b[c] + neighbours(n, i, j, k, |m| x.get(m))) / d;
                x.set(c, v);
            }
        }
    });
}

/// The MGPCG solver for one active box.
pub struct Poisson {
    levels: Vec<Level>,
    /// Sweeps (red + black) before and after the coarse correction.
    smooth: usize,
    coarse_sweeps: usize,
}

impl Poisson {
    /// A hierarchy for a box of `n` cells (multiples of 2^k halve k times);
    /// `floor` makes the y = 0 face a wall.
    pub fn new(n: [usize; 3], floor: bool) -> Poisson {
        let mut levels = vec![Level::new(n, floor)];
        loop {
            let m = levels.last().map(|l| l.n).unwrap_or(n);
            if m.iter().any(|&v| v % 2 != 0 || v < 8) {
                break;
            }
            levels.push(Level::new(m.map(|v| v / 2), floor));
        }
        Poisson { levels, smooth: 2, coarse_sweeps: 24 }
    }

    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// z = M r: one V-cycle from zero with `r` as the right-hand side.
    fn precondition(&mut self, r: &[f32], z: &mut [f32]) {
        self.levels[0].b.copy_from_slice(r);
        self.vcycle(0);
        z.copy_from_slice(&self.levels[0].x);
    }

    fn vcycle(&mut self, l: usize) {
        let last = self.levels.len() - 1;
        self.levels[l].x.iter_mut().for_each(|v| *v = 0.0);
        if l == last {
            // Palindromic: (red, black)^m then (black, red)^m, symmetric.
            let m = self.coarse_sweeps;
            for _ in 0..m {
                gs_colour(&mut self.levels[l], 0);
                gs_colour(&mut self.levels[l], 1);
            }
            for _ in 0..m {
                gs_colour(&mut self.levels[l], 1);
                gs_colour(&mut self.levels[l], 0);
            }
            return;
        }
        for _ in 0..self.smooth {
            gs_colour(&mut self.levels[l], 0);
            gs_colour(&mut self.levels[l], 1);
        }
        // r = b - A x, restricted to the next level's b.
        {
            let lv = &mut self.levels[l];
            let mut ax = std::mem::take(&mut lv.r);
            apply(lv.n, lv.floor, &lv.x, &mut ax);
            for (a, b) in ax.iter_mut().zip(&lv.b) {
                *a = b - *a;
            }
            lv.r = ax;
        }
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&fine[l], &mut coarse[0]);
            restrict(f.n, &f.r, c.n, &mut c.b);
        }
        self.vcycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&mut fine[l], &coarse[0]);
            prolong_add(c.n, &c.x, f.n, &mut f.x);
        }
        for _ in 0..self.smooth {
            gs_colour(&mut self.levels[l], 1);
            gs_colour(&mut self.levels[l], 0);
        }
    }

    /// Solves `A x = b` (both box-local, `n` cells) by PCG; `x` starts at 0.
    pub fn solve(&mut self, b: &[f32], x: &mut [f32], opts: &SolveOptions) -> SolveStats {
        let n = self.levels[0].n;
        let floor = self.levels[0].floor;
        let sl = self.levels[0].slice();
        let nk = n[2];
        let dot = |a: &[f32], c: &[f32]| {
            sum_slices(0, nk, |k| {
                let (s, e) = (k * sl, (k + 1) * sl);
                a[s..e].iter().zip(&c[s..e]).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum()
            })
        };
        let maxabs = |a: &[f32]| {
            max_slices(0, nk, |k| {
                a[k * sl..(k + 1) * sl].iter().fold(0.0f64, |m, v| m.max(f64::from(v.abs())))
            })
        };
        x.iter_mut().for_each(|v| *v = 0.0);
        let bmax = maxabs(b);
        if bmax == 0.0 {
            return SolveStats::default();
        }
        let mut r = b.to_vec();
        let mut z = vec![0.0f32; r.len()];
        let mut q = vec![0.0f32; r.len()];
        self.precondition(&r, &mut z);
        let mut p = z.clone();
        let mut rz = dot(&r, &z);
        let mut stats = SolveStats { iterations: 0, relative_residual: 1.0 };
        for it in 1..=opts.max_iterations {
            apply(n, floor, &p, &mut q);
            let pq = dot(&p, &q);
            // NaN or a breakdown (A is positive definite, so only rounding).
            if pq.is_nan() || pq <= 0.0 {
                break;
            }
            let alpha = (rz / pq) as f32;
            for ((xv, pv), (rv, qv)) in x.iter_mut().zip(&p).zip(r.iter_mut().zip(&q)) {
                *xv += alpha * pv;
                *rv -= alpha * qv;
            }
            stats = SolveStats { iterations: it, relative_residual: maxabs(&r) / bmax };
            if stats.relative_residual <= opts.tolerance {
                break;
            }
            self.precondition(&r, &mut z);
            let rz_new = dot(&r, &z);
            let beta = (rz_new / rz) as f32;
            rz = rz_new;
            for (pv, zv) in p.iter_mut().zip(&z) {
                *pv = zv + beta * *pv;
            }
        }
        stats
    }
}

/// Coarse `b` = half the sum of each coarse cell's 8 fine residuals.
fn restrict(nf: [usize; 3], rf: &[f32], nc: [usize; 3], bc: &mut [f32]) {
    use rayon::prelude::*;
    bc.par_chunks_mut(nc[0] * nc[1]).enumerate().for_each(|(k, s)| {
        for j in 0..nc[1] {
            for i in 0..nc[0] {
                let mut sum = 0.0;
                for dk in 0..2 {
                    for dj in 0..2 {
                        for di in 0..2 {
                            sum += rf[(2 * i + di) + nf[0] * ((2 * j + dj) + nf[1] * (2 * k + dk))];
                        }
                    }
                }
                s[j * nc[0] + i] = 0.5 * sum;
            }
        }
    });
}

/// Fine `x += ` the coarse correction of each cell's parent.
fn prolong_add(nc: [usize; 3], xc: &[f32], nf: [usize; 3], xf: &mut [f32]) {
    use rayon::prelude::*;
    xf.par_chunks_mut(nf[0] * nf[1]).enumerate().for_each(|(k, s)| {
        for j in 0..nf[1] {
            for i in 0..nf[0] {
                s[j * nf[0] + i] += xc[(i / 2) + nc[0] * ((j / 2) + nc[1] * (k / 2))];
            }
        }
    });
}

/// Projects `vel` on the active box `cells` (sides multiples of 16) so that
/// its divergence equals `source` (1/s, a cell array; `None` for zero),
/// with cells of size `h`. The domain floor (y = 0) is a wall when the box
/// touches it. `phi` receives the box's solution (for diagnostics).
pub fn project(
    vel: &mut Velocity,
    cells: CellBox,
    h: f32,
    source: Option<&Array3>,
    solver: &mut Poisson,
    opts: &SolveOptions,
) -> SolveStats {
    let n = cells.size();
    let lo = cells.lo;
    let sl = n[0] * n[1];
    // The floor is a wall: no flux through it (an emitter may have set
    // some), before the divergence is taken.
    if lo[1] == 0 {
        let v = &mut vel.c[1];
        for_slices(v, lo[2], cells.hi[2], |_, s| s[lo[0]..cells.hi[0]].iter_mut().for_each(|x| *x = 0.0));
    }
    let mut b = vec![0.0f32; cells.cells()];
    {
        use rayon::prelude::*;
        let v = &*vel;
        b.par_chunks_mut(sl).enumerate().for_each(|(dk, s)| {
            let k = lo[2] + dk;
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let (gi, gj) = (lo[0] + i, lo[1] + j);
                    let div = v.outflow(gi, gj, k);
                    let src = source.map_or(0.0, |a| a.at(gi, gj, k));
                    s[j * n[0] + i] = -h * div + h * h * src;
                }
            }
        });
    }
    let mut phi = vec![0.0f32; b.len()];
    let stats = solver.solve(&b, &mut phi, opts);
    // u -= grad phi on every face of the box that is not a wall; phi is 0
    // outside the box.
    let floor = lo[1] == 0;
    let at = |i: isize, j: isize, k: isize| -> f32 {
        if i < 0 || j < 0 || k < 0 || i >= n[0] as isize || j >= n[1] as isize || k >= n[2] as isize {
            0.0
        } else {
            phi[i as usize + n[0] * (j as usize + n[1] * k as usize)]
        }
    };
    for axis in 0..3 {
        let mut hi = cells.hi;
        hi[axis] += 1;
        let arr = &mut vel.c[axis];
        let nx = arr.n[0];
        for_slices(arr, lo[2], hi[2], |k, s| {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    let l = [(i - lo[0]) as isize, (j - lo[1]) as isize, (k - lo[2]) as isize];
                    if axis == 1 && floor && j == 0 {
                        s[j * nx + i] = 0.0;
                        continue;
                    }
                    let mut m = l;
                    m[axis] -= 1;
                    s[j * nx + i] -= (at(l[0], l[1], l[2]) - at(m[0], m[1], m[2])) / h;
                }
            }
        });
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    fn divergence_max(vel: &Velocity, cells: CellBox) -> f32 {
        let mut m = 0.0f32;
        for k in cells.lo[2]..cells.hi[2] {
            for j in cells.lo[1]..cells.hi[1] {
                for i in cells.lo[0]..cells.hi[0] {
                    let d = vel.outflow(i, j, k);
                    m = m.max(d.abs());
                }
            }
        }
        m
    }

    #[test]
    fn projection_removes_divergence_in_few_iterations() {
        let n = [32, 48, 32];
        let cells = CellBox::new([0; 3], n);
        let mut vel = Velocity::new(n);
        // A divergent blob: an upward jet and a sideways kick.
        for k in 10..20 {
            for j in 5..15 {
                for i in 12..20 {
                    let v = vel.c[1].idx(i, j, k);
                    vel.c[1].data[v] = 3.0;
                    let u = vel.c[0].idx(i, j, k);
                    vel.c[0].data[u] = 1.0 + (j as f32) * 0.1;
                }
            }
        }
        let before = divergence_max(&vel, cells);
        let mut solver = Poisson::new(n, true);
        assert!(solver.levels() >= 3);
        let opts = SolveOptions { tolerance: 1e-5, max_iterations: 100 };
        let st = project(&mut vel, cells, 0.1, None, &mut solver, &opts);
        let after = divergence_max(&vel, cells);
        assert!(st.relative_residual <= 1e-5, "{st:?}");
        // MGPCG: a small count, independent of the grid's size.
        assert!(st.iterations <= 20, "{st:?}");
        assert!(after < 1e-4 * before, "{before} -> {after}");
        // The floor stays a wall.
        assert!((0..32).all(|i| vel.c[1].at(i, 0, 15) == 0.0));
    }

    #[test]
    fn preconditioner_is_symmetric() {
        // <M a, b> == <a, M b> for the V-cycle, as CG requires.
        let n = [16, 16, 16];
        let mut s = Poisson::new(n, true);
        let len = 16 * 16 * 16;
        let a: Vec<f32> = (0..len).map(|i| ((i * 7919) % 97) as f32 / 97.0 - 0.5).collect();
        let b: Vec<f32> = (0..len).map(|i| ((i * 104_729) % 89) as f32 / 89.0 - 0.5).collect();
        let (mut ma, mut mb) = (vec![0.0; len], vec![0.0; len]);
        s.precondition(&a, &mut ma);
        s.precondition(&b, &mut mb);
        let d1: f64 = ma.iter().zip(&b).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum();
        let d2: f64 = a.iter().zip(&mb).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum();
        assert!((d1 - d2).abs() <= 1e-4 * d1.abs().max(d2.abs()), "{d1} vs {d2}");
    }
}
