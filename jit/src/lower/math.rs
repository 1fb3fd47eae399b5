//! Builtins lowered inline: the component-wise math of `builtins::lookup`
//! (`sqrt`, `floor`, `mix`, `smoothstep`, ...; `min`/`max`/`clamp` with
//! Rust's NaN and signed-zero behaviour, as the interpreter computes them),
//! their integer forms, the geometric ones (`dot`, `cross`, `length`,
//! `normalize`, `luminance`, ...), and the two with output arguments,
//! `sincos` and `getmatrix`. Each is bit-identical to the interpreter
//! (`tests/builtins_diff.rs` checks edge values).
//!
//! Imports `function` of `lower/`.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{self as clif, InstBuilder, Value, types};
use nimbus_lang::ir::{Expression, Handle, Literal};
use nimbus_lang::types::Type;

use super::function::{Lower, Lowered, Repr, mem, repr};
use crate::builtins::{self, How, Inline};
use crate::error::JitError;

impl Lower<'_, '_, '_> {
    /// Builtins with output arguments the JIT implements: `sincos` and
    /// `getmatrix`. `Some(())` when `name` was lowered here.
    pub(super) fn output_builtin(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        result: Option<Handle<Expression>>,
    ) -> Result<Option<()>, JitError> {
        match (name, args) {
            ("sincos", [x, s, c]) if self.is_pointer(*s)? && self.is_pointer(*c)? => {
                let (xt, st, ct) = (self.ty(*x)?, self.ty(*s)?, self.ty(*c)?);
                let lanes = match (repr(xt)?, repr(st)?, repr(ct)?) {
                    (Repr::Float, Repr::Float, Repr::Float) => 1,
                    (Repr::Triple, Repr::Triple, Repr::Triple) => 3,
                    _ => return Err(JitError::Unsupported(format!("sincos({xt}, {st}, {ct})"))),
                };
                let xv = self.value(*x)?;
                let sp = self.pointer(*s)?;
                let cp = self.pointer(*c)?;
                for k in 0..lanes {
                    let xk = match xv {
                        Lowered::Scalar(v) => v,
                        Lowered::Triple(t) => t[k],
                        Lowered::Memory(_) | Lowered::Closure(_) => {
                            return Err(JitError::InvalidIr("sincos of memory".into()));
                        }
                    };
                    let sk = self.builder.ins().iadd_imm_s(sp, 4 * k as i64);
                    let ck = self.builder.ins().iadd_imm_s(cp, 4 * k as i64);
                    self.call_shim("nimbus_sincos", &[xk, sk, ck])?;
                }
                Ok(Some(()))
            }
            ("getmatrix", [from, to, m]) if self.is_pointer(*m)? => {
                let space = |this: &Self, h: Handle<Expression>| -> Result<String, JitError> {
                    match this.expr(h)? {
                        Expression::Literal(Literal::String(s)) => Ok(s.clone()),
                        _ => Err(JitError::Unsupported(
                            "getmatrix with a space name that is not a constant".into(),
                        )),
                    }
                };
                let (a, b) = (space(self, *from)?, space(self, *to)?);
                let mp = self.pointer(*m)?;
                let known = match (
                    nimbus_lang::interp::transform_space_matrix(&a),
                    nimbus_lang::interp::transform_space_matrix(&b),
                ) {
                    (Some(a), Some(b)) => {
                        let mat = nimbus_lang::interp::mat_mul(&a, &nimbus_lang::interp::mat_inverse(&b));
                        for (i, x) in mat.iter().enumerate() {
                            let v = self.builder.ins().f32const(*x);
                            self.builder.ins().store(mem(), v, mp, 4 * i as i32);
                        }
                        1
                    }
                    _ => 0,
                };
                if let Some(r) = result {
                    let v = self.builder.ins().iconst(types::I32, known);
                    self.set_value(r, Lowered::Scalar(v))?;
                }
                Ok(Some(()))
            }
            _ => Ok(None),
        }
    }

    pub(super) fn builtin(
        &mut self,
        name: &'static str,
        args: &[(Lowered, Type)],
        rty: Type,
    ) -> Result<Lowered, JitError> {
        let how = builtins::lookup(name, args.len()).ok_or_else(|| {
            JitError::Unsupported(format!("builtin `{name}` with {} arguments", args.len()))
        })?;
        let geometric = matches!(
            how,
            How::Inline(
                Inline::Dot
                    | Inline::Cross
                    | Inline::Length
                    | Inline::Distance
                    | Inline::Normalize
                    | Inline::Luminance
            )
        );
        if geometric {
            return self.geometric(how, args, rty);
        }
        // Integer forms of abs/min/max/clamp keep int semantics.
        if repr(rty)? == Repr::Int && args.iter().all(|(_, t)| repr(*t).ok() == Some(Repr::Int)) {
            let v: Vec<Value> = args.iter().map(|(v, _)| v.scalar()).collect::<Result<_, _>>()?;
            let how = match name {
                "min" => How::Inline(Inline::Min),
                "max" => How::Inline(Inline::Max),
                "clamp" => How::Inline(Inline::Clamp),
                "sign" => How::Inline(Inline::Sign),
                _ => how,
            };
            let r = match how {
                How::Inline(Inline::Abs) => {
                    let n = self.builder.ins().ineg(v[0]);
                    self.builder.ins().smax(v[0], n)
                }
                How::Inline(Inline::Min) => self.builder.ins().smin(v[0], v[1]),
                How::Inline(Inline::Max) => self.builder.ins().smax(v[0], v[1]),
                // min(x, hi) then max(.., lo), as OSL's stdosl.h.
                How::Inline(Inline::Clamp) => {
                    let hi = self.builder.ins().smin(v[0], v[2]);
                    self.builder.ins().smax(hi, v[1])
                }
                How::Inline(Inline::Sign) => {
                    let zero = self.builder.ins().iconst(types::I32, 0);
                    let one = self.builder.ins().iconst(types::I32, 1);
                    let m1 = self.builder.ins().iconst(types::I32, -1);
                    let pos = self.builder.ins().icmp_imm_s(IntCC::SignedGreaterThan, v[0], 0);
                    let neg = self.builder.ins().icmp_imm_s(IntCC::SignedLessThan, v[0], 0);
                    let s = self.builder.ins().select(neg, m1, zero);
                    self.builder.ins().select(pos, one, s)
                }
                _ => return Err(JitError::Unsupported(format!("builtin `{name}` on ints"))),
            };
            return Ok(Lowered::Scalar(r));
        }
        let lanes = if rty.is_triple() { 3 } else { 1 };
        if lanes == 1 && repr(rty)? != Repr::Float {
            return Err(JitError::Unsupported(format!("builtin `{name}` returning {rty}")));
        }
        let mut out = Vec::with_capacity(lanes);
        for k in 0..lanes {
            let mut xs = Vec::with_capacity(args.len());
            for (v, t) in args {
                xs.push(match (repr(*t)?, v) {
                    (Repr::Float, Lowered::Scalar(x)) => *x,
                    (Repr::Int, Lowered::Scalar(x)) => self.builder.ins().fcvt_from_sint(types::F32, *x),
                    (Repr::Triple, Lowered::Triple(t)) => t[k],
                    _ => return Err(JitError::Unsupported(format!("builtin `{name}` with a {t} argument"))),
                });
            }
            out.push(self.scalar_builtin(how, &xs)?);
        }
        Ok(if lanes == 3 { Lowered::Triple([out[0], out[1], out[2]]) } else { Lowered::Scalar(out[0]) })
    }

    fn scalar_builtin(&mut self, how: How, x: &[Value]) -> Result<Value, JitError> {
        let constant = |this: &mut Self, c: f32| this.builder.ins().f32const(c);
        Ok(match how {
            How::Shim("nimbus_pow", _) if self.const_f32(x[1]).is_some_and(|y| y == 0.0 || y == 1.0) => {
                self.pow_small(x[0], self.const_f32(x[1]) == Some(1.0))
            }
            How::Shim(sym, _) => {
                self.call_shim(sym, x)?.ok_or_else(|| JitError::Codegen(format!("{sym} returns nothing")))?
            }
            How::Inline(i) => match i {
                Inline::Sqrt => {
                    // OSL safe_sqrt: x >= 0 ? sqrt(x) : 0 (so NaN -> 0).
                    let z = constant(self, 0.0);
                    let ok = self.builder.ins().fcmp(FloatCC::GreaterThanOrEqual, x[0], z);
                    let s = self.builder.ins().sqrt(x[0]);
                    self.builder.ins().select(ok, s, z)
                }
                Inline::InverseSqrt => {
                    let z = constant(self, 0.0);
                    let one = constant(self, 1.0);
                    let pos = self.builder.ins().fcmp(FloatCC::GreaterThan, x[0], z);
                    let s = self.builder.ins().sqrt(x[0]);
                    let r = self.builder.ins().fdiv(one, s);
                    self.builder.ins().select(pos, r, z)
                }
                Inline::Floor => self.builder.ins().floor(x[0]),
                Inline::Ceil => self.builder.ins().ceil(x[0]),
                Inline::Trunc => self.builder.ins().trunc(x[0]),
                Inline::Abs => self.builder.ins().fabs(x[0]),
                Inline::Radians => {
                    let c = constant(self, std::f32::consts::PI / 180.0);
                    self.builder.ins().fmul(x[0], c)
                }
                Inline::Degrees => {
                    let c = constant(self, 180.0 / std::f32::consts::PI);
                    self.builder.ins().fmul(x[0], c)
                }
                Inline::Min => self.rust_min(x[0], x[1]),
                Inline::Max => self.rust_max(x[0], x[1]),
                Inline::Clamp => self.rust_clamp(x[0], x[1], x[2]),
                Inline::Mix => {
                    // math::mix: x * (1 - a) + y * a.
                    let one = constant(self, 1.0);
                    let oma = self.builder.ins().fsub(one, x[2]);
                    let p = self.builder.ins().fmul(x[0], oma);
                    let q = self.builder.ins().fmul(x[1], x[2]);
                    self.builder.ins().fadd(p, q)
                }
                Inline::Step => self.step(x[0], x[1]),
                Inline::Smoothstep => {
                    // math::smoothstep(e0, e1, x): x < e0 -> 0, x >= e1 ->
                    // 1, else (3 - 2t) t^2 with t = (x - e0) / (e1 - e0)
                    // (computed always, selected only in range).
                    let (e0, e1, v) = (x[0], x[1], x[2]);
                    let num = self.builder.ins().fsub(v, e0);
                    let den = self.builder.ins().fsub(e1, e0);
                    let t = self.builder.ins().fdiv(num, den);
                    let (two, three) = (constant(self, 2.0), constant(self, 3.0));
                    let tt = self.builder.ins().fmul(two, t);
                    let a = self.builder.ins().fsub(three, tt);
                    let t2 = self.builder.ins().fmul(t, t);
                    let poly = self.builder.ins().fmul(a, t2);
                    let (zero, one) = (constant(self, 0.0), constant(self, 1.0));
                    let ge = self.builder.ins().fcmp(FloatCC::GreaterThanOrEqual, v, e1);
                    let r = self.builder.ins().select(ge, one, poly);
                    let lt = self.builder.ins().fcmp(FloatCC::LessThan, v, e0);
                    self.builder.ins().select(lt, zero, r)
                }
                Inline::Linearstep => {
                    // math::linearstep(e0, e1, x): e0 != e1 (true for NaN)
                    // -> div(clamp(x, e0, e1) - e0, e1 - e0) with div's
                    // zero for a zero divisor, else step(e0, x).
                    let (e0, e1, v) = (x[0], x[1], x[2]);
                    let xc = self.rust_clamp(v, e0, e1);
                    let num = self.builder.ins().fsub(xc, e0);
                    let den = self.builder.ins().fsub(e1, e0);
                    let zero = constant(self, 0.0);
                    let q = self.builder.ins().fdiv(num, den);
                    let den0 = self.builder.ins().fcmp(FloatCC::Equal, den, zero);
                    let ramp = self.builder.ins().select(den0, zero, q);
                    let st = self.step(e0, v);
                    let ne = self.builder.ins().fcmp(FloatCC::NotEqual, e0, e1);
                    self.builder.ins().select(ne, ramp, st)
                }
                _ => return Err(JitError::Codegen(format!("{i:?} is not component-wise"))),
            },
        })
    }

    /// Rust's `a.min(b)` as the interpreter computes it on x86-64 (LLVM's
    /// `minnum` lowering: `minss` with the NaN fix-up): `b` if `a` is NaN
    /// or `b < a`, else `a` (so a NaN `b` gives `a`, and of `+0`/`-0` the
    /// first operand wins). `tests/builtins_diff.rs` checks every pair of
    /// edge values against the interpreter.
    fn rust_min(&mut self, a: Value, b: Value) -> Value {
        if self.const_f32(b).is_some_and(|c| !c.is_nan()) {
            // `b` is not NaN: "a is NaN or b < a" is one unordered compare
            // (two instructions instead of four, for `clamp`'s constant
            // bounds).
            let c = self.builder.ins().fcmp(FloatCC::UnorderedOrGreaterThan, a, b);
            return self.builder.ins().select(c, b, a);
        }
        let lt = self.builder.ins().fcmp(FloatCC::LessThan, b, a);
        let r = self.builder.ins().select(lt, b, a);
        let nan = self.builder.ins().fcmp(FloatCC::Unordered, a, a);
        self.builder.ins().select(nan, b, r)
    }

    /// Rust's `a.max(b)`, as [`Self::rust_min`] with `b > a`.
    fn rust_max(&mut self, a: Value, b: Value) -> Value {
        if self.const_f32(b).is_some_and(|c| !c.is_nan()) {
            let c = self.builder.ins().fcmp(FloatCC::UnorderedOrLessThan, a, b);
            return self.builder.ins().select(c, b, a);
        }
        let gt = self.builder.ins().fcmp(FloatCC::GreaterThan, b, a);
        let r = self.builder.ins().select(gt, b, a);
        let nan = self.builder.ins().fcmp(FloatCC::Unordered, a, a);
        self.builder.ins().select(nan, b, r)
    }

    /// The constant `v` is, if it is an `f32const` of this function.
    pub(super) fn const_f32(&self, v: Value) -> Option<f32> {
        let dfg = &self.builder.func.dfg;
        match dfg.value_def(v) {
            clif::ValueDef::Result(inst, 0) => match dfg.insts[inst] {
                clif::InstructionData::UnaryIeee32 { opcode: clif::Opcode::F32const, imm } => {
                    Some(f32::from_bits(imm.bits()))
                }
                _ => None,
            },
            _ => None,
        }
    }

    /// `math::pow(x, y)` for a constant `y` of 0 or 1 (`one`), inline:
    /// `pow(x, 0) = 1`; `pow(x, 1)` is `0` for `x == 0` (either sign),
    /// else `x.powf(1) = x` (exact, NaN included) clamped to the finite
    /// range as `math::pow` clamps every result. Bit-identical to the
    /// shim; a gamma or bias of 1 (a default) costs no call.
    fn pow_small(&mut self, x: Value, one: bool) -> Value {
        if !one {
            return self.builder.ins().f32const(1.0);
        }
        let (lo, hi) = (self.builder.ins().f32const(-f32::MAX), self.builder.ins().f32const(f32::MAX));
        let below = self.builder.ins().fcmp(FloatCC::LessThan, x, lo);
        let r = self.builder.ins().select(below, lo, x);
        let above = self.builder.ins().fcmp(FloatCC::GreaterThan, r, hi);
        let r = self.builder.ins().select(above, hi, r);
        let zero = self.builder.ins().f32const(0.0);
        let is_zero = self.builder.ins().fcmp(FloatCC::Equal, x, zero);
        self.builder.ins().select(is_zero, zero, r)
    }

    /// `math::clamp(x, lo, hi) = x.min(hi).max(lo)`.
    fn rust_clamp(&mut self, x: Value, lo: Value, hi: Value) -> Value {
        let m = self.rust_min(x, hi);
        self.rust_max(m, lo)
    }

    /// `math::step(edge, x)`: 0 if `x < edge`, else 1 (so NaN gives 1).
    fn step(&mut self, edge: Value, x: Value) -> Value {
        let lt = self.builder.ins().fcmp(FloatCC::LessThan, x, edge);
        let zero = self.builder.ins().f32const(0.0);
        let one = self.builder.ins().f32const(1.0);
        self.builder.ins().select(lt, zero, one)
    }

    fn dot3(&mut self, a: [Value; 3], b: [Value; 3]) -> Value {
        let x = self.builder.ins().fmul(a[0], b[0]);
        let y = self.builder.ins().fmul(a[1], b[1]);
        let z = self.builder.ins().fmul(a[2], b[2]);
        let s = self.builder.ins().fadd(x, y);
        self.builder.ins().fadd(s, z)
    }

    fn geometric(&mut self, how: How, args: &[(Lowered, Type)], rty: Type) -> Result<Lowered, JitError> {
        let mut t = Vec::new();
        for (v, ty) in args {
            t.push(self.coerce(*v, *ty, Type::VECTOR)?.triple()?);
        }
        let r = match how {
            How::Inline(Inline::Dot) => Lowered::Scalar(self.dot3(t[0], t[1])),
            How::Inline(Inline::Length) => {
                let d = self.dot3(t[0], t[0]);
                Lowered::Scalar(self.builder.ins().sqrt(d))
            }
            How::Inline(Inline::Distance) => {
                let d = [0, 1, 2].map(|k| self.builder.ins().fsub(t[0][k], t[1][k]));
                let s = self.dot3(d, d);
                Lowered::Scalar(self.builder.ins().sqrt(s))
            }
            How::Inline(Inline::Normalize) => {
                // A zero vector normalizes to zero (OSL).
                let d = self.dot3(t[0], t[0]);
                let len = self.builder.ins().sqrt(d);
                let z = self.builder.ins().f32const(0.0);
                let is0 = self.builder.ins().fcmp(FloatCC::Equal, len, z);
                Lowered::Triple([0, 1, 2].map(|k| {
                    let q = self.builder.ins().fdiv(t[0][k], len);
                    self.builder.ins().select(is0, z, q)
                }))
            }
            How::Inline(Inline::Cross) => {
                let (a, b) = (t[0], t[1]);
                let m = |this: &mut Self, i: usize, j: usize| {
                    let p = this.builder.ins().fmul(a[i], b[j]);
                    let q = this.builder.ins().fmul(a[j], b[i]);
                    this.builder.ins().fsub(p, q)
                };
                Lowered::Triple([m(self, 1, 2), m(self, 2, 0), m(self, 0, 1)])
            }
            How::Inline(Inline::Luminance) => {
                // The library's weights (OSL's, from the Rec.709
                // chromaticities), as compile-time constants.
                let w =
                    nimbus_lang::library::color::luminance_weights().map(|c| self.builder.ins().f32const(c));
                Lowered::Scalar(self.dot3(t[0], w))
            }
            _ => return Err(JitError::Codegen("not a geometric builtin".into())),
        };
        let want = if rty.is_triple() { Repr::Triple } else { repr(rty)? };
        let got = if matches!(r, Lowered::Triple(_)) { Repr::Triple } else { Repr::Float };
        if want != got {
            return Err(JitError::InvalidIr(format!("builtin result recorded as {rty}")));
        }
        Ok(r)
    }
}
