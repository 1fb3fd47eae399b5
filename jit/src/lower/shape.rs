//! Closures of statically known shape, lowered to SSA values.
//!
//! A `closure color` value is a [`ClosureValue`]: emission, sigma_a and
//! diffuse (three floats each) and up to `MAX_LOBES` phase lobes (sigma_s,
//! a phase kind and two phase parameters, `g` and `param`). Most
//! closure expressions of real shaders (`henyey_greenstein(g) * sigma_s +
//! absorption() * sigma_a + emission() * Le`) have a *shape* known at
//! compile time: the number of lobes is fixed by the expression tree, and
//! with at most one lobe no run-time lobe merging (which depends on `g`
//! equality) can happen. Such an expression is lowered to a [`Shape`]: one
//! SSA value per coefficient (emission[3], sigma_a[3], diffuse[3]) and, for
//! a present lobe, its sigma_s[3], kind (an `i32` value, a constant unless a
//! `select` picks between two kinds), `g` and `param`. Emitted shape
//! expressions live in
//! Cranelift variables ([`ShapeVars`]), so a use in another block reads a
//! defined value, as for triples.
//!
//! What has a shape ([`static_lobes`]): closure primitives (0 lobes for
//! `emission absorption diffuse transparent`, 1 for `henyey_greenstein
//! isotropic anisotropic_vdf rayleigh draine fournier_forand medium_vdf`),
//! the null-closure literal (0), `c * w` of a shape, `a +
//! b` of two shapes with at most one lobe between them, and `cond ? a : b`
//! of two shapes with the same lobe count. Everything else (closure locals,
//! loads of `Ci`, arguments, struct fields, array elements, call results,
//! sums with two lobes) is a closure in memory and takes the general path:
//! the shape operand is written to a stack slot ([`Lower::materialize`])
//! and the shims (`nimbus_closure_scale`/`_add`, which call
//! `ClosureValue`'s methods) do the work.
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

use cranelift_codegen::ir::condcodes::FloatCC;
use cranelift_codegen::ir::{InstBuilder, Value, types};
use cranelift_frontend::Variable;
use nimbus_lang::closure::{ClosureValue, Lobe, MAX_LOBES, limits, phase};
use nimbus_lang::ir::{ClosureKind, Expression, Function, Handle, Literal};
use nimbus_lang::types::Type;

use super::{Lower, Rv, mem};
use crate::JitError;

/// A closure value of known shape: SSA values for its coefficients.
#[derive(Copy, Clone, Debug)]
pub(super) struct Shape {
    pub emission: [Value; 3],
    pub sigma_a: [Value; 3],
    pub diffuse: [Value; 3],
    /// The one lobe.
    pub lobe: Option<ShapeLobe>,
}

/// The lobe of a [`Shape`]: sigma_s, the phase kind (`i32`) and the two
/// phase parameters.
#[derive(Copy, Clone, Debug)]
pub(super) struct ShapeLobe {
    pub sigma_s: [Value; 3],
    pub kind: Value,
    pub g: Value,
    pub param: Value,
}

impl Shape {
    fn lobes(&self) -> u8 {
        self.lobe.is_some() as u8
    }

    /// Every float of the value that can be non-zero (the statically
    /// absent lobes are zero), in the order the non-finite count reads
    /// them.
    pub fn floats(&self) -> Vec<Value> {
        let mut v = Vec::with_capacity(14);
        v.extend(self.emission);
        v.extend(self.sigma_a);
        v.extend(self.diffuse);
        if let Some(l) = self.lobe {
            v.extend(l.sigma_s);
            v.push(l.g);
            v.push(l.param);
        }
        v
    }
}

/// A coerced argument of a closure primitive.
#[derive(Copy, Clone, Debug)]
pub(super) enum PrimArg {
    F(Value),
    T([Value; 3]),
}

