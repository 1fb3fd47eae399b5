//! Shaded heterogeneous volumes: a region (a box or a sphere, or the bounds
//! of its fields) + a compiled shader + bindings (docs/architecture.md, "Shader groups and binding").
//!
//! A [`ShadedVolume`] is built from *an `ir::Module` + instance values +
//! the available fields* ([`ShadedVolume::new`]): a single shader today, a
//! linked shader group (`nimbus_lang::group::link`, whose params are the
//! bound fields) tomorrow; the volume does not care which. Building it
//! JIT-compiles the module, prepares the parameter block once
//! ([`bind`]), loads only the fields that bind to a parameter, and builds
//! the majorants ([`majorant`]).
//!
//! # Evaluation
//!
//! [`ShadedVolume::coefficients`] at a point: outside the volume's bounds
//! nothing (no shader call). Inside, the prepared block is copied into a
//! per-thread buffer, each bound field is sampled at `P` (world space, its
//! mapping at the ray's time) and written at its parameter's offset, and the
//! shader runs with `ShaderGlobals { P, I = ray direction, time }` plus the
//! calling ray's type and differentials ([`ray`]: the integrator sets them);
//! with velocity blur ([`velocity`]) the fields are sampled at the point
//! displaced back along the velocity instead (`P` stays). Its
//! `Ci` becomes [`MediumCoefficients`]: `absorption()` weight -> sigma_a,
//! each phase lobe -> (sigma_s, phase function: `Phase::from_closure`
//! derives what evaluation needs from the lobe's kind and parameters, e.g.
//! Fournier-Forand's exponent), `emission()` weight -> emission per
//! unit length. The multiple-scattering controls are constants of the
//! volume (instance value or the shader's default of `ms_octaves
//! ms_attenuation ms_contribution ms_eccentricity`), put in
//! [`MediumCoefficients::ms`]; they must not be connected or bound.
//!
//! **Guard**: a NaN, infinite or negative coefficient component (sigma_a,
//! sigma_s, emission) is set to 0 and a NaN phase parameter is clamped
//! (`Phase::from_closure`), each counted
//! ([`ShaderStats::guarded`]), so transport never sees a bad value. The
//! counts are kept per volume, and [`report_of`] names each volume (its
//! place in the scene, its name and its shader's name) so the render
//! summary can say which shader misbehaved, not only that one did.
//!
//! # Threads and counters
//!
//! Each thread has its own `ExecContext` and scratch buffers (a
//! thread-local; the shader ABI forbids sharing a context). Counters are
//! per volume and per thread (one writer each, so plain relaxed stores);
//! [`ShadedVolume::stats`] sums them. Evaluation results do not depend on
//! the thread, so renders stay deterministic at any thread count.

// `!(x > 0.0)` is deliberate: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bind;
pub mod compile;
pub mod majorant;
pub mod ray;
pub mod velocity;

use std::cell::RefCell;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use glam::Vec3;
use nimbus_jit::{CompiledShader, ExecContext, Jit, JitOptions, ShaderGlobals};
use nimbus_lang::closure::ClosureValue;
use nimbus_lang::ir::{self, Literal};

use crate::geometry::{Aabb, Ray};
use crate::io::VolumeFile;
use crate::math::Rgb;
use crate::media::{Lobe, MAX_LOBES, MajorantSegment, MediumCoefficients, MediumRegion, MsParams};

pub use bind::{BoundField, CONSTANT_PARAMS};
pub use majorant::{DEFAULT_SAFETY, FieldMajorant, GridMajorant};
pub use velocity::{Velocity, VelocityOptions};

use ray::RayContext;

/// One evaluation's question: the point, the direction it is seen along
/// (the shader's `I`), the time, and the calling ray (its type and
/// differentials).
#[derive(Copy, Clone)]
struct Lookup<'a> {
    p: Vec3,
    dir: Vec3,
    time: f32,
    ray: &'a RayContext,
}

