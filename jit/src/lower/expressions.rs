//! Lowering of computed expressions ([`Lower::compute`], run by an `Emit`):
//! loads, accesses on values, unary and binary arithmetic (ints, floats,
//! triples component-wise, matrices), comparisons, selects, conversions
//! and coercions, composition of triples, arrays, matrices and structs, and
//! the dispatch of builtin and closure expressions.
//!
//! What generated code may not do (`lib.rs`) is kept here: integer division
//! and remainder by zero give 0 and `INT_MIN / -1` wraps; float division by
//! zero gives 0; float-to-int conversion saturates.
//!
//! Imports `function` and `calls` of `lower/`.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, Value, types};
use nimbus_lang::ir::{BinaryOp, Expression, Handle, UnaryOp};
use nimbus_lang::types::{BaseType, Type};

use super::calls::builtin_name;
use super::function::{Lower, Lowered, Repr, Storage, mem, repr};
use crate::abi;
use crate::error::JitError;

impl Lower<'_, '_, '_> {
    /// Computes an emitted expression. `dst` is the expression's own slot
    /// for in-memory types.
    pub(super) fn compute(&mut self, h: Handle<Expression>, dst: Option<Value>) -> Result<Lowered, JitError> {
        let ty = self.ty(h)?;
        let e = self.expr(h)?;
        // Operands come earlier in the arena (the validator's invariant;
        // checked here because it is what makes evaluation order sound).
        let check = |o: Handle<Expression>| {
            if o < h {
                Ok(())
            } else {
                Err(JitError::InvalidIr(format!("expression {h:?} uses a later operand")))
            }
        };
        match e {
            Expression::Load { pointer } => {
                check(*pointer)?;
                if let Some(slot) = self.promoted_local(*pointer)? {
                    return Ok(match slot {
                        Storage::Scalar(v) => Lowered::Scalar(self.builder.use_var(v)),
                        Storage::Triple(v) => Lowered::Triple(v.map(|v| self.builder.use_var(v))),
                        Storage::Memory(_) | Storage::Closure(_) => {
                            return Err(JitError::InvalidIr("promoted local in memory".into()));
                        }
                    });
                }
                let p = self.pointer(*pointer)?;
                self.load(p, ty, dst)
            }
            Expression::Access { base, index } => {
                check(*base)?;
                check(*index)?;
                let bty = self.ty(*base)?;
                if bty.is_triple() {
                    let t = self.value(*base)?.triple()?;
                    let i = self.value(*index)?.scalar()?;
                    let i = self.clamp_index(i, 3);
                    let is1 = self.builder.ins().icmp_imm_s(IntCC::Equal, i, 1);
                    let is2 = self.builder.ins().icmp_imm_s(IntCC::Equal, i, 2);
                    let a = self.builder.ins().select(is1, t[1], t[0]);
                    return Ok(Lowered::Scalar(self.builder.ins().select(is2, t[2], a)));
                }
                self.value_access(h, ty, dst)
            }
            Expression::AccessIndex { base, index } => {
                check(*base)?;
                let bty = self.ty(*base)?;
                if bty.is_triple() {
                    let t = self.value(*base)?.triple()?;
                    return t
                        .get(*index as usize)
                        .map(|v| Lowered::Scalar(*v))
                        .ok_or_else(|| JitError::InvalidIr("component index out of range".into()));
                }
                self.value_access(h, ty, dst)
            }
            Expression::AccessMatrix { base, .. } => {
                check(*base)?;
                self.value_access(h, ty, dst)
            }
            Expression::Unary { op, operand } => {
                check(*operand)?;
                let v = self.value(*operand)?;
                let oty = self.ty(*operand)?;
                self.unary(*op, v, oty, dst)
            }
            Expression::Binary { op, left, right } => {
                check(*left)?;
                check(*right)?;
                let a = self.value(*left)?;
                let b = self.value(*right)?;
                let (lt, rt) = (self.ty(*left)?, self.ty(*right)?);
                self.binary(*op, a, lt, b, rt, dst)
            }
            Expression::Select { condition, accept, reject } => {
                check(*condition)?;
                check(*accept)?;
                check(*reject)?;
                let cty = self.ty(*condition)?;
                let c = self.value(*condition)?;
                let c = self.truth(c, cty)?;
                let a = self.value(*accept)?;
                let r = self.value(*reject)?;
                let aty = self.ty(*accept)?;
                let a = self.coerce(a, aty, ty)?;
                let rty = self.ty(*reject)?;
                let r = self.coerce(r, rty, ty)?;
                Ok(match (a, r) {
                    (Lowered::Scalar(a), Lowered::Scalar(r)) => {
                        Lowered::Scalar(self.builder.ins().select(c, a, r))
                    }
                    (Lowered::Triple(a), Lowered::Triple(r)) => {
                        Lowered::Triple([0, 1, 2].map(|k| self.builder.ins().select(c, a[k], r[k])))
                    }
                    (Lowered::Closure(a), Lowered::Closure(r)) if a.lobe.is_some() == r.lobe.is_some() => {
                        Lowered::Closure(self.select_shape(c, a, r)?)
                    }
                    (
                        a @ (Lowered::Memory(_) | Lowered::Closure(_)),
                        r @ (Lowered::Memory(_) | Lowered::Closure(_)),
                    ) => {
                        let (a, r) = (self.materialize(a)?, self.materialize(r)?);
                        let src = self.builder.ins().select(c, a, r);
                        let size = self.size(ty)?;
                        let dst =
                            dst.ok_or_else(|| JitError::InvalidIr("select without a destination".into()))?;
                        self.copy(dst, src, size);
                        Lowered::Memory(dst)
                    }
                    _ => return Err(JitError::InvalidIr("select of mismatched values".into())),
                })
            }
            Expression::Convert { operand, to } => {
                check(*operand)?;
                let v = self.value(*operand)?;
                let from = self.ty(*operand)?;
                if *to != ty {
                    return Err(JitError::InvalidIr(format!("convert to {to} recorded with type {ty}")));
                }
                self.convert(v, from, *to, dst)
            }
            Expression::Compose { components } => {
                for c in components {
                    check(*c)?;
                }
                self.compose(components, ty, dst)
            }
            Expression::Builtin { func, args } => {
                let name = builtin_name(*func)?;
                for a in args {
                    check(*a)?;
                }
                if !self.fast_builtin(name, args, Some(ty))? {
                    if let Some(v) = self.direct_builtin(name, args, ty)? {
                        return Ok(v);
                    }
                    return self.generic_builtin(name, args, ty);
                }
                let mut vals = Vec::with_capacity(args.len());
                for a in args {
                    vals.push((self.value(*a)?, self.ty(*a)?));
                }
                self.builtin(name, &vals, ty)
            }
            Expression::Closure { kind, args } => {
                for a in args {
                    check(*a)?;
                }
                self.closure(*kind, args)
            }
            Expression::ClosureMul { closure, weight } => {
                check(*closure)?;
                check(*weight)?;
                self.closure_mul(*closure, *weight, dst)
            }
            Expression::ClosureAdd { left, right } => {
                check(*left)?;
                check(*right)?;
                self.closure_add(*left, *right, dst)
            }
            Expression::Literal(_)
            | Expression::Local(_)
            | Expression::Argument(_)
            | Expression::Global(_)
            | Expression::CallResult => {
                Err(JitError::InvalidIr(format!("expression {h:?} is never emitted")))
            }
        }
    }

    /// The truth of a condition: non-zero (NaN is true, as in C).
    pub(super) fn truth(&mut self, v: Lowered, ty: Type) -> Result<Value, JitError> {
        Ok(match (repr(ty)?, v) {
            (Repr::Int, Lowered::Scalar(x)) => self.builder.ins().icmp_imm_s(IntCC::NotEqual, x, 0),
            (Repr::Float, Lowered::Scalar(x)) => {
                let z = self.builder.ins().f32const(0.0);
                self.builder.ins().fcmp(FloatCC::NotEqual, x, z)
            }
            (Repr::Triple, Lowered::Triple(t)) => {
                let z = self.builder.ins().f32const(0.0);
                let c = t.map(|x| self.builder.ins().fcmp(FloatCC::NotEqual, x, z));
                let a = self.builder.ins().bor(c[0], c[1]);
                self.builder.ins().bor(a, c[2])
            }
            _ => return Err(JitError::InvalidIr(format!("a condition of type {ty}"))),
        })
    }

    /// Implicit conversions a value may need where the IR stores or passes
    /// it (int->float, float->triple); identical shapes pass through.
    pub(super) fn coerce(&mut self, v: Lowered, from: Type, to: Type) -> Result<Lowered, JitError> {
        if from == to
            || (from.array == to.array
                && repr(from)? == repr(to)?
                && (from.base == to.base || from.base.is_triple()))
        {
            return Ok(v);
        }
        match (repr(from)?, repr(to)?) {
            (Repr::Int, Repr::Float) | (Repr::Int | Repr::Float, Repr::Triple) => {
                self.convert(v, from, to, None)
            }
            _ => Err(JitError::InvalidIr(format!("a {from} value where a {to} is expected"))),
        }
    }

    fn convert(&mut self, v: Lowered, from: Type, to: Type, dst: Option<Value>) -> Result<Lowered, JitError> {
        let rf = repr(from)?;
        let rt = repr(to)?;
        let as_float = |this: &mut Self, x: Value| {
            if rf == Repr::Int { this.builder.ins().fcvt_from_sint(types::F32, x) } else { x }
        };
        Ok(match (rf, rt) {
            _ if from == to => v,
            (Repr::Int, Repr::Float) => Lowered::Scalar(as_float(self, v.scalar()?)),
            // Truncation toward zero; NaN gives 0 and out-of-range values
            // saturate (Rust's `as`), never a trap.
            (Repr::Float, Repr::Int) if to.base == BaseType::Int => {
                Lowered::Scalar(self.builder.ins().fcvt_to_sint_sat(types::I32, v.scalar()?))
            }
            (Repr::Int | Repr::Float, Repr::Triple) => {
                let x = as_float(self, v.scalar()?);
                Lowered::Triple([x; 3])
            }
            (Repr::Triple, Repr::Triple) => v,
            (Repr::Int | Repr::Float, Repr::Memory) if to == Type::MATRIX => {
                let x = as_float(self, v.scalar()?);
                let z = self.builder.ins().f32const(0.0);
                let dst = match dst {
                    Some(d) => d,
                    None => self.temp(64),
                };
                for k in 0..16 {
                    self.builder.ins().store(mem(), if k % 5 == 0 { x } else { z }, dst, 4 * k);
                }
                Lowered::Memory(dst)
            }
            (Repr::Memory, Repr::Memory) if from.base == to.base && from.array == to.array => {
                let size = self.size(to)?;
                let src = v.address()?;
                let dst = dst.ok_or_else(|| JitError::InvalidIr("convert without a destination".into()))?;
                self.copy(dst, src, size);
                Lowered::Memory(dst)
            }
            _ => return Err(JitError::Unsupported(format!("conversion from {from} to {to}"))),
        })
    }

    fn compose(
        &mut self,
        components: &[Handle<Expression>],
        ty: Type,
        dst: Option<Value>,
    ) -> Result<Lowered, JitError> {
        if ty.is_triple() {
            if components.len() != 3 {
                return Err(JitError::InvalidIr("a triple composed of other than 3 parts".into()));
            }
            let mut t = Vec::with_capacity(3);
            for c in components {
                let v = self.value(*c)?;
                let cty = self.ty(*c)?;
                t.push(self.coerce(v, cty, Type::FLOAT)?.scalar()?);
            }
            return Ok(Lowered::Triple([t[0], t[1], t[2]]));
        }
        let dst = dst.ok_or_else(|| JitError::InvalidIr(format!("compose of {ty} without a destination")))?;
        let parts: Vec<(u32, Type)> = if let Some(n) = ty.array {
            let et = ty.element();
            let es = self.size(et)?;
            (0..n).map(|i| (i * es, et)).collect()
        } else if ty == Type::MATRIX {
            (0..16).map(|i| (4 * i, Type::FLOAT)).collect()
        } else if let BaseType::Struct(id) = ty.base {
            let n = self.module().structs.get(id.0 as usize).map_or(0, |d| d.fields.len()) as u32;
            (0..n).map(|i| abi::field_offset(self.module(), ty.base, i)).collect::<Result<_, _>>()?
        } else {
            return Err(JitError::InvalidIr(format!("compose of {ty}")));
        };
        if parts.len() != components.len() {
            return Err(JitError::InvalidIr(format!("compose of {ty} from {} parts", components.len())));
        }
        for ((off, pty), c) in parts.into_iter().zip(components) {
            let v = self.value(*c)?;
            let cty = self.ty(*c)?;
            let v = self.coerce(v, cty, pty)?;
            let a = self.builder.ins().iadd_imm_s(dst, off as i64);
            self.store(a, pty, v)?;
        }
        Ok(Lowered::Memory(dst))
    }

    fn unary(&mut self, op: UnaryOp, v: Lowered, ty: Type, dst: Option<Value>) -> Result<Lowered, JitError> {
        let r = repr(ty)?;
        Ok(match (op, r) {
            (UnaryOp::Negate, Repr::Int) => Lowered::Scalar(self.builder.ins().ineg(v.scalar()?)),
            (UnaryOp::Negate, Repr::Float) => Lowered::Scalar(self.builder.ins().fneg(v.scalar()?)),
            (UnaryOp::Negate, Repr::Triple) => {
                Lowered::Triple(v.triple()?.map(|x| self.builder.ins().fneg(x)))
            }
            (UnaryOp::Negate, Repr::Memory) if ty == Type::MATRIX => {
                let src = v.address()?;
                let dst = dst.ok_or_else(|| JitError::InvalidIr("negate without a destination".into()))?;
                for k in 0..16 {
                    let x = self.builder.ins().load(types::F32, mem(), src, 4 * k);
                    let n = self.builder.ins().fneg(x);
                    self.builder.ins().store(mem(), n, dst, 4 * k);
                }
                Lowered::Memory(dst)
            }
            (UnaryOp::Not, _) => {
                let t = self.truth(v, ty)?;
                let one = self.builder.ins().iconst(types::I8, 1);
                let n = self.builder.ins().bxor(t, one);
                Lowered::Scalar(self.builder.ins().uextend(types::I32, n))
            }
            (UnaryOp::BitNot, Repr::Int) => Lowered::Scalar(self.builder.ins().bnot(v.scalar()?)),
            _ => return Err(JitError::InvalidIr(format!("{op:?} of {ty}"))),
        })
    }

    pub(super) fn bool_to_int(&mut self, c: Value) -> Value {
        self.builder.ins().uextend(types::I32, c)
    }

    fn int_binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Result<Value, JitError> {
        Ok(match op {
            BinaryOp::Add => self.builder.ins().iadd(a, b),
            BinaryOp::Sub => self.builder.ins().isub(a, b),
            BinaryOp::Mul => self.builder.ins().imul(a, b),
            BinaryOp::Div | BinaryOp::Mod => {
                // x / 0 = 0 and x % 0 = 0 (OSL); INT_MIN / -1 wraps to
                // INT_MIN and INT_MIN % -1 is 0 instead of trapping.
                let zero = self.builder.ins().iconst(types::I32, 0);
                let one = self.builder.ins().iconst(types::I32, 1);
                let is0 = self.builder.ins().icmp_imm_s(IntCC::Equal, b, 0);
                let ism1 = self.builder.ins().icmp_imm_s(IntCC::Equal, b, -1);
                let special = self.builder.ins().bor(is0, ism1);
                let safe_b = self.builder.ins().select(special, one, b);
                let (q, m1) = if op == BinaryOp::Div {
                    (self.builder.ins().sdiv(a, safe_b), self.builder.ins().ineg(a))
                } else {
                    (self.builder.ins().srem(a, safe_b), zero)
                };
                let r = self.builder.ins().select(ism1, m1, q);
                self.builder.ins().select(is0, zero, r)
            }
            BinaryOp::Eq | BinaryOp::Ne | BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge => {
                let cc = match op {
                    BinaryOp::Eq => IntCC::Equal,
                    BinaryOp::Ne => IntCC::NotEqual,
                    BinaryOp::Lt => IntCC::SignedLessThan,
                    BinaryOp::Le => IntCC::SignedLessThanOrEqual,
                    BinaryOp::Gt => IntCC::SignedGreaterThan,
                    _ => IntCC::SignedGreaterThanOrEqual,
                };
                let c = self.builder.ins().icmp(cc, a, b);
                self.bool_to_int(c)
            }
            BinaryOp::LogicalAnd | BinaryOp::LogicalOr => {
                let x = self.builder.ins().icmp_imm_s(IntCC::NotEqual, a, 0);
                let y = self.builder.ins().icmp_imm_s(IntCC::NotEqual, b, 0);
                let c = if op == BinaryOp::LogicalAnd {
                    self.builder.ins().band(x, y)
                } else {
                    self.builder.ins().bor(x, y)
                };
                self.bool_to_int(c)
            }
            BinaryOp::BitAnd => self.builder.ins().band(a, b),
            BinaryOp::BitOr => self.builder.ins().bor(a, b),
            BinaryOp::BitXor => self.builder.ins().bxor(a, b),
            // The shift amount is taken modulo 32 (Rust's wrapping_shl/shr);
            // `>>` is arithmetic, as C's on a signed int.
            BinaryOp::Shl => self.builder.ins().ishl(a, b),
            BinaryOp::Shr => self.builder.ins().sshr(a, b),
        })
    }

    fn float_binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Result<Value, JitError> {
        Ok(match op {
            BinaryOp::Add => self.builder.ins().fadd(a, b),
            BinaryOp::Sub => self.builder.ins().fsub(a, b),
            BinaryOp::Mul => self.builder.ins().fmul(a, b),
            BinaryOp::Div => {
                // x / 0 = 0 (OSL's safe division), for +0 and -0.
                let z = self.builder.ins().f32const(0.0);
                let is0 = self.builder.ins().fcmp(FloatCC::Equal, b, z);
                let q = self.builder.ins().fdiv(a, b);
                self.builder.ins().select(is0, z, q)
            }
            BinaryOp::Mod => self
                .call_shim("nimbus_fmod", &[a, b])?
                .ok_or_else(|| JitError::Codegen("fmod returns nothing".into()))?,
            _ => return Err(JitError::InvalidIr(format!("{op:?} of floats"))),
        })
    }

    fn float_compare(&mut self, op: BinaryOp, a: Value, b: Value) -> Result<Value, JitError> {
        let cc = match op {
            BinaryOp::Eq => FloatCC::Equal,
            // Unordered-or-not-equal: NaN != x is true, as in C.
            BinaryOp::Ne => FloatCC::NotEqual,
            BinaryOp::Lt => FloatCC::LessThan,
            BinaryOp::Le => FloatCC::LessThanOrEqual,
            BinaryOp::Gt => FloatCC::GreaterThan,
            BinaryOp::Ge => FloatCC::GreaterThanOrEqual,
            _ => return Err(JitError::InvalidIr(format!("{op:?} is not a comparison"))),
        };
        Ok(self.builder.ins().fcmp(cc, a, b))
    }

    fn binary(
        &mut self,
        op: BinaryOp,
        a: Lowered,
        left_ty: Type,
        b: Lowered,
        right_ty: Type,
        dst: Option<Value>,
    ) -> Result<Lowered, JitError> {
        use BinaryOp::*;
        let is_cmp = matches!(op, Eq | Ne | Lt | Le | Gt | Ge);
        let is_logic = matches!(op, LogicalAnd | LogicalOr);
        if is_logic {
            let x = self.truth(a, left_ty)?;
            let y = self.truth(b, right_ty)?;
            let c =
                if op == LogicalAnd { self.builder.ins().band(x, y) } else { self.builder.ins().bor(x, y) };
            return Ok(Lowered::Scalar(self.bool_to_int(c)));
        }
        let (left_repr, right_repr) = (repr(left_ty)?, repr(right_ty)?);
        if left_repr == Repr::Int && right_repr == Repr::Int {
            return Ok(Lowered::Scalar(self.int_binary(op, a.scalar()?, b.scalar()?)?));
        }
        // Mixed scalar/triple operands (should the checker leave them):
        // promote to the wider shape.
        let (a, b, shape) = match (left_repr, right_repr) {
            (Repr::Float | Repr::Int, Repr::Float | Repr::Int) => {
                (self.coerce(a, left_ty, Type::FLOAT)?, self.coerce(b, right_ty, Type::FLOAT)?, Repr::Float)
            }
            (Repr::Triple, Repr::Triple) => (a, b, Repr::Triple),
            (Repr::Triple, Repr::Int | Repr::Float) => {
                (a, self.coerce(b, right_ty, Type::COLOR)?, Repr::Triple)
            }
            (Repr::Int | Repr::Float, Repr::Triple) => {
                (self.coerce(a, left_ty, Type::COLOR)?, b, Repr::Triple)
            }
            (Repr::Memory, Repr::Memory) if left_ty == Type::MATRIX && right_ty == Type::MATRIX => {
                return self.matrix_binary(op, a.address()?, b.address()?, dst);
            }
            _ => return Err(JitError::InvalidIr(format!("{op:?} of {left_ty} and {right_ty}"))),
        };
        match shape {
            Repr::Float => {
                let (x, y) = (a.scalar()?, b.scalar()?);
                if is_cmp {
                    let c = self.float_compare(op, x, y)?;
                    Ok(Lowered::Scalar(self.bool_to_int(c)))
                } else {
                    Ok(Lowered::Scalar(self.float_binary(op, x, y)?))
                }
            }
            _ => {
                let (x, y) = (a.triple()?, b.triple()?);
                if is_cmp {
                    if !matches!(op, Eq | Ne) {
                        return Err(JitError::InvalidIr(format!("{op:?} of triples")));
                    }
                    let c = [0, 1, 2].map(|k| self.builder.ins().fcmp(FloatCC::Equal, x[k], y[k]));
                    let all = self.builder.ins().band(c[0], c[1]);
                    let all = self.builder.ins().band(all, c[2]);
                    let r = if op == Eq { all } else { self.builder.ins().bxor_imm_s(all, 1) };
                    return Ok(Lowered::Scalar(self.bool_to_int(r)));
                }
                let mut r = [x[0]; 3];
                for k in 0..3 {
                    r[k] = self.float_binary(op, x[k], y[k])?;
                }
                Ok(Lowered::Triple(r))
            }
        }
    }

    fn matrix_binary(
        &mut self,
        op: BinaryOp,
        a: Value,
        b: Value,
        dst: Option<Value>,
    ) -> Result<Lowered, JitError> {
        use BinaryOp::*;
        match op {
            Eq | Ne => {
                let mut all = None;
                for k in 0..16 {
                    let x = self.builder.ins().load(types::F32, mem(), a, 4 * k);
                    let y = self.builder.ins().load(types::F32, mem(), b, 4 * k);
                    let c = self.builder.ins().fcmp(FloatCC::Equal, x, y);
                    all = Some(match all {
                        Some(p) => self.builder.ins().band(p, c),
                        None => c,
                    });
                }
                let all = all.unwrap_or_else(|| self.builder.ins().iconst(types::I8, 1));
                let r = if op == Eq { all } else { self.builder.ins().bxor_imm_s(all, 1) };
                Ok(Lowered::Scalar(self.bool_to_int(r)))
            }
            Add | Sub => {
                let dst = dst.ok_or_else(|| JitError::InvalidIr("matrix op without a destination".into()))?;
                for k in 0..16 {
                    let x = self.builder.ins().load(types::F32, mem(), a, 4 * k);
                    let y = self.builder.ins().load(types::F32, mem(), b, 4 * k);
                    let r =
                        if op == Add { self.builder.ins().fadd(x, y) } else { self.builder.ins().fsub(x, y) };
                    self.builder.ins().store(mem(), r, dst, 4 * k);
                }
                Ok(Lowered::Memory(dst))
            }
            Mul | Div => {
                let dst = dst.ok_or_else(|| JitError::InvalidIr("matrix op without a destination".into()))?;
                // The shim reads both operands before writing, but `dst`
                // is the expression's own slot, distinct from both anyway.
                let name = if op == Mul { "nimbus_matrix_mul" } else { "nimbus_matrix_div" };
                self.call_shim(name, &[dst, a, b])?;
                Ok(Lowered::Memory(dst))
            }
            _ => Err(JitError::InvalidIr(format!("{op:?} of matrices"))),
        }
    }
}