/// The variables of an emitted shape expression.
#[derive(Copy, Clone, Debug)]
pub(super) struct ShapeVars {
    pub coeffs: [Variable; 9],
    /// sigma_s[3], kind, g, param.
    pub lobe: Option<[Variable; 6]>,
}

/// For each expression of `f`: its number of lobes if it is a closure of
/// static shape (see the module docs), else `None`. Operands come earlier
/// in the arena, so one forward pass suffices; an out-of-order operand
/// (invalid IR, rejected later) just has no shape.
pub(super) fn static_lobes(f: &Function) -> Vec<Option<u8>> {
    let mut out: Vec<Option<u8>> = Vec::with_capacity(f.expressions.len());
    for (h, e) in f.expressions.iter() {
        let get = |o: &Handle<Expression>, out: &Vec<Option<u8>>| -> Option<u8> {
            if *o < h { out.get(o.index()).copied().flatten() } else { None }
        };
        let closure_ty = f.expr_types.get(h.index()) == Some(&Type::CLOSURE);
        let s = match e {
            _ if !closure_ty => None,
            Expression::Closure { kind, .. } => Some(match kind {
                ClosureKind::Emission
                | ClosureKind::Absorption
                | ClosureKind::Diffuse
                | ClosureKind::Transparent => 0,
                ClosureKind::HenyeyGreenstein
                | ClosureKind::Isotropic
                | ClosureKind::AnisotropicVdf
                | ClosureKind::Rayleigh
                | ClosureKind::Draine
                | ClosureKind::FournierForand
                | ClosureKind::MediumVdf => 1,
            }),
            Expression::Literal(Literal::NullClosure) => Some(0),
            Expression::ClosureMul { closure, .. } => get(closure, &out),
            Expression::ClosureAdd { left, right } => match (get(left, &out), get(right, &out)) {
                (Some(a), Some(b)) if a + b <= 1 => Some(a + b),
                _ => None,
            },
            Expression::Select { accept, reject, .. } => match (get(accept, &out), get(reject, &out)) {
                (Some(a), Some(b)) if a == b => Some(a),
                _ => None,
            },
            _ => None,
        };
        out.push(s);
    }
    out
}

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
    fn consts3(&mut self, x: f32) -> [Value; 3] {
        let v = self.b.ins().f32const(x);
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
        let lo = self.b.ins().f32const(lo);
        let hi = self.b.ins().f32const(hi);
        let below = self.b.ins().fcmp(FloatCC::LessThan, x, lo);
        let y = self.b.ins().select(below, lo, x);
        let above = self.b.ins().fcmp(FloatCC::GreaterThan, y, hi);
        let y = self.b.ins().select(above, hi, y);
        let is_nan = self.b.ins().fcmp(FloatCC::Unordered, x, x);
        let nan = self.b.ins().f32const(nan);
        self.b.ins().select(is_nan, nan, y)
    }

    /// A lobe of weight 1 with phase `kind` and parameters `g`, `param`.
    fn unit_lobe(&mut self, kind: u32, g: Value, param: Value) -> ShapeLobe {
        let one = self.consts3(1.0);
        let kind = self.b.ins().iconst(types::I32, kind as i64);
        ShapeLobe { sigma_s: one, kind, g, param }
    }

    /// A closure primitive with weight 1. `args` are its (coerced)
    /// arguments, floats and triples as the primitive takes them.
    pub(super) fn primitive_shape(&mut self, kind: ClosureKind, args: &[PrimArg]) -> Result<Shape, JitError> {
        let mut s = self.null_shape();
        let bad = || JitError::InvalidIr(format!("{} needs more arguments", kind.name()));
        let f = |i: usize| match args.get(i) {
            Some(PrimArg::F(x)) => Ok(*x),
            _ => Err(bad()),
        };
        let t = |i: usize| match args.get(i) {
            Some(PrimArg::T(x)) => Ok(*x),
            _ => Err(bad()),
        };
        let zero = self.b.ins().f32const(0.0);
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
                let b = self.b.ins().fabs(f(0)?);
                let b = self.clamp_param(b, limits::FF_B);
                let ior = self.clamp_param(f(1)?, limits::FF_IOR);
                s.lobe = Some(self.unit_lobe(phase::FOURNIER_FORAND, b, ior));
            }
            ClosureKind::AnisotropicVdf => {
                let (a, e) = (t(0)?, t(1)?);
                let g = self.clamp_param(f(2)?, limits::G);
                let sigma_s = [0, 1, 2].map(|k| self.b.ins().fmul(a[k], e[k]));
                s.sigma_a = [0, 1, 2].map(|k| self.b.ins().fsub(e[k], sigma_s[k]));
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
                    let neg = self.b.ins().fsub(zero, ln);
                    let sigma_t = self.b.ins().fdiv(neg, depth);
                    sigma_s[k] = self.b.ins().fmul(a, sigma_t);
                    sigma_a[k] = self.b.ins().fsub(sigma_t, sigma_s[k]);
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
    pub(super) fn scaled_shape(&mut self, c: Shape, w: [Value; 3]) -> Shape {
        let mut m = |x: [Value; 3]| [0, 1, 2].map(|k| self.b.ins().fmul(x[k], w[k]));
        Shape {
            emission: m(c.emission),
            sigma_a: m(c.sigma_a),
            diffuse: m(c.diffuse),
            lobe: c.lobe.map(|l| ShapeLobe { sigma_s: m(l.sigma_s), ..l }),
        }
    }

    /// `a + b` (`ClosureValue::added`) for shapes with at most one lobe
    /// between them.
    pub(super) fn added_shape(&mut self, a: Shape, b: Shape) -> Result<Shape, JitError> {
        if a.lobes() + b.lobes() > 1 {
            return Err(JitError::Codegen("a shape sum with two lobes".into()));
        }
        let mut add = |x: [Value; 3], y: [Value; 3]| [0, 1, 2].map(|k| self.b.ins().fadd(x[k], y[k]));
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
            (Some(la), Some(lb)) => Some(self.b.ins().select(c, la.kind, lb.kind)),
            _ => None,
        };
        let mut sel = |x: [Value; 3], y: [Value; 3]| [0, 1, 2].map(|k| self.b.ins().select(c, x[k], y[k]));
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
        let n = self.b.ins().iconst(types::I32, s.lobes() as i64);
        self.store_shape_counted(addr, s, n);
    }

    /// As [`Self::store_shape`] with `lobe_count` the value `n` (0 or the
    /// static count; a deferred `Ci` is 0 until its store runs, with every
    /// coefficient zero).
    pub(super) fn store_shape_counted(&mut self, addr: Value, s: Shape, n: Value) {
        use offsets::*;
        for (base, t) in [(EMISSION, s.emission), (SIGMA_A, s.sigma_a), (DIFFUSE, s.diffuse)] {
            for (k, x) in t.into_iter().enumerate() {
                self.b.ins().store(mem(), x, addr, base + 4 * k as i32);
            }
        }
        self.b.ins().store(mem(), n, addr, LOBE_COUNT);
        // Unused lobes: 8-byte zero stores (4-byte aligned memory).
        let zero = self.b.ins().iconst(types::I64, 0);
        let wide = cranelift_codegen::ir::MemFlagsData::new().with_notrap();
        for l in 0..MAX_LOBES as i32 {
            let at = LOBES + l * LOBE_SIZE;
            match s.lobe {
                Some(lobe) if l == 0 => {
                    for (k, x) in lobe.sigma_s.into_iter().enumerate() {
                        self.b.ins().store(mem(), x, addr, at + SIGMA_S + 4 * k as i32);
                    }
                    self.b.ins().store(mem(), lobe.g, addr, at + G);
                    self.b.ins().store(mem(), lobe.kind, addr, at + KIND);
                    self.b.ins().store(mem(), lobe.param, addr, at + PARAM);
                }
                _ => {
                    for w in 0..LOBE_SIZE / 8 {
                        self.b.ins().store(wide, zero, addr, at + 8 * w);
                    }
                }
            }
        }
    }

    /// A closure value in memory: a shape is written to a fresh stack slot
    /// (for the general, shim-based path); memory passes through.
    pub(super) fn materialize(&mut self, v: Rv) -> Result<Value, JitError> {
        match v {
            Rv::C(s) => {
                let a = self.temp(std::mem::size_of::<ClosureValue>() as u32);
                self.store_shape(a, s);
                Ok(a)
            }
            Rv::M(a) => Ok(a),
            _ => Err(JitError::InvalidIr("expected a closure value".into())),
        }
    }

    /// `m + s` for `m` in memory and a shape `s` without lobes, written to
    /// `dst`: `ClosureValue::added` copies `m` and adds the three colour
    /// components; with no lobe on the right, `m`'s lobes are unchanged.
    /// (A lobe on the right needs the run-time merge: the shim.)
    pub(super) fn add_mem_shape0(&mut self, m: Value, s: Shape, dst: Value) {
        use offsets::*;
        debug_assert!(s.lobe.is_none());
        // All loads before any store: `dst` may alias `m`.
        let mut sums = Vec::with_capacity(9);
        for (base, t) in [(EMISSION, s.emission), (SIGMA_A, s.sigma_a), (DIFFUSE, s.diffuse)] {
            for (k, y) in t.into_iter().enumerate() {
                let x = self.b.ins().load(types::F32, mem(), m, base + 4 * k as i32);
                sums.push((base + 4 * k as i32, self.b.ins().fadd(x, y)));
            }
        }
        let size = std::mem::size_of::<ClosureValue>() as i32;
        let rest: Vec<(i32, Value)> =
            (LOBE_COUNT..size).step_by(4).map(|o| (o, self.b.ins().load(types::I32, mem(), m, o))).collect();
        for (o, v) in sums.into_iter().chain(rest) {
            self.b.ins().store(mem(), v, dst, o);
        }
    }

    pub(super) fn shape_vars(&mut self, lobes: u8) -> ShapeVars {
        let coeffs = [(); 9].map(|_| self.b.declare_var(types::F32));
        let lobe = (lobes > 0).then(|| {
            [0, 1, 2, 3, 4, 5].map(|i| self.b.declare_var(if i == 3 { types::I32 } else { types::F32 }))
        });
        ShapeVars { coeffs, lobe }
    }

    pub(super) fn def_shape(&mut self, vars: ShapeVars, s: Shape) -> Result<(), JitError> {
        let coeffs = s.emission.into_iter().chain(s.sigma_a).chain(s.diffuse);
        for (var, x) in vars.coeffs.into_iter().zip(coeffs) {
            self.b.def_var(var, x);
        }
        match (vars.lobe, s.lobe) {
            (None, None) => {}
            (Some(vars), Some(l)) => {
                let [s0, s1, s2] = l.sigma_s;
                for (var, x) in vars.into_iter().zip([s0, s1, s2, l.kind, l.g, l.param]) {
                    self.b.def_var(var, x);
                }
            }
            _ => return Err(JitError::InvalidIr("a closure of the wrong shape".into())),
        }
        Ok(())
    }

    pub(super) fn use_shape(&mut self, vars: ShapeVars) -> Shape {
        let c = vars.coeffs.map(|v| self.b.use_var(v));
        Shape {
            emission: [c[0], c[1], c[2]],
            sigma_a: [c[3], c[4], c[5]],
            diffuse: [c[6], c[7], c[8]],
            lobe: vars.lobe.map(|v| {
                let x = v.map(|var| self.b.use_var(var));
                ShapeLobe { sigma_s: [x[0], x[1], x[2]], kind: x[3], g: x[4], param: x[5] }
            }),
        }
    }
}