/// How a shaded volume is built.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeOptions {
    /// A name for messages (the shader's name or file).
    pub name: String,
    /// Where the volume is. Required without fields; with fields it clips
    /// them (default: the driver field's data window).
    pub region: Option<MediumRegion>,
    /// Multiplies every majorant (>= 1 fixes a shader that breaks the
    /// majorant assumption; see [`majorant`]).
    pub majorant_scale: f32,
    /// Safety factor of the procedural majorant grid.
    pub safety: f32,
    /// Loop iterations a shader evaluation may spend.
    pub loop_budget: u64,
    /// The multiple-scattering controls, when the caller knows them (a
    /// linked group folds its root layer's `ms_*` params away, so the
    /// scene reads them from the group). `None`: from the instance values
    /// or the shader's defaults.
    pub ms: Option<MsParams>,
    /// Velocity motion blur ([`velocity`]): the vector grid of the file
    /// that moves every bound field over the shutter.
    pub velocity: Option<VelocityOptions>,
    /// Explicit field bindings (a scene's `fields`): parameter name ->
    /// index of the field in the file's directory. A parameter listed
    /// here binds that field and no other; the rest bind by name.
    pub bindings: Vec<(String, usize)>,
    /// The camera's `[open, close]`: a moving driver mapping's bounds are
    /// taken over it ([`velocity::world_bounds_over`]).
    pub shutter: [f32; 2],
}

impl Default for VolumeOptions {
    fn default() -> Self {
        VolumeOptions {
            name: "volume".into(),
            region: None,
            majorant_scale: 1.0,
            safety: DEFAULT_SAFETY,
            loop_budget: ExecContext::DEFAULT_LOOP_BUDGET,
            ms: None,
            velocity: None,
            bindings: Vec::new(),
            shutter: [0.0, 0.0],
        }
    }
}

/// Counters of a volume's shader evaluations.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct ShaderStats {
    pub evals: u64,
    /// Of `evals`, those of the extinction-only entry (transmittance).
    pub extinction_evals: u64,
    pub budget_stops: u64,
    pub index_clamps: u64,
    /// Non-finite components of `Ci` and outputs (the JIT's count).
    pub nonfinite_results: u64,
    /// Coefficient components set to 0 by the guard (NaN, Inf, negative).
    pub guarded: u64,
}

impl ShaderStats {
    pub fn add(&mut self, o: &ShaderStats) {
        self.evals += o.evals;
        self.extinction_evals += o.extinction_evals;
        self.budget_stops += o.budget_stops;
        self.index_clamps += o.index_clamps;
        self.nonfinite_results += o.nonfinite_results;
        self.guarded += o.guarded;
    }

    /// `self - earlier` (counters only grow).
    pub fn since(&self, earlier: &ShaderStats) -> ShaderStats {
        ShaderStats {
            evals: self.evals.saturating_sub(earlier.evals),
            extinction_evals: self.extinction_evals.saturating_sub(earlier.extinction_evals),
            budget_stops: self.budget_stops.saturating_sub(earlier.budget_stops),
            index_clamps: self.index_clamps.saturating_sub(earlier.index_clamps),
            nonfinite_results: self.nonfinite_results.saturating_sub(earlier.nonfinite_results),
            guarded: self.guarded.saturating_sub(earlier.guarded),
        }
    }
}

/// One thread's counters for one volume (single writer).
#[derive(Default, Debug)]
struct Slot {
    evals: AtomicU64,
    extinction_evals: AtomicU64,
    budget_stops: AtomicU64,
    index_clamps: AtomicU64,
    nonfinite: AtomicU64,
    guarded: AtomicU64,
}

#[inline]
fn bump(c: &AtomicU64, n: u64) {
    // One writer per slot: a load and a store, no locked read-modify-write.
    c.store(c.load(Ordering::Relaxed) + n, Ordering::Relaxed);
}

/// One thread's evaluation state for one volume: the prepared parameter
/// block (copied once; only bound field values are rewritten per call),
/// the output buffer, the execution context (its counters move into the
/// volume's [`Slot`] only when non-zero) and the counters' slot.
struct VolumeThread {
    id: u64,
    block: Vec<u32>,
    out: Vec<u32>,
    globals: ShaderGlobals,
    ci: ClosureValue,
    ctx: ExecContext,
    slot: Arc<Slot>,
    /// Per bound field with a moving mapping, its map at the last time
    /// seen (`None`: static field, or not resolved yet). A ray has one
    /// time, so a ray's lookups resolve the mapping once.
    moving: Vec<Option<(f32, bind::VoxelMap)>>,
    /// The velocity field's map at the last time seen, when it moves.
    velocity_map: Option<(f32, bind::VoxelMap)>,
}

/// Every volume's [`VolumeThread`] on this thread (usually one or two, so
/// a linear search by id is the fastest lookup).
struct ThreadState {
    volumes: Vec<VolumeThread>,
}

thread_local! {
    // `const`: no lazy-initialisation check on the per-sample path.
    static STATE: RefCell<ThreadState> = const { RefCell::new(ThreadState { volumes: Vec::new() }) };
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// Which entry of the compiled shader an evaluation calls.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Entry {
    Full,
    /// Only sigma_a and the lobes' sigma_s are meaningful in `Ci`.
    Extinction,
}

