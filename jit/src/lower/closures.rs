//! Lowering of closure expressions: the primitives (`emission()`,
//! `henyey_greenstein(g)`, ...), `c * w`, `a + b`, selects, and writing a
//! shape to memory. Expressions of static shape (`shape`) become SSA
//! arithmetic; the others take the general path, through memory and the
//! `nimbus_closure_scale`/`_add` shims.
//!
//! Invariants (bit-identity with the interpreter, whose `ClosureValue`
//! methods define closure meaning):
//! - Primitives compute exactly `ClosureValue::emission()` & co.: the
//!   constant components are `+0.0` / `1.0`; every phase parameter is
//!   clamped as `nimbus_lang::closure::clamp_param` does (the comparisons
//!   of `f32::clamp`, then NaN to the parameter's default, with the bounds
//!   of `closure::limits`); `medium_vdf`'s logarithm is the `nimbus_log`
//!   shim, the interpreter's `log`.
//! - `c * w` multiplies every component, zero ones included, as
//!   `ClosureValue::scaled` does: `0 * w` is NaN for an infinite or NaN
//!   weight and `-0` for a negative one, so it is not foldable, and
//!   Cranelift folds only what IEEE allows. A lobe's phase is unchanged.
//! - `a + b` adds component-wise in the order `a + b`
//!   (`ClosureValue::added`); with at most one lobe on either side the
//!   result's lobe is that lobe, unchanged (an `add_lobe` into an empty
//!   lobe list is a copy).
//! - A shape written to memory ([`Lower::store_shape`]) writes every word
//!   of the `ClosureValue`: `lobe_count` is the static count and unused
//!   lobes are zero, so the memory invariants of `ClosureValue` hold.
//!
//! Imports `function` and `shape` of `lower/`.

use cranelift_codegen::ir::condcodes::FloatCC;
use cranelift_codegen::ir::{InstBuilder, Value, types};
use nimbus_lang::closure::{ClosureValue, Lobe, MAX_LOBES, limits, phase};
use nimbus_lang::ir::{ClosureKind, Expression, Handle};
use nimbus_lang::types::Type;

use super::function::{Lower, Lowered, mem};
use super::shape::{PrimArg, Shape, ShapeLobe, ShapeVars};
use crate::error::JitError;

mod offsets {
    use std::mem::offset_of;

    use nimbus_lang::closure::{ClosureValue, Lobe};

    pub const EMISSION: i32 = offset_of!(ClosureValue, emission) as i32;
    pub const SIGMA_A: i32 = offset_of!(ClosureValue, sigma_a) as i32;
    pub const DIFFUSE: i32 = offset_of!(ClosureValue, diffuse) as i32;
    pub const LOBE_COUNT: i32 = offset_of!(ClosureValue, lobe_count) as i32;
    pub const LOBES: i32 = offset_of!(ClosureValue, lobes) as i32;
    pub const LOBE_SIZE: i32 = std::mem::size_of::<Lobe>() as i32;
    pub const SIGMA_S: i32 = offset_of!(Lobe, sigma_s) as i32;
    pub const G: i32 = offset_of!(Lobe, g) as i32;
    pub const KIND: i32 = offset_of!(Lobe, kind) as i32;
    pub const PARAM: i32 = offset_of!(Lobe, param) as i32;
}

// The shape store writes the record word by word: it must be all 4-byte
// fields with no padding.
const _: () = {
    assert!(std::mem::size_of::<Lobe>() == 24);
    assert!(std::mem::size_of::<ClosureValue>() == 40 + 24 * MAX_LOBES);
    assert!(offsets::LOBE_COUNT == 36 && offsets::LOBES == 40);
};

