//! Forces and reactions of one step: combustion (fuel burns to heat, smoke
//! and expansion), cooling and dissipation, buoyancy, vorticity confinement
//! and a wind drag.
//!
//! Rates are applied in rational form (`x / (1 + r dt)` rather than
//! `x exp(-r dt)`): no libm transcendental on the per-voxel path, so the
//! caches are the same bits on any platform.

use crate::grid::{Array3, CellBox, Velocity, for_slices};

/// The combustion model's constants.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Combustion {
    /// Fuel burns only where the temperature is at least this.
    pub ignition: f32,
    /// Fraction of the fuel burned per second (first order).
    pub burn_rate: f32,
    /// Temperature added per unit of fuel burned.
    pub heat: f32,
    /// Smoke (density) added per unit of fuel burned.
    pub soot: f32,
    /// Divergence (1/s) per unit of fuel burned per second: the gas expands.
    pub expansion: f32,
}

/// Decay rates (1/s).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Decay {
    pub cooling: f32,
    pub dissipation: f32,
    pub fuel: f32,
}

/// The cell-centred scalars combustion reads and writes, borrowed
/// together for [`react`].
pub struct Burning<'a> {
    pub fuel: &'a mut Array3,
    pub temperature: &'a mut Array3,
    pub density: &'a mut Array3,
    pub flame: &'a mut Array3,
    pub expansion: &'a mut Array3,
}

/// Burns fuel in `cells`: updates `fuel`, `temperature`, `density`, writes
/// `flame` (the burn intensity, the burned fraction of the step over
/// `burn_rate dt`, in [0, 1]) and `expansion` (divergence source, 1/s);
/// then cools, dissipates and clamps each scalar to be non-negative.
pub fn react(c: &Combustion, d: &Decay, cells: CellBox, dt: f32, scalars: Burning) {
    let Burning { fuel, temperature, density, flame, expansion } = scalars;
    let frac = (c.burn_rate * dt).min(1.0);
    let cool = 1.0 / (1.0 + d.cooling * dt);
    let diss = 1.0 / (1.0 + d.dissipation * dt);
    let fdec = 1.0 / (1.0 + d.fuel * dt);
    let n0 = fuel.n[0];
    // The arrays are updated per element; one pass over each slice.
    let (f, t, r, fl, ex) =
        (&mut fuel.data, &mut temperature.data, &mut density.data, &mut flame.data, &mut expansion.data);
    let sl = fuel.n[0] * fuel.n[1];
    use rayon::prelude::*;
    let range = cells.lo[2] * sl..cells.hi[2] * sl;
    f[range.clone()]
        .par_chunks_mut(sl)
        .zip(t[range.clone()].par_chunks_mut(sl))
        .zip(r[range.clone()].par_chunks_mut(sl))
        .zip(fl[range.clone()].par_chunks_mut(sl))
        .zip(ex[range].par_chunks_mut(sl))
        .for_each(|((((f, t), r), fl), ex)| {
            for j in cells.lo[1]..cells.hi[1] {
                for i in cells.lo[0]..cells.hi[0] {
                    let x = j * n0 + i;
                    let mut burned = 0.0;
                    if f[x] > 0.0 && t[x] >= c.ignition {
                        burned = f[x] * frac;
                        f[x] -= burned;
                    }
                    t[x] = ((t[x] + c.heat * burned) * cool).max(0.0);
                    r[x] = ((r[x] + c.soot * burned) * diss).max(0.0);
                    f[x] = (f[x] * fdec).max(0.0);
                    fl[x] = if frac > 0.0 { (burned / frac).min(1.0) } else { 0.0 };
                    ex[x] = if dt > 0.0 { c.expansion * burned / dt } else { 0.0 };
                }
            }
        });
}

/// Buoyancy on the vertical faces of `cells`: `dv = dt (alpha T - beta rho)`
/// with T and rho averaged over the face's two cells (the floor face stays
/// a wall).
pub fn buoyancy(
    vel: &mut Velocity,
    cells: CellBox,
    dt: f32,
    alpha: f32,
    beta: f32,
    t: &Array3,
    rho: &Array3,
) {
    let (lo, hi) = (cells.lo, cells.hi);
    let v = &mut vel.c[1];
    let nx = v.n[0];
    for_slices(v, lo[2], hi[2], |k, s| {
        for j in lo[1].max(1)..hi[1] {
            for i in lo[0]..hi[0] {
                let tt = 0.5 * (t.at(i, j - 1, k) + t.at(i, j, k));
                let rr = 0.5 * (rho.at(i, j - 1, k) + rho.at(i, j, k));
                s[j * nx + i] += dt * (alpha * tt - beta * rr);
            }
        }
    });
}