/// How rays find the volume's non-empty space.
#[derive(Debug, Clone)]
pub enum Majorants {
    Field(FieldMajorant),
    Grid(GridMajorant),
}

/// A shaded heterogeneous volume (see the module docs).
pub struct ShadedVolume {
    id: u64,
    /// The volume's name for messages ([`VolumeOptions::name`]).
    pub name: String,
    /// The name of the compiled shader function (a linked group's root).
    pub shader_name: String,
    shader: CompiledShader,
    block: Vec<u32>,
    fields: Vec<BoundField>,
    /// Explicit region (clips everything), if any; with velocity blur it
    /// clips the content instead, at the displaced point
    /// ([`Velocity::holds`]), and this is `None`.
    region: Option<MediumRegion>,
    /// Where the shader is evaluated: the region's box, or the driver
    /// field's world bounds (grown by the velocity's reach with blur).
    bounds: Aabb,
    /// Velocity motion blur, when something moves over the shutter.
    velocity: Option<Velocity>,
    majorants: Majorants,
    ms: MsParams,
    loop_budget: u64,
    slots: Mutex<Vec<Arc<Slot>>>,
    /// Whether the shader reads the ray differentials or the ray type
    /// ([`ray::reads_ray`]); a shader that does not is not handed them, so
    /// it pays nothing for them.
    reads_ray: bool,
}

impl std::fmt::Debug for ShadedVolume {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShadedVolume")
            .field("name", &self.name)
            .field("shader", &self.shader_name)
            .field("fields", &self.fields.iter().map(|b| b.param.as_str()).collect::<Vec<_>>())
            .field("region", &self.region)
            .field("bounds", &self.bounds)
            .field("velocity", &self.velocity.as_ref().map(|v| (v.field.name.as_str(), v.scale, v.reach)))
            .field("ms", &self.ms)
            .finish()
    }
}

fn lit_f32(l: &Literal) -> Option<f32> {
    match l {
        Literal::Float(x) => Some(*x),
        Literal::Int(i) => Some(*i as f32),
        _ => None,
    }
}