impl Lower<'_, '_, '_> {
    pub(super) fn closure(
        &mut self,
        kind: ClosureKind,
        args: &[Handle<Expression>],
    ) -> Result<Lowered, JitError> {
        let mut vals = Vec::new();
        for a in args {
            vals.push((self.value(*a)?, self.ty(*a)?));
        }
        let coerced = |this: &mut Self, i: usize, to: Type| -> Result<Lowered, JitError> {
            let (v, t) = *vals
                .get(i)
                .ok_or_else(|| JitError::InvalidIr(format!("{} needs more arguments", kind.name())))?;
            this.coerce(v, t, to)
        };
        // Each argument coerced to the type the primitive's signature
        // gives it (`builtins::CLOSURES`).
        let sig = nimbus_lang::builtins::CLOSURES
            .iter()
            .find(|c| c.1 == kind)
            .map(|c| c.2)
            .ok_or_else(|| JitError::InvalidIr(format!("unknown closure {}", kind.name())))?;
        let mut prim = Vec::with_capacity(sig.len());
        for (i, p) in sig.iter().enumerate() {
            match *p {
                "float" => prim.push(PrimArg::Float(coerced(self, i, Type::FLOAT)?.scalar()?)),
                "color" => prim.push(PrimArg::Triple(coerced(self, i, Type::COLOR)?.triple()?)),
                // `diffuse`'s normal and `medium_vdf`'s priority: unused.
                _ => prim.push(PrimArg::Float(self.builder.ins().f32const(0.0))),
            }
        }
        let s = self.primitive_shape(kind, &prim)?;
        Ok(Lowered::Closure(s))
    }

    /// `c * w`: shape arithmetic for a shape, else `nimbus_closure_scale`
    /// into `dst` (the expression's own slot).
    pub(super) fn closure_mul(
        &mut self,
        closure: Handle<Expression>,
        weight: Handle<Expression>,
        dst: Option<Value>,
    ) -> Result<Lowered, JitError> {
        let c = self.value(closure)?;
        let w = self.value(weight)?;
        let wty = self.ty(weight)?;
        let w = self.coerce(w, wty, Type::COLOR)?.triple()?;
        if let Lowered::Closure(s) = c {
            return Ok(Lowered::Closure(self.scaled_shape(s, w)));
        }
        let c = self.materialize(c)?;
        let dst = dst.ok_or_else(|| JitError::InvalidIr("closure without a destination".into()))?;
        self.call_shim("nimbus_closure_scale", &[dst, c, w[0], w[1], w[2]])?;
        Ok(Lowered::Memory(dst))
    }

    /// `a + b`: shape arithmetic when at most one side has a lobe (or
    /// memory plus a lobe-less shape), else `nimbus_closure_add` into `dst`.
    pub(super) fn closure_add(
        &mut self,
        left: Handle<Expression>,
        right: Handle<Expression>,
        dst: Option<Value>,
    ) -> Result<Lowered, JitError> {
        let a = self.value(left)?;
        let b = self.value(right)?;
        match (a, b) {
            (Lowered::Closure(x), Lowered::Closure(y)) if x.lobe.is_none() || y.lobe.is_none() => {
                return Ok(Lowered::Closure(self.added_shape(x, y)?));
            }
            (Lowered::Memory(m), Lowered::Closure(y)) if y.lobe.is_none() => {
                let dst = dst.ok_or_else(|| JitError::InvalidIr("closure without a destination".into()))?;
                self.add_mem_shape0(m, y, dst);
                return Ok(Lowered::Memory(dst));
            }
            _ => {}
        }
        // Lobes on both sides merge by run-time `g` equality: the
        // general path, through memory.
        let a = self.materialize(a)?;
        let b = self.materialize(b)?;
        let dst = dst.ok_or_else(|| JitError::InvalidIr("closure without a destination".into()))?;
        self.call_shim("nimbus_closure_add", &[dst, a, b])?;
        Ok(Lowered::Memory(dst))
    }

    fn consts3(&mut self, x: f32) -> [Value; 3] {
        let v = self.builder.ins().f32const(x);
        [v; 3]
    }

    /// The null closure.
    pub(super) fn null_shape(&mut self) -> Shape {
        let z = self.consts3(0.0);
        Shape { emission: z, sigma_a: z, diffuse: z, lobe: None }
    }

    /// `closure::clamp_param(x, lo, hi, nan)`: `f32::clamp` (two ordered
    /// comparisons, so -0 and in-range values pass unchanged), then NaN to
    /// `nan`.
    fn clamp_param(&mut self, x: Value, (lo, hi, nan): (f32, f32, f32)) -> Value {
        let lo = self.builder.ins().f32const(lo);
        let hi = self.builder.ins().f32const(hi);
        let below = self.builder.ins().fcmp(FloatCC::LessThan, x, lo);
        let y = self.builder.ins().select(below, lo, x);
        let above = self.builder.ins().fcmp(FloatCC::GreaterThan, y, hi);
        let y = self.builder.ins().select(above, hi, y);
        let is_nan = self.builder.ins().fcmp(FloatCC::Unordered, x, x);
        let nan = self.builder.ins().f32const(nan);
        self.builder.ins().select(is_nan, nan, y)
    }

    /// A lobe of weight 1 with phase `kind` and parameters `g`, `param`.
    fn unit_lobe(&mut self, kind: u32, g: Value, param: Value) -> ShapeLobe {
        let one = self.consts3(1.0);
        let kind = self.builder.ins().iconst(types::I32, kind as i64);
        ShapeLobe { sigma_s: one, kind, g, param }
    }

    /// A closure primitive with weight 1. `args` are its (coerced)
    /// arguments, floats and triples as the primitive takes them.
    fn primitive_shape(&mut self, kind: ClosureKind, args: &[PrimArg]) -> Result<Shape, JitError> {
        let mut s = self.null_shape();
        let bad = || JitError::InvalidIr(format!("{} needs more arguments", kind.name()));
        let f = |i: usize| match args.get(i) {
            Some(PrimArg::Float(x)) => Ok(*x),
            _ => Err(bad()),
        };
        let t = |i: usize| match args.get(i) {
            Some(PrimArg::Triple(x)) => Ok(*x),
            _ => Err(bad()),
        };
        let zero = self.builder.ins().f32const(0.0);
        match kind {
            ClosureKind::Emission => s.emission = self.consts3(1.0),
            ClosureKind::Absorption => s.sigma_a = self.consts3(1.0),
            ClosureKind::Diffuse => s.diffuse = self.consts3(1.0),
            ClosureKind::Transparent => {}
            ClosureKind::Isotropic => {
                // henyey_greenstein(0.0): the clamp of +0 is +0.
                s.lobe = Some(self.unit_lobe(phase::HG, zero, zero));
            }
            ClosureKind::Rayleigh => s.lobe = Some(self.unit_lobe(phase::RAYLEIGH, zero, zero)),
            ClosureKind::HenyeyGreenstein => {
                let g = self.clamp_param(f(0)?, limits::G);
                s.lobe = Some(self.unit_lobe(phase::HG, g, zero));
            }
            ClosureKind::Draine => {
                let g = self.clamp_param(f(0)?, limits::G);
                let alpha = self.clamp_param(f(1)?, limits::ALPHA);
                s.lobe = Some(self.unit_lobe(phase::DRAINE, g, alpha));
            }
            ClosureKind::FournierForand => {
                let b = self.builder.ins().fabs(f(0)?);
                let b = self.clamp_param(b, limits::FF_B);
                let ior = self.clamp_param(f(1)?, limits::FF_IOR);
                s.lobe = Some(self.unit_lobe(phase::FOURNIER_FORAND, b, ior));
            }
            ClosureKind::AnisotropicVdf => {
                let (a, e) = (t(0)?, t(1)?);
                let g = self.clamp_param(f(2)?, limits::G);
                let sigma_s = [0, 1, 2].map(|k| self.builder.ins().fmul(a[k], e[k]));
                s.sigma_a = [0, 1, 2].map(|k| self.builder.ins().fsub(e[k], sigma_s[k]));
                let mut l = self.unit_lobe(phase::HG, g, zero);
                l.sigma_s = sigma_s;
                s.lobe = Some(l);
            }
            ClosureKind::MediumVdf => {
                // `ClosureValue::medium_vdf`, operation for operation.
                let (albedo, depth, tc) = (t(0)?, f(1)?, t(2)?);
                let g = self.clamp_param(f(3)?, limits::G);
                let depth = self.clamp_param(depth, limits::DEPTH);
                let (mut sigma_s, mut sigma_a) = ([zero; 3], [zero; 3]);
                for k in 0..3 {
                    let a = self.clamp_param(albedo[k], limits::ALBEDO);
                    let tk = self.clamp_param(tc[k], limits::TRANSMISSION);
                    let ln = self.call_shim("nimbus_log", &[tk])?.ok_or_else(bad)?;
                    let neg = self.builder.ins().fsub(zero, ln);
                    let sigma_t = self.builder.ins().fdiv(neg, depth);
                    sigma_s[k] = self.builder.ins().fmul(a, sigma_t);
                    sigma_a[k] = self.builder.ins().fsub(sigma_t, sigma_s[k]);
                }
                s.sigma_a = sigma_a;
                let mut l = self.unit_lobe(phase::HG, g, zero);
                l.sigma_s = sigma_s;
                s.lobe = Some(l);
            }
        }
        Ok(s)
    }

    /// `c * w` (`ClosureValue::scaled`).
    fn scaled_shape(&mut self, c: Shape, w: [Value; 3]) -> Shape {
        let mut m = |x: [Value; 3]| [0, 1, 2].map(|k| self.builder.ins().fmul(x[k], w[k]));
        Shape {
            emission: m(c.emission),
            sigma_a: m(c.sigma_a),
            diffuse: m(c.diffuse),
            lobe: c.lobe.map(|l| ShapeLobe { sigma_s: m(l.sigma_s), ..l }),
        }
    }

    /// `a + b` (`ClosureValue::added`) for shapes with at most one lobe
    /// between them.
    fn added_shape(&mut self, a: Shape, b: Shape) -> Result<Shape, JitError> {
        if a.lobes() + b.lobes() > 1 {
            return Err(JitError::Codegen("a shape sum with two lobes".into()));
        }
        let mut add = |x: [Value; 3], y: [Value; 3]| [0, 1, 2].map(|k| self.builder.ins().fadd(x[k], y[k]));
        Ok(Shape {
            emission: add(a.emission, b.emission),
            sigma_a: add(a.sigma_a, b.sigma_a),
            diffuse: add(a.diffuse, b.diffuse),
            lobe: a.lobe.or(b.lobe),
        })
    }

    /// `c ? a : b` of two shapes with the same lobe count.
    pub(super) fn select_shape(&mut self, c: Value, a: Shape, b: Shape) -> Result<Shape, JitError> {
        let kind = match (a.lobe, b.lobe) {
            (Some(la), Some(lb)) => Some(self.builder.ins().select(c, la.kind, lb.kind)),
            _ => None,
        };
        let mut sel =
            |x: [Value; 3], y: [Value; 3]| [0, 1, 2].map(|k| self.builder.ins().select(c, x[k], y[k]));
        let lobe = match (a.lobe, b.lobe) {
            (None, None) => None,
            (Some(la), Some(lb)) => {
                let [g, param, _] = sel([la.g, la.param, la.g], [lb.g, lb.param, lb.g]);
                let sigma_s = sel(la.sigma_s, lb.sigma_s);
                let kind = kind.ok_or_else(|| JitError::Codegen("select of lobes".into()))?;
                Some(ShapeLobe { sigma_s, kind, g, param })
            }
            _ => return Err(JitError::Codegen("select of shapes with different lobe counts".into())),
        };
        Ok(Shape {
            emission: sel(a.emission, b.emission),
            sigma_a: sel(a.sigma_a, b.sigma_a),
            diffuse: sel(a.diffuse, b.diffuse),
            lobe,
        })
    }

    /// Writes `s` as a whole `ClosureValue` at `addr` (every word; see the
    /// module docs).
    pub(super) fn store_shape(&mut self, addr: Value, s: Shape) {
        let n = self.builder.ins().iconst(types::I32, s.lobes() as i64);
        self.store_shape_counted(addr, s, n);
    }

    /// As [`Self::store_shape`] with `lobe_count` the value `n` (0 or the
    /// static count; a deferred `Ci` is 0 until its store runs, with every
    /// coefficient zero).
    pub(super) fn store_shape_counted(&mut self, addr: Value, s: Shape, n: Value) {
        use offsets::*;
        for (base, t) in [(EMISSION, s.emission), (SIGMA_A, s.sigma_a), (DIFFUSE, s.diffuse)] {
            for (k, x) in t.into_iter().enumerate() {
                self.builder.ins().store(mem(), x, addr, base + 4 * k as i32);
            }
        }
        self.builder.ins().store(mem(), n, addr, LOBE_COUNT);
        // Unused lobes: 8-byte zero stores (4-byte aligned memory).
        let zero = self.builder.ins().iconst(types::I64, 0);
        let wide = cranelift_codegen::ir::MemFlagsData::new().with_notrap();
        for l in 0..MAX_LOBES as i32 {
            let at = LOBES + l * LOBE_SIZE;
            match s.lobe {
                Some(lobe) if l == 0 => {
                    for (k, x) in lobe.sigma_s.into_iter().enumerate() {
                        self.builder.ins().store(mem(), x, addr, at + SIGMA_S + 4 * k as i32);
                    }
                    self.builder.ins().store(mem(), lobe.g, addr, at + G);
                    self.builder.ins().store(mem(), lobe.kind, addr, at + KIND);
                    self.builder.ins().store(mem(), lobe.param, addr, at + PARAM);
                }
                _ => {
                    for w in 0..LOBE_SIZE / 8 {
                        self.builder.ins().store(wide, zero, addr, at + 8 * w);
                    }
                }
            }
        }
    }

    /// A closure value in memory: a shape is written to a fresh stack slot
    /// (for the general, shim-based path); memory passes through.
    pub(super) fn materialize(&mut self, v: Lowered) -> Result<Value, JitError> {
        match v {
            Lowered::Closure(s) => {
                let a = self.temp(std::mem::size_of::<ClosureValue>() as u32);
                self.store_shape(a, s);
                Ok(a)
            }
            Lowered::Memory(a) => Ok(a),
            _ => Err(JitError::InvalidIr("expected a closure value".into())),
        }
    }

    /// `m + s` for `m` in memory and a shape `s` without lobes, written to
    /// `dst`: `ClosureValue::added` copies `m` and adds the three colour
    /// components; with no lobe on the right, `m`'s lobes are unchanged.
    /// (A lobe on the right needs the run-time merge: the shim.)
    fn add_mem_shape0(&mut self, m: Value, s: Shape, dst: Value) {
        use offsets::*;
        debug_assert!(s.lobe.is_none());
        // All loads before any store: `dst` may alias `m`.
        let mut sums = Vec::with_capacity(9);
        for (base, t) in [(EMISSION, s.emission), (SIGMA_A, s.sigma_a), (DIFFUSE, s.diffuse)] {
            for (k, y) in t.into_iter().enumerate() {
                let x = self.builder.ins().load(types::F32, mem(), m, base + 4 * k as i32);
                sums.push((base + 4 * k as i32, self.builder.ins().fadd(x, y)));
            }
        }
        let size = std::mem::size_of::<ClosureValue>() as i32;
        let rest: Vec<(i32, Value)> = (LOBE_COUNT..size)
            .step_by(4)
            .map(|o| (o, self.builder.ins().load(types::I32, mem(), m, o)))
            .collect();
        for (o, v) in sums.into_iter().chain(rest) {
            self.builder.ins().store(mem(), v, dst, o);
        }
    }

    pub(super) fn shape_vars(&mut self, lobes: u8) -> ShapeVars {
        let coeffs = [(); 9].map(|_| self.builder.declare_var(types::F32));
        let lobe = (lobes > 0).then(|| {
            [0, 1, 2, 3, 4, 5].map(|i| self.builder.declare_var(if i == 3 { types::I32 } else { types::F32 }))
        });
        ShapeVars { coeffs, lobe }
    }

    pub(super) fn def_shape(&mut self, vars: ShapeVars, s: Shape) -> Result<(), JitError> {
        let coeffs = s.emission.into_iter().chain(s.sigma_a).chain(s.diffuse);
        for (var, x) in vars.coeffs.into_iter().zip(coeffs) {
            self.builder.def_var(var, x);
        }
        match (vars.lobe, s.lobe) {
            (None, None) => {}
            (Some(vars), Some(l)) => {
                let [s0, s1, s2] = l.sigma_s;
                for (var, x) in vars.into_iter().zip([s0, s1, s2, l.kind, l.g, l.param]) {
                    self.builder.def_var(var, x);
                }
            }
            _ => return Err(JitError::InvalidIr("a closure of the wrong shape".into())),
        }
        Ok(())
    }

    pub(super) fn use_shape(&mut self, vars: ShapeVars) -> Shape {
        let c = vars.coeffs.map(|v| self.builder.use_var(v));
        Shape {
            emission: [c[0], c[1], c[2]],
            sigma_a: [c[3], c[4], c[5]],
            diffuse: [c[6], c[7], c[8]],
            lobe: vars.lobe.map(|v| {
                let x = v.map(|var| self.builder.use_var(var));
                ShapeLobe { sigma_s: [x[0], x[1], x[2]], kind: x[3], g: x[4], param: x[5] }
            }),
        }
    }
}
