//! Nimbus's smoke and fire solver: small, deterministic simulations whose
//! per-frame caches (sparse VDB or Field3D, with `density`, `temperature`,
//! `fuel`, `flame` and a vector `vel`) are what the renderer's examples and
//! tests render, as a TD's Houdini caches would be.
//!
//! # The model
//!
//! An incompressible gas on a uniform MAC grid (velocities on cell faces,
//! scalars at cell centres), one step of length `dt = 1 / (fps substeps)`:
//!
//! 1. **Active box.** Only a box around the content is simulated: the cells
//!    holding smoke, heat or fuel and the emitters, grown by the distance
//!    the flow can carry anything in a step plus a margin, and aligned to
//!    16 cells (so multigrid halves it exactly). Outside it every field is
//!    zero and the air is open (pressure 0).
//! 2. **Advection** (`advect`): MacCormack with Selle's clamp, with a
//!    midpoint backtrace; the scalars share their traces.
//! 3. **Emission**: emitters set fuel, heat, smoke and velocity inside
//!    spheres, modulated by OSL's Perlin noise (`nimbus_lang`'s, bit for
//!    bit) so the source flickers.
//! 4. **Combustion** (`forces::react`): fuel above the ignition temperature
//!    burns at a first-order rate into heat, smoke and gas expansion (a
//!    divergence source, which makes explosions bloom); heat cools, smoke
//!    dissipates.
//! 5. **Forces**: buoyancy (up with heat, down with smoke), vorticity
//!    confinement, a noise disturbance where the gas is hot, a relaxation
//!    toward a wind.
//! 6. **Projection** (`pressure`): MGPCG to a relative residual of 1e-4;
//!    the floor is a wall, the other sides are open.
//!
//! # Determinism
//!
//! The same preset and settings give the same bits at any thread count:
//! every parallel loop writes each value from one task and reads only what
//! no task writes, reductions sum per-slice partials in slice order, and no
//! per-voxel value uses a libm transcendental (rates are rational, the
//! noise is pure arithmetic), so the caches are the same on any platform.
//! The file writers are deterministic, so the files are too (a test checks
//! both).

// In stage order: each module names only the ones above it.
pub mod grid;
pub mod advect;
pub mod pressure;
pub mod forces;
pub mod presets;
pub mod output;

use std::time::Instant;

use grid::{Array3, CellBox, Velocity, for_slices, max_slices};
use presets::{Emitter, Preset, Shape};
use pressure::{Poisson, SolveOptions, SolveStats};

/// Alignment of the active box (cells): four exact multigrid halvings.
pub const ALIGN: usize = 16;

/// Most cells a simulation takes (about 6 GiB of state).
pub const MAX_CELLS: usize = 64 << 20;
/// Memory a cell costs, roughly (see [`Sim::new`]).
const BYTES_PER_CELL: u64 = 92;

/// What one step did and cost.
#[derive(Clone, Debug, Default)]
pub struct StepStats {
    pub active: CellBox,
    pub solve: SolveStats,
    pub seconds_advect: f64,
    pub seconds_forces: f64,
    pub seconds_project: f64,
}

/// A running simulation.
pub struct Sim {
    pub preset: Preset,
    /// Cells per axis (multiples of [`ALIGN`]).
    pub n: [usize; 3],
    /// Cell size (m).
    pub h: f32,
    /// World position of the domain's min corner.
    pub origin: [f32; 3],
    pub vel: Velocity,
    pub density: Array3,
    pub temperature: Array3,
    pub fuel: Array3,
    pub flame: Array3,
    expansion: Array3,
    vel_tmp: Velocity,
    vel_scratch: Velocity,
    tmp: Array3,
    scratch: Array3,
    solver: Option<([usize; 3], bool, Poisson)>,
    /// Seconds simulated.
    pub time: f32,
    pub steps: u64,
    pub active: CellBox,
}

impl Sim {
    /// A simulation of `preset` with `res` cells across x (None: the
    /// preset's).
    pub fn new(preset: Preset, res: Option<usize>) -> Result<Sim, String> {
        let res = res.unwrap_or(preset.res);
        if !(16..=1024).contains(&res) {
            return Err(format!("the resolution must be 16..=1024 cells across x, got {res}"));
        }
        let size: [f32; 3] = [0, 1, 2].map(|a| preset.max[a] - preset.min[a]);
        let h = size[0] / res as f32;
        let n = [0, 1, 2].map(|a| (((size[a] / h).round() as usize).max(1)).div_ceil(ALIGN) * ALIGN);
        let cells: usize = n.iter().product();
        // About 23 arrays of 4 bytes a cell (scalars, three velocities and
        // their scratch copies, traces): checked before anything is
        // allocated, so a large --res fails with a reason, not an abort.
        let bytes = cells as u64 * BYTES_PER_CELL;
        if cells > MAX_CELLS {
            return Err(format!(
                "{} x {} x {} cells would need about {:.1} GiB; at most {} M cells are simulated",
                n[0],
                n[1],
                n[2],
                bytes as f64 / f64::from(1u32 << 30),
                MAX_CELLS >> 20
            ));
        }
        Ok(Sim {
            origin: preset.min,
            preset,
            n,
            h,
            vel: Velocity::new(n),
            vel_tmp: Velocity::new(n),
            vel_scratch: Velocity::new(n),
            density: Array3::cells(n),
            temperature: Array3::cells(n),
            fuel: Array3::cells(n),
            flame: Array3::cells(n),
            expansion: Array3::cells(n),
            tmp: Array3::cells(n),
            scratch: Array3::cells(n),
            solver: None,
            time: 0.0,
            steps: 0,
            active: CellBox::default(),
        })
    }