impl ShadedVolume {
    /// Builds a volume from a checked module with a `volume` shader,
    /// instance values by parameter name, and optionally a volume file
    /// whose fields bind by name (only bound fields are loaded).
    pub fn new(
        module: &ir::Module,
        instance: &[(String, Literal)],
        file: Option<&VolumeFile>,
        opts: &VolumeOptions,
    ) -> Result<ShadedVolume, String> {
        if !(opts.majorant_scale > 0.0 && opts.majorant_scale.is_finite()) {
            return Err(format!("majorant_scale must be positive and finite, got {}", opts.majorant_scale));
        }
        if !(opts.safety >= 1.0 && opts.safety.is_finite()) {
            return Err(format!("the majorant safety factor must be >= 1, got {}", opts.safety));
        }
        let (module, left) = bind::specialize_instance(module, instance, file, &opts.bindings)
            .map_err(|e| format!("{}: {e}", opts.name))?;
        let module = &module;
        // With the extinction-only entry, which transmittance estimates
        // call (see `Self::sigma_t`).
        let jit_opts = JitOptions { extinction: true, ..JitOptions::default() };
        let shader = Jit::compile(module, &jit_opts).map_err(|e| format!("{}: {e}", opts.name))?;
        let b =
            bind::bind(&shader, &left, file, &opts.bindings).map_err(|e| format!("{}: {e}", opts.name))?;
        let ms = match opts.ms {
            Some(ms) => ms,
            None => ms_params(&shader, instance).map_err(|e| format!("{}: {e}", opts.name))?,
        };
        if let Some(file) = file
            && b.fields.is_empty()
        {
            let names: Vec<String> = file.fields().iter().map(|d| d.full_name()).collect();
            return Err(format!(
                "{}: no field of {} binds to a shader parameter (fields: {})",
                opts.name,
                file.path().display(),
                names.join(", ")
            ));
        }
        let shader_name =
            module.shader.map_or_else(|| opts.name.clone(), |h| module.functions[h].name.clone());
        let reads_ray = ray::reads_ray(module);
        let velocity = match &opts.velocity {
            Some(vo) => Velocity::load(file, vo).map_err(|e| format!("{}: velocity: {e}", opts.name))?,
            None => None,
        };
        let mut v = ShadedVolume {
            reads_ray,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            name: opts.name.clone(),
            shader_name,
            shader,
            block: b.block,
            fields: b.fields,
            region: opts.region,
            bounds: Aabb::new(Vec3::ZERO, Vec3::ZERO),
            velocity,
            // Replaced below once the volume can evaluate itself.
            majorants: Majorants::Field(FieldMajorant {
                traversal: crate::traversal::Traversal::Bounded(
                    crate::traversal::Bounded::new(
                        crate::traversal::Shape::Box { min: glam::DVec3::ZERO, max: glam::DVec3::ONE },
                        0.0,
                    )
                    .map_err(|e| e.0)?,
                ),
                field_max: 0.0,
                table: vec![0.0; majorant::LEVELS + 1],
            }),
            ms,
            loop_budget: opts.loop_budget,
            slots: Mutex::new(Vec::new()),
        };
        let region_box = opts.region.map(|r| match r {
            MediumRegion::Box(b) => b,
            MediumRegion::Sphere { center, radius } => {
                Aabb::new(center - Vec3::splat(radius), center + Vec3::splat(radius))
            }
        });
        if v.fields.is_empty() {
            // (Not reachable with velocity: a file without bound fields is
            // an error above, and velocity needs a file.)
            let Some(bounds) = region_box else {
                return Err(format!("{}: a volume without fields needs a region (box or sphere)", opts.name));
            };
            v.bounds = bounds;
            let scale = opts.safety * opts.majorant_scale;
            let grid = GridMajorant::build(bounds, scale, |p| v.setup_sigma_t_max(p, None))
                .map_err(|e| format!("{}: {e}", opts.name))?;
            v.majorants = Majorants::Grid(grid);
        } else {
            let driver = driver_index(&v.fields);
            let field = v.fields[driver].field.clone();
            // A moving container (a mapping with motion samples, e.g. a
            // time-sampled `transform`): its bounds over the shutter, so
            // that no time is clipped (a static one: at time 0).
            let (lo, hi) = match (&v.velocity, &opts.velocity) {
                (Some(_), Some(vo)) => velocity::world_bounds_over(&field, vo.shutter),
                _ => velocity::world_bounds_over(&field, opts.shutter),
            };
            let fb = Aabb::new(
                Vec3::new(lo[0] as f32, lo[1] as f32, lo[2] as f32),
                Vec3::new(hi[0] as f32, hi[1] as f32, hi[2] as f32),
            );
            v.bounds = match region_box {
                Some(r) => Aabb::new(r.min.max(fb.min), r.max.min(fb.max)),
                None => fb,
            };
            // Velocity blur: the content (bounds and region) is checked at
            // the displaced point; the volume reaches `D` further.
            if let Some(vel) = &mut v.velocity {
                (vel.content, vel.region) = (v.bounds, v.region.take());
                v.bounds = vel.grow(v.bounds);
            }
            let topts = crate::traversal::TraversalOptions::default();
            let mut traversal = match majorant::occupancy_order(&field) {
                Some(order) => crate::traversal::Traversal::refined_for_field(&field, &topts, order),
                None => crate::traversal::Traversal::for_field(&field, &topts),
            }
            .map_err(|e| format!("{}: field '{}': {e}", opts.name, field.name))?;
            let maxes: Vec<f64> = v.fields.iter().map(|b| field_max(&b.field)).collect();
            let field_max = maxes[driver];
            if !field_max.is_finite() {
                return Err(format!("{}: field '{}' holds NaN or infinite values", opts.name, field.name));
            }
            if let (Some(vel), Some(vo)) = (&v.velocity, &opts.velocity) {
                traversal = vel
                    .grow_traversal(traversal, &field, field_max, v.bounds, vo.shutter)
                    .map_err(|e| format!("{}: velocity: {e}", opts.name))?;
            }
            let probes = majorant::probe_points(v.bounds);
            let mut table = Vec::with_capacity(majorant::LEVELS + 1);
            let mut run = 0.0f32;
            for k in 0..=majorant::LEVELS {
                let level = field_max * k as f64 / majorant::LEVELS as f64;
                let values: Vec<f32> = maxes
                    .iter()
                    .enumerate()
                    .map(|(i, &m)| if i == driver { level as f32 } else { m as f32 })
                    .collect();
                let s = probes.iter().map(|&p| v.setup_sigma_t_max(p, Some(&values))).fold(0.0f32, |a, s| {
                    // NaN wins, so the check below sees it.
                    if s.is_nan() || a.is_nan() { f32::NAN } else { a.max(s) }
                });
                if !s.is_finite() {
                    return Err(format!(
                        "{}: the extinction is not finite at field value {level}",
                        opts.name
                    ));
                }
                run = run.max(s);
                // Widened by a relative 1e-5 for f32 rounding in the shader.
                table.push(run * (1.0 + 1e-5) * opts.majorant_scale);
            }
            v.majorants = Majorants::Field(FieldMajorant { traversal, field_max, table });
        }
        Ok(v)
    }