/// Relaxes the velocity toward `wind` at `rate` (1/s) on the faces of
/// `cells`: `u += (wind - u) (1 - 1 / (1 + rate dt))`.
pub fn wind(vel: &mut Velocity, cells: CellBox, dt: f32, wind: [f32; 3], rate: f32) {
    if rate <= 0.0 {
        return;
    }
    let k_relax = 1.0 - 1.0 / (1.0 + rate * dt);
    for (axis, w) in wind.iter().enumerate() {
        let (lo, hi) = (cells.lo, cells.hi);
        let a = &mut vel.c[axis];
        let nx = a.n[0];
        for_slices(a, lo[2], hi[2], |_, s| {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    let x = &mut s[j * nx + i];
                    *x += (w - *x) * k_relax;
                }
            }
        });
    }
}

/// Vorticity confinement (Fedkiw, Stam and Jensen 2001):
/// `f = epsilon h (N x omega)`, `N = grad|omega| / |grad|omega||`, with
/// omega the curl of the cell-centred velocity; added to the faces of
/// `cells` as `dt` times the mean of the two cells' forces. `h` in world
/// units; `epsilon` is dimensionless.
pub fn vorticity_confinement(vel: &mut Velocity, cells: CellBox, dt: f32, h: f32, epsilon: f32) {
    if epsilon <= 0.0 || cells.is_empty() {
        return;
    }
    let s = cells.size();
    let lo = cells.lo;
    // Box-local arrays with a one-cell border (clamped reads at the edges).
    let local = |i: usize, j: usize, k: usize| (i - lo[0]) + s[0] * ((j - lo[1]) + s[1] * (k - lo[2]));
    let len = cells.cells();
    let mut uc = vec![[0.0f32; 3]; len];
    {
        use rayon::prelude::*;
        let v = &*vel;
        uc.par_chunks_mut(s[0] * s[1]).enumerate().for_each(|(dk, sl)| {
            for j in 0..s[1] {
                for i in 0..s[0] {
                    sl[j * s[0] + i] = v.at_cell(lo[0] + i, lo[1] + j, lo[2] + dk);
                }
            }
        });
    }
    let clampi = |x: isize, a: usize| -> usize { x.clamp(lo[a] as isize, cells.hi[a] as isize - 1) as usize };
    // Central differences (one-sided at the box's edges), per world unit.
    let grad = |field: &dyn Fn(usize) -> [f32; 3], i: usize, j: usize, k: usize, axis: usize| -> [f32; 3] {
        let mut p = [i as isize, j as isize, k as isize];
        let mut m = p;
        p[axis] += 1;
        m[axis] -= 1;
        let (pi, mi) = (
            [clampi(p[0], 0), clampi(p[1], 1), clampi(p[2], 2)],
            [clampi(m[0], 0), clampi(m[1], 1), clampi(m[2], 2)],
        );
        let span = (pi[axis] - mi[axis]).max(1) as f32 * h;
        let a = field(local(pi[0], pi[1], pi[2]));
        let b = field(local(mi[0], mi[1], mi[2]));
        [0, 1, 2].map(|c| (a[c] - b[c]) / span)
    };
    let mut omega = vec![[0.0f32; 3]; len];
    {
        use rayon::prelude::*;
        let ucr = &uc;
        let get = |x: usize| ucr[x];
        omega.par_chunks_mut(s[0] * s[1]).enumerate().for_each(|(dk, sl)| {
            let k = lo[2] + dk;
            for j in lo[1]..cells.hi[1] {
                for i in lo[0]..cells.hi[0] {
                    let dx = grad(&get, i, j, k, 0);
                    let dy = grad(&get, i, j, k, 1);
                    let dz = grad(&get, i, j, k, 2);
                    sl[(j - lo[1]) * s[0] + (i - lo[0])] = [dy[2] - dz[1], dz[0] - dx[2], dx[1] - dy[0]];
                }
            }
        });
    }
    let mag: Vec<[f32; 3]> =
        omega.iter().map(|w| [(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt(), 0.0, 0.0]).collect();
    let mut force = vec![[0.0f32; 3]; len];
    {
        use rayon::prelude::*;
        let (mg, om) = (&mag, &omega);
        let get = |x: usize| mg[x];
        force.par_chunks_mut(s[0] * s[1]).enumerate().for_each(|(dk, sl)| {
            let k = lo[2] + dk;
            for j in lo[1]..cells.hi[1] {
                for i in lo[0]..cells.hi[0] {
                    let g = [grad(&get, i, j, k, 0)[0], grad(&get, i, j, k, 1)[0], grad(&get, i, j, k, 2)[0]];
                    let gl = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                    if gl <= 1e-12 {
                        continue;
                    }
                    let nn = g.map(|x| x / gl);
                    let w = om[local(i, j, k)];
                    let f = [
                        nn[1] * w[2] - nn[2] * w[1],
                        nn[2] * w[0] - nn[0] * w[2],
                        nn[0] * w[1] - nn[1] * w[0],
                    ];
                    sl[(j - lo[1]) * s[0] + (i - lo[0])] = f.map(|x| epsilon * h * x);
                }
            }
        });
    }
    for axis in 0..3 {
        let a = &mut vel.c[axis];
        let nx = a.n[0];
        let fr = &force;
        for_slices(a, lo[2], cells.hi[2], |k, sl| {
            for j in lo[1]..cells.hi[1] {
                for i in lo[0]..cells.hi[0] {
                    let c = [i, j, k];
                    // Face `c` on axis `axis` lies between cells c - e and c.
                    if c[axis] == lo[axis] {
                        continue;
                    }
                    let mut m = c;
                    m[axis] -= 1;
                    let f = 0.5 * (fr[local(c[0], c[1], c[2])][axis] + fr[local(m[0], m[1], m[2])][axis]);
                    sl[j * nx + i] += dt * f;
                }
            }
        });
    }
}

/// A turbulent force where the gas is hot (Houdini's "disturbance"): OSL's
/// vector Perlin noise `amplitude vnoise(p frequency, t speed)` (m/s^2,
/// signed) times `min(T, 1)`, so flames lick and break up while cool air
/// stays calm. Evaluated at cell centres and added to each cell's low
/// faces (half a cell off, immaterial for a noise force); cells below
/// T = 0.02 cost nothing.
pub fn disturbance(
    vel: &mut Velocity,
    cells: CellBox,
    dt: f32,
    temperature: &Array3,
    place: GridPlace,
    time: f32,
    t: Turbulence,
) {
    let GridPlace { origin, h } = place;
    if t.amplitude <= 0.0 {
        return;
    }
    for axis in 0..3 {
        let a = &mut vel.c[axis];
        let nx = a.n[0];
        for_slices(a, cells.lo[2], cells.hi[2], |k, s| {
            for j in cells.lo[1]..cells.hi[1] {
                for i in cells.lo[0]..cells.hi[0] {
                    let temp = temperature.at(i, j, k);
                    if temp < 0.02 || (axis == 1 && j == 0) {
                        continue;
                    }
                    let w = [i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5];
                    let p = [0, 1, 2].map(|c| (origin[c] + w[c] * h) * t.frequency);
                    // One noise channel per axis: decorrelated offsets.
                    let q = [p[0] + 31.7 * axis as f32, p[1] - 17.3 * axis as f32, p[2] + 5.1 * axis as f32];
                    let n = nimbus_lang::library::noise::perlin4(q, time * t.speed);
                    s[j * nx + i] += dt * t.amplitude * temp.min(1.0) * n;
                }
            }
        });
    }
}

/// Where the grid sits in the world: cell `(i, j, k)` spans
/// `origin + [i, i + 1] h` (and likewise in y and z).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GridPlace {
    pub origin: [f32; 3],
    /// The cell size.
    pub h: f32,
}

/// [`disturbance`]'s controls.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Turbulence {
    /// m/s^2 at T = 1.
    pub amplitude: f32,
    /// 1/m.
    pub frequency: f32,
    /// 1/s.
    pub speed: f32,
}