    /// Seconds per step.
    pub fn dt(&self) -> f32 {
        1.0 / (self.preset.fps * self.preset.substeps as f32)
    }

    /// World position of grid point `p` (grid units).
    pub fn world(&self, p: [f32; 3]) -> [f32; 3] {
        [0, 1, 2].map(|a| self.origin[a] + p[a] * self.h)
    }

    /// Runs the steps of one frame.
    pub fn frame(&mut self) -> Vec<StepStats> {
        (0..self.preset.substeps).map(|_| self.step()).collect()
    }

    /// One step (see the crate docs).
    pub fn step(&mut self) -> StepStats {
        let dt = self.dt();
        let t0 = Instant::now();
        self.active = self.active_box(dt);
        let b = self.active;
        // Advection by the current (divergence-free) velocity.
        let traces = advect::Traces::new(&self.vel, b, dt, self.h);
        for which in 0..3 {
            let q = match which {
                0 => &mut self.density,
                1 => &mut self.temperature,
                _ => &mut self.fuel,
            };
            advect::advect_scalar(q, &traces, &mut self.tmp, &mut self.scratch);
            std::mem::swap(q, &mut self.tmp);
        }
        drop(traces);
        advect::advect_velocity(&self.vel, b, dt, self.h, &mut self.vel_tmp, &mut self.vel_scratch);
        std::mem::swap(&mut self.vel, &mut self.vel_tmp);
        let t1 = Instant::now();
        // Sources, reactions and forces.
        let time = self.time;
        let emitters = self.preset.emitters.clone();
        for e in emitters.iter().filter(|e| time >= e.window[0] && time < e.window[1]) {
            self.emit(e, time);
        }
        let p = &self.preset;
        let scalars = forces::Burning {
            fuel: &mut self.fuel,
            temperature: &mut self.temperature,
            density: &mut self.density,
            flame: &mut self.flame,
            expansion: &mut self.expansion,
        };
        forces::react(&p.combustion, &p.decay, b, dt, scalars);
        forces::buoyancy(
            &mut self.vel,
            b,
            dt,
            p.buoyancy[0],
            p.buoyancy[1],
            &self.temperature,
            &self.density,
        );
        forces::vorticity_confinement(&mut self.vel, b, dt, self.h, p.vorticity);
        let place = forces::GridPlace { origin: self.origin, h: self.h };
        forces::disturbance(&mut self.vel, b, dt, &self.temperature, place, time, p.turbulence);
        forces::wind(&mut self.vel, b, dt, p.wind, p.wind_rate);
        let t2 = Instant::now();
        let floor = b.lo[1] == 0;
        let size = b.size();
        if !matches!(&self.solver, Some((s, f, _)) if *s == size && *f == floor) {
            self.solver = Some((size, floor, Poisson::new(size, floor)));
        }
        let solve = match &mut self.solver {
            Some((_, _, solver)) => pressure::project(
                &mut self.vel,
                b,
                self.h,
                Some(&self.expansion),
                solver,
                &SolveOptions::default(),
            ),
            None => SolveStats::default(),
        };
        let t3 = Instant::now();
        self.time = (self.steps + 1) as f32 * dt;
        self.steps += 1;
        StepStats {
            active: b,
            solve,
            seconds_advect: (t1 - t0).as_secs_f64(),
            seconds_forces: (t2 - t1).as_secs_f64(),
            seconds_project: (t3 - t2).as_secs_f64(),
        }
    }