    /// The multiple-scattering controls of this volume.
    pub fn ms(&self) -> MsParams {
        self.ms
    }

    /// The bound fields.
    pub fn bound_fields(&self) -> &[BoundField] {
        &self.fields
    }

    /// The driver field (the one bound to `density`, else the first bound
    /// field; the majorant walks it), if the volume has fields.
    pub fn driver(&self) -> Option<&BoundField> {
        self.fields.get(driver_index(&self.fields))
    }

    pub fn majorants(&self) -> &Majorants {
        &self.majorants
    }

    /// The velocity blur, when the volume has one and something moves
    /// over the shutter.
    pub fn velocity(&self) -> Option<&Velocity> {
        self.velocity.as_ref()
    }

    /// Where the shader is evaluated.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn inside(&self, p: Vec3) -> bool {
        self.bounds.contains(p) && self.region.is_none_or(|r| r.contains(p))
    }

    /// Appends this volume's majorant segments of `ray` within `[tmin, tmax]`.
    pub fn segments(&self, ray: &Ray, tmin: f32, tmax: f32, out: &mut Vec<MajorantSegment>) {
        self.walk_segments(ray, tmin, tmax, &mut |s| {
            out.push(s);
            ControlFlow::Continue(())
        });
    }

    /// Calls `f` with each majorant segment of `ray` within `[tmin, tmax]`
    /// in order, until it breaks: a free flight or a transmittance
    /// estimate that ends early walks no further.
    pub fn walk_segments(
        &self,
        ray: &Ray,
        tmin: f32,
        tmax: f32,
        f: &mut dyn FnMut(MajorantSegment) -> ControlFlow<()>,
    ) {
        let (mut t0, mut t1) = (tmin, tmax);
        if let Some(r) = &self.region {
            let Some((a, b)) = r.clip(ray, tmin, tmax) else { return };
            (t0, t1) = (a, b);
        }
        let tr = majorant::traversal_ray(ray);
        match &self.majorants {
            Majorants::Field(m) => m.walk(&tr, f64::from(t0), f64::from(t1), f),
            Majorants::Grid(g) => g.walk(&tr, f64::from(t0), f64::from(t1), f),
        }
    }

    /// Evaluation used while building majorants: `max_c sigma_t,c` with
    /// the bound fields either sampled at `p` (`None`) or set to `values`.
    /// Not counted in the stats.
    fn setup_sigma_t_max(&self, p: Vec3, values: Option<&[f32]>) -> f32 {
        let mut block = self.block.clone();
        // SAFETY: viewing the u32 buffer as bytes.
        let bytes = unsafe { std::slice::from_raw_parts_mut(block.as_mut_ptr() as *mut u8, block.len() * 4) };
        for (i, b) in self.fields.iter().enumerate() {
            match values {
                Some(v) => b.write_value(bytes, [v[i]; 3]),
                None => b.write(bytes, p, 0.0),
            }
        }
        let mut ctx = ExecContext::new(self.loop_budget);
        let mut out = vec![0u32; (self.shader.layout().out_size as usize).div_ceil(4).max(1)];
        let g = ShaderGlobals { P: p.to_array(), ..ShaderGlobals::default() };
        let mut ci = ClosureValue::NULL;
        self.call(&g, &block, &mut out, &mut ci, &mut ctx);
        // The same guard as rendering, so the bound is of what transport
        // will see (finite, non-negative).
        self.convert(&ci, &mut 0).sigma_t().max_element()
    }

    /// Runs the shader; `ci` receives its `Ci` (the shader clears it on
    /// entry).
    fn call(
        &self,
        g: &ShaderGlobals,
        block: &[u32],
        out: &mut [u32],
        ci: &mut ClosureValue,
        ctx: &mut ExecContext,
    ) {
        self.call_fn(self.shader.function(), g, block, out, ci, ctx)
    }

    /// Runs entry `f` of this volume's shader (the full one or the
    /// extinction-only one: same ABI and layout).
    fn call_fn(
        &self,
        f: nimbus_jit::ShaderFn,
        g: &ShaderGlobals,
        block: &[u32],
        out: &mut [u32],
        ci: &mut ClosureValue,
        ctx: &mut ExecContext,
    ) {
        debug_assert!(block.len() * 4 >= self.shader.layout().params_size as usize);
        debug_assert!(out.len() * 4 >= self.shader.layout().out_size as usize);
        // SAFETY: `block` and `out` have at least the layout's sizes and are
        // 4-byte aligned (u32); `ctx` is exclusive to this call.
        unsafe {
            f(g, block.as_ptr() as *const u8, out.as_mut_ptr() as *mut u8, ci, ctx);
        }
    }

    /// Runs the shader at `at.p` (seen along unit `at.dir` at `at.time`, asked
    /// by the ray `at.ray`) with this thread's state for the volume and hands `Ci` to `f` with the guard
    /// counter; `None` outside the volume (no shader call).
    #[inline]
    fn eval<R>(&self, entry: Entry, at: Lookup, f: impl FnOnce(&ClosureValue, &mut u64) -> R) -> Option<R> {
        if !self.inside(at.p) {
            return None;
        }
        STATE.with(|st| match st.try_borrow_mut() {
            Ok(mut st) => {
                let vt = self.thread_state(&mut st.volumes);
                self.eval_on(vt, entry, at, f)
            }
            // Only a shader calling back into a volume could get here, and
            // none can; a fresh state keeps it correct regardless.
            Err(_) => self.eval_on(&mut self.new_thread_state(), entry, at, f),
        })
    }

    #[inline]
    fn eval_on<R>(
        &self,
        vt: &mut VolumeThread,
        entry: Entry,
        at: Lookup,
        f: impl FnOnce(&ClosureValue, &mut u64) -> R,
    ) -> Option<R> {
        let Lookup { p, dir, time, ray: calling } = at;
        // Velocity blur: every field is read at the displaced point, the
        // velocity once, before them; none at the frame's own time.
        let q = match &self.velocity {
            Some(vel) if time != 0.0 => {
                let q = vel.displaced(p, time, &mut vt.velocity_map);
                if !vel.holds(q) {
                    return None;
                }
                q
            }
            _ => p,
        };
        {
            // SAFETY: viewing the u32 buffer as bytes.
            let bytes = unsafe {
                std::slice::from_raw_parts_mut(vt.block.as_mut_ptr() as *mut u8, vt.block.len() * 4)
            };
            for (b, cached) in self.fields.iter().zip(&mut vt.moving) {
                // By reference: a frustum map is hundreds of bytes.
                let map = match (&b.static_map, cached) {
                    (Some(m), _) => m,
                    (None, cached) => bind::map_at_cached(cached, time, || b.map_at(time)),
                };
                b.write_voxel(bytes, map.apply(q));
            }
        }
        let g = &mut vt.globals;
        (g.P, g.I, g.time) = (p.to_array(), dir.to_array(), time);
        if self.reads_ray {
            ray::fill_globals(g, calling, p, dir);
        }
        let slot = &*vt.slot;
        match (entry, self.shader.extinction_function()) {
            (Entry::Extinction, Some(ext)) => {
                self.call_fn(ext, g, &vt.block, &mut vt.out, &mut vt.ci, &mut vt.ctx);
                bump(&slot.extinction_evals, 1);
            }
            _ => self.call(g, &vt.block, &mut vt.out, &mut vt.ci, &mut vt.ctx),
        }
        bump(&slot.evals, 1);
        let ctx = &mut vt.ctx;
        if (ctx.budget_stops | ctx.index_clamps | ctx.nonfinite_results) != 0 {
            bump(&slot.budget_stops, ctx.budget_stops);
            bump(&slot.index_clamps, ctx.index_clamps);
            bump(&slot.nonfinite, ctx.nonfinite_results);
            (ctx.budget_stops, ctx.index_clamps, ctx.nonfinite_results) = (0, 0, 0);
        }
        let mut guarded = 0u64;
        let r = f(&vt.ci, &mut guarded);
        if guarded > 0 {
            bump(&slot.guarded, guarded);
        }
        Some(r)
    }

    /// The coefficients at `p` (seen along direction `dir` at `time`, for
    /// the calling ray `ray`: its type and differentials, [`ray`]); `None`
    /// outside the volume.
    pub fn coefficients(
        &self,
        p: Vec3,
        dir: Vec3,
        time: f32,
        ray: &RayContext,
    ) -> Option<MediumCoefficients> {
        self.eval(Entry::Full, Lookup { p, dir, time, ray }, |ci, guarded| self.convert(ci, guarded))
    }

    /// Adds the coefficients at `p` (seen along direction `dir` at `time`,
    /// for the calling ray `ray`) into `acc`; nothing outside the volume.
    pub fn add_coefficients(
        &self,
        p: Vec3,
        dir: Vec3,
        time: f32,
        ray: &RayContext,
        acc: &mut MediumCoefficients,
    ) {
        if let Some(c) = self.coefficients(p, dir, time, ray) {
            acc.add(&c);
        }
    }

    /// The extinction at `p`, bit-identical to
    /// `self.coefficients(p, dir, time, ray)`'s `sigma_t()` (zero outside),
    /// without building the coefficients, through the shader's
    /// extinction-only entry (`nimbus_jit::extinction`): what transmittance
    /// estimates need. Its guard counts only what that entry computes (not
    /// emission).
    pub fn sigma_t(&self, p: Vec3, dir: Vec3, time: f32, ray: &RayContext) -> Rgb {
        self.eval(Entry::Extinction, Lookup { p, dir, time, ray }, |ci, guarded| {
            let n = (ci.lobe_count as usize).min(MAX_LOBES).min(nimbus_lang::closure::MAX_LOBES);
            let mut s = Rgb::ZERO;
            for l in &ci.lobes[..n] {
                s += guard3(l.sigma_s, guarded);
            }
            guard3(ci.sigma_a, guarded) + s
        })
        .unwrap_or(Rgb::ZERO)
    }

    /// `Ci` -> coefficients, with the guard (see the module docs).
    pub fn convert(&self, ci: &ClosureValue, guarded: &mut u64) -> MediumCoefficients {
        let mut c = MediumCoefficients {
            sigma_a: guard3(ci.sigma_a, guarded),
            emission: guard3(ci.emission, guarded),
            ms: self.ms,
            ..Default::default()
        };
        let n = (ci.lobe_count as usize).min(MAX_LOBES).min(nimbus_lang::closure::MAX_LOBES);
        for l in &ci.lobes[..n] {
            let sigma_s = guard3(l.sigma_s, guarded);
            if l.g.is_nan() || l.param.is_nan() {
                // The closures never make one; a NaN here is a bad record.
                *guarded += 1;
            }
            if sigma_s != Rgb::ZERO {
                let phase = crate::media::Phase::from_closure(l.kind, l.g, l.param);
                c.lobes[c.lobe_count] = Lobe { sigma_s, phase };
                c.lobe_count += 1;
            }
        }
        c
    }

    /// This thread's state for this volume, made on first use (the slot
    /// registered with the volume, so [`Self::stats`] sees it).
    #[inline]
    fn thread_state<'a>(&self, volumes: &'a mut Vec<VolumeThread>) -> &'a mut VolumeThread {
        if let Some(i) = volumes.iter().position(|v| v.id == self.id) {
            return &mut volumes[i];
        }
        // Drop the states of volumes that no longer exist.
        volumes.retain(|v| Arc::strong_count(&v.slot) > 1);
        volumes.push(self.new_thread_state());
        let last = volumes.len() - 1;
        &mut volumes[last]
    }

    fn new_thread_state(&self) -> VolumeThread {
        let slot = Arc::new(Slot::default());
        self.slots.lock().unwrap_or_else(|e| e.into_inner()).push(slot.clone());
        let out_words = (self.shader.layout().out_size as usize).div_ceil(4).max(1);
        VolumeThread {
            id: self.id,
            block: self.block.clone(),
            out: vec![0; out_words],
            globals: ShaderGlobals::default(),
            ci: ClosureValue::NULL,
            ctx: ExecContext::new(self.loop_budget),
            slot,
            moving: vec![None; self.fields.len()],
            velocity_map: None,
        }
    }

    /// The counters summed over every thread so far.
    pub fn stats(&self) -> ShaderStats {
        let slots = self.slots.lock().unwrap_or_else(|e| e.into_inner());
        let mut s = ShaderStats::default();
        for sl in slots.iter() {
            s.evals += sl.evals.load(Ordering::Relaxed);
            s.extinction_evals += sl.extinction_evals.load(Ordering::Relaxed);
            s.budget_stops += sl.budget_stops.load(Ordering::Relaxed);
            s.index_clamps += sl.index_clamps.load(Ordering::Relaxed);
            s.nonfinite_results += sl.nonfinite.load(Ordering::Relaxed);
            s.guarded += sl.guarded.load(Ordering::Relaxed);
        }
        s
    }
}