    /// The box to simulate this step: the content's and the active
    /// emitters' cells, grown by the step's largest displacement plus a
    /// margin, aligned to [`ALIGN`].
    fn active_box(&self, dt: f32) -> CellBox {
        let n = self.n;
        let (d, t, f) = (&self.density, &self.temperature, &self.fuel);
        let sl = n[0] * n[1];
        let per: Vec<Option<CellBox>> = {
            use rayon::prelude::*;
            (0..n[2])
                .into_par_iter()
                .map(|k| {
                    let mut bx: Option<CellBox> = None;
                    for j in 0..n[1] {
                        for i in 0..n[0] {
                            let x = k * sl + j * n[0] + i;
                            if d.data[x] > 1e-4 || t.data[x] > 1e-3 || f.data[x] > 1e-4 {
                                let c = CellBox::new([i, j, k], [i + 1, j + 1, k + 1]);
                                bx = Some(bx.map_or(c, |b| b.union(&c)));
                            }
                        }
                    }
                    bx
                })
                .collect()
        };
        let mut content = per.into_iter().flatten().fold(CellBox::default(), |a, b| a.union(&b));
        for e in self.preset.emitters.iter().filter(|e| self.time < e.window[1]) {
            content = content.union(&self.shape_cells(&e.shape));
        }
        if content.is_empty() {
            return content;
        }
        // How far anything can move this step, in cells.
        let b = self.active;
        let vmax = if b.is_empty() {
            0.0
        } else {
            (0..3)
                .map(|a| {
                    let arr = &self.vel.c[a];
                    max_slices(b.lo[2], b.hi[2] + usize::from(a == 2), |k| {
                        arr.data[k * arr.slice_len()..(k + 1) * arr.slice_len()]
                            .iter()
                            .fold(0.0f64, |m, v| m.max(f64::from(v.abs())))
                    })
                })
                .fold(0.0f64, f64::max)
        };
        let reach = (vmax * f64::from(dt) / f64::from(self.h)).ceil() as usize;
        content.grown_aligned(reach + 6, ALIGN, n)
    }

    /// The cells a shape's bounding box covers.
    fn shape_cells(&self, s: &Shape) -> CellBox {
        match *s {
            Shape::Sphere { center, radius } => {
                let lo = [0, 1, 2].map(|a| {
                    (((center[a] - radius - self.origin[a]) / self.h).floor().max(0.0) as usize)
                        .min(self.n[a])
                });
                let hi = [0, 1, 2].map(|a| {
                    (((center[a] + radius - self.origin[a]) / self.h).ceil().max(0.0) as usize).min(self.n[a])
                });
                CellBox::new(lo, hi)
            }
        }
    }

    /// How strongly `e` emits at world point `w` at `time`: a soft sphere
    /// edge times the noise modulation, in [0, 1].
    fn emit_weight(e: &Emitter, w: [f32; 3], time: f32) -> f32 {
        let Shape::Sphere { center, radius } = e.shape;
        let d = [0, 1, 2].map(|a| w[a] - center[a]);
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() / radius;
        if r >= 1.0 {
            return 0.0;
        }
        // Smooth edge over the outer 30%.
        let x = ((1.0 - r) / 0.3).min(1.0);
        let edge = x * x * (3.0 - 2.0 * x);
        let q = w.map(|v| v * e.noise_frequency);
        let noise = 0.5 + 0.5 * nimbus_lang::library::noise::perlin4(q, time * e.noise_speed);
        let m = 1.0 - e.noise_amount + e.noise_amount * (noise * 1.6 - 0.3).clamp(0.0, 1.0);
        edge * m
    }

    fn emit(&mut self, e: &Emitter, time: f32) {
        let b = self.shape_cells(&e.shape);
        if b.is_empty() {
            return;
        }
        let (origin, h) = (self.origin, self.h);
        let world = move |p: [f32; 3]| [0, 1, 2].map(|a| origin[a] + p[a] * h);
        // The scalars share one weight per cell (one noise evaluation).
        {
            use rayon::prelude::*;
            let (nx, sl) = (self.n[0], self.n[0] * self.n[1]);
            let range = b.lo[2] * sl..b.hi[2] * sl;
            let values = [e.fuel, e.temperature, e.density];
            self.fuel.data[range.clone()]
                .par_chunks_mut(sl)
                .zip(self.temperature.data[range.clone()].par_chunks_mut(sl))
                .zip(self.density.data[range].par_chunks_mut(sl))
                .enumerate()
                .for_each(|(dk, ((f, t), d))| {
                    let k = b.lo[2] + dk;
                    for j in b.lo[1]..b.hi[1] {
                        for i in b.lo[0]..b.hi[0] {
                            let c = [i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5];
                            let wgt = Sim::emit_weight(e, world(c), time);
                            for (arr, &value) in [&mut *f, &mut *t, &mut *d].into_iter().zip(&values) {
                                if value > 0.0 {
                                    let x = &mut arr[j * nx + i];
                                    *x = x.max(wgt * value);
                                }
                            }
                        }
                    }
                });
        }
        let Shape::Sphere { center, .. } = e.shape;
        for axis in 0..3 {
            let arr = &mut self.vel.c[axis];
            let nx = arr.n[0];
            let off = arr.offset;
            let mut hi = b.hi;
            hi[axis] = (hi[axis] + 1).min(arr.n[axis]);
            for_slices(arr, b.lo[2], hi[2], |k, s| {
                for j in b.lo[1]..hi[1] {
                    for i in b.lo[0]..hi[0] {
                        let w = world([i as f32 + off[0], j as f32 + off[1], k as f32 + off[2]]);
                        let wgt = Sim::emit_weight(e, w, time);
                        if wgt <= 0.0 {
                            continue;
                        }
                        let d = [0, 1, 2].map(|a| w[a] - center[a]);
                        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-6);
                        let target = e.velocity[axis] + e.radial_speed * d[axis] / len;
                        let x = &mut s[j * nx + i];
                        *x += (target - *x) * wgt;
                    }
                }
            });
        }
    }
}