/// A coefficient triple through the guard: NaN, infinite and negative
/// components become 0, each counted in `guarded`.
#[inline]
fn guard3(v: [f32; 3], guarded: &mut u64) -> Rgb {
    let g = |x: f32, guarded: &mut u64| {
        if x.is_finite() && x >= 0.0 {
            x
        } else {
            *guarded += 1;
            0.0
        }
    };
    Rgb::new(g(v[0], guarded), g(v[1], guarded), g(v[2], guarded))
}

/// Upper bound of a field's magnitude (0 for an empty field; infinite if
/// it holds NaN).
pub(crate) fn field_max(f: &crate::field::Field) -> f64 {
    match crate::traversal::BlockGrid::from_field(f, 1.0) {
        Ok(g) => g.majorant.iter().fold(0.0f64, |a, &m| if m.is_nan() { f64::INFINITY } else { a.max(m) }),
        Err(_) => f64::INFINITY,
    }
}

/// The multiple-scattering controls: instance values, else the shader's
/// constant defaults, else [`MsParams::default`].
fn ms_params(shader: &CompiledShader, instance: &[(String, Literal)]) -> Result<MsParams, String> {
    let lay = shader.layout();
    ms_params_from(|name: &str| -> Result<Option<f32>, String> {
        if let Some((_, v)) = instance.iter().find(|(n, _)| n == name) {
            return lit_f32(v).map(Some).ok_or_else(|| format!("parameter `{name}` must be a number"));
        }
        Ok(lay.arg(name).and_then(|(i, _)| shader.default_values().get(i)?.as_ref().and_then(lit_f32)))
    })
}

/// The multiple-scattering controls from `get(name)` (a value, or `None`
/// for [`MsParams::default`]'s), range-checked: octaves an integer in
/// 1..=64, the others in [0, 1].
pub fn ms_params_from(get: impl Fn(&str) -> Result<Option<f32>, String>) -> Result<MsParams, String> {
    let d = MsParams::default();
    let octaves = get("ms_octaves")?.unwrap_or(d.octaves as f32);
    if !((1.0..=64.0).contains(&octaves) && octaves.fract() == 0.0) {
        return Err(format!("ms_octaves must be an integer in 1..=64, got {octaves}"));
    }
    let unit = |name: &str, dv: f32| -> Result<f32, String> {
        let x = get(name)?.unwrap_or(dv);
        if !(0.0..=1.0).contains(&x) {
            return Err(format!("{name} must be in [0, 1], got {x}"));
        }
        Ok(x)
    };
    Ok(MsParams {
        octaves: octaves as u32,
        attenuation: unit("ms_attenuation", d.attenuation)?,
        contribution: unit("ms_contribution", d.contribution)?,
        eccentricity: unit("ms_eccentricity", d.eccentricity)?,
    })
}

impl PartialEq for ShadedVolume {
    /// Volumes are equal when they are the same volume.
    fn eq(&self, o: &ShadedVolume) -> bool {
        self.id == o.id
    }
}

/// The shader counters of every shaded volume in `media`, summed.
pub fn stats_of(media: &[crate::media::Medium]) -> ShaderStats {
    let mut s = ShaderStats::default();
    for r in report_of(media) {
        s.add(&r.stats);
    }
    s
}

/// Index of the driver field among `fields`: `density` if bound, else the
/// first (0 when there are none).
fn driver_index(fields: &[BoundField]) -> usize {
    fields.iter().position(|f| f.param == "density").unwrap_or(0)
}

/// One shaded volume's counters, with what names it in messages.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct VolumeReport {
    /// Index of the volume in the scene's media (the `[[volumes]]` entry,
    /// from 0, in scene-file order).
    pub index: usize,
    pub name: String,
    pub shader: String,
    pub stats: ShaderStats,
}

impl VolumeReport {
    /// Whether a safety counter is non-zero (a guard, a non-finite
    /// result, a budget stop or an index clamp): worth naming to the user.
    pub fn has_problems(&self) -> bool {
        let s = &self.stats;
        s.guarded + s.nonfinite_results + s.budget_stops + s.index_clamps > 0
    }

    /// `self - earlier` for the same volume (counters only grow).
    pub fn since(&self, earlier: &[VolumeReport]) -> VolumeReport {
        let mut r = self.clone();
        if let Some(e) = earlier.iter().find(|e| e.index == self.index) {
            r.stats = self.stats.since(&e.stats);
        }
        r
    }
}

/// The counters of each shaded volume in `media`, in media order.
pub fn report_of(media: &[crate::media::Medium]) -> Vec<VolumeReport> {
    media
        .iter()
        .enumerate()
        .filter_map(|(index, m)| match m {
            crate::media::Medium::Shaded(v) => Some(VolumeReport {
                index,
                name: v.name.clone(),
                shader: v.shader_name.clone(),
                stats: v.stats(),
            }),
            _ => None,
        })
        .collect()
}
