//! Where values live and how they move: stack slots and temporaries,
//! zeroing and copying memory, loads and stores by IR type, the storage of
//! emitted expressions (variables or a stack slot each) and of promoted
//! locals, literals (materialised at each use), and addresses: locals,
//! arguments, globals, and access chains into arrays, structs, matrices
//! and triples, with every dynamic index clamped (each clamp counted in
//! `ExecContext::index_clamps`).
//!
//! Pointer expressions (`Local`, `Argument`, `Global`, access chains on
//! them) are lowered to addresses at each use. Using variables (not raw SSA
//! values) for emitted expressions means an expression read on a path
//! where its `Emit` did not run reads a defined value (zero) instead of
//! producing invalid SSA; the validator rejects such IR anyway, but
//! generated code stays well-defined.
//!
//! Imports `function` of `lower/`.

use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{InstBuilder, StackSlot, StackSlotData, StackSlotKind, Value, types};
use cranelift_module::Module;
use nimbus_lang::ir::{self, Expression, Handle, Literal};
use nimbus_lang::types::{BaseType, Type};

use super::function::{ArgBase, Lower, Lowered, PTR, Repr, Storage, mem, repr, wide};
use crate::abi::{self, ExecContext};
use crate::error::JitError;

impl<'m> Lower<'_, '_, 'm> {
    /// The address of a fresh stack slot of `size` bytes (at least 4,
    /// 4-byte aligned).
    pub(super) fn temp(&mut self, size: u32) -> Value {
        let slot = self.builder.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            size.max(4),
            2,
        ));
        self.builder.ins().stack_addr(PTR, slot, 0)
    }

    /// As [`Self::temp`], also returning the slot (for `stack_store`s).
    pub(super) fn slot(&mut self, size: u32) -> (StackSlot, Value) {
        let s = self.builder.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            size.max(4),
            2,
        ));
        let a = self.builder.ins().stack_addr(PTR, s, 0);
        (s, a)
    }

    /// Writes `size` zero bytes at `addr`.
    pub(super) fn zero(&mut self, addr: Value, size: u32) {
        if size > 256 {
            let c = self.shared.jit.target_config();
            let z = self.builder.ins().iconst(types::I8, 0);
            let n = self.builder.ins().iconst(PTR, size as i64);
            self.builder.call_memset(c, addr, z, n);
            return;
        }
        // 8-byte stores where they fit: half the instructions (values are
        // only 4-byte aligned, so the flags do not claim alignment).
        let z8 = self.builder.ins().iconst(types::I64, 0);
        let z4 = self.builder.ins().iconst(types::I32, 0);
        let mut o = 0;
        while o < size {
            if size - o >= 8 {
                self.builder.ins().store(wide(), z8, addr, o as i32);
                o += 8;
            } else {
                self.builder.ins().store(mem(), z4, addr, o as i32);
                o += 4;
            }
        }
    }

    /// Copies `size` bytes from `src` to `dst` (the two may overlap).
    pub(super) fn copy(&mut self, dst: Value, src: Value, size: u32) {
        if size > 256 {
            let c = self.shared.jit.target_config();
            let n = self.builder.ins().iconst(PTR, size as i64);
            self.builder.call_memmove(c, dst, src, n);
            return;
        }
        // Load everything first, so overlapping copies are correct; 8-byte
        // words where they fit, as in `zero`.
        let mut words = Vec::with_capacity(size as usize / 8 + 1);
        let mut o = 0;
        while o < size {
            let (ty, flags, n) = if size - o >= 8 { (types::I64, wide(), 8) } else { (types::I32, mem(), 4) };
            words.push((o as i32, self.builder.ins().load(ty, flags, src, o as i32)));
            o += n;
        }
        for (o, w) in words {
            let flags = if self.builder.func.dfg.value_type(w) == types::I64 { wide() } else { mem() };
            self.builder.ins().store(flags, w, dst, o);
        }
    }

    pub(super) fn load(&mut self, addr: Value, ty: Type, dst: Option<Value>) -> Result<Lowered, JitError> {
        Ok(match repr(ty)? {
            Repr::Int => Lowered::Scalar(self.builder.ins().load(types::I32, mem(), addr, 0)),
            Repr::Float => Lowered::Scalar(self.builder.ins().load(types::F32, mem(), addr, 0)),
            Repr::Triple => {
                Lowered::Triple([0, 4, 8].map(|o| self.builder.ins().load(types::F32, mem(), addr, o)))
            }
            Repr::Memory => {
                let size = self.size(ty)?;
                let dst = match dst {
                    Some(d) => d,
                    None => self.temp(size),
                };
                self.copy(dst, addr, size);
                Lowered::Memory(dst)
            }
        })
    }

    pub(super) fn store(&mut self, addr: Value, ty: Type, v: Lowered) -> Result<(), JitError> {
        match (repr(ty)?, v) {
            (Repr::Int | Repr::Float, Lowered::Scalar(x)) => {
                self.builder.ins().store(mem(), x, addr, 0);
            }
            (Repr::Triple, Lowered::Triple(t)) => {
                for (k, x) in t.into_iter().enumerate() {
                    self.builder.ins().store(mem(), x, addr, 4 * k as i32);
                }
            }
            (Repr::Memory, Lowered::Memory(src)) => {
                let size = self.size(ty)?;
                self.copy(addr, src, size);
            }
            (Repr::Memory, Lowered::Closure(s)) if ty == Type::CLOSURE => self.store_shape(addr, s),
            _ => return Err(JitError::InvalidIr(format!("storing a value of the wrong shape as {ty}"))),
        }
        Ok(())
    }

    pub(super) fn arg_addr(&mut self, i: u32) -> Result<Value, JitError> {
        match &self.args {
            ArgBase::Frame(slot, offs) => {
                let off = *offs
                    .get(i as usize)
                    .ok_or_else(|| JitError::InvalidIr(format!("argument {i} out of range")))?;
                let slot = *slot;
                Ok(self.builder.ins().stack_addr(PTR, slot, off as i32))
            }
            ArgBase::Pointers(p) => p
                .get(i as usize)
                .copied()
                .ok_or_else(|| JitError::InvalidIr(format!("argument {i} out of range"))),
        }
    }

    fn storage_of(&mut self, h: Handle<Expression>) -> Result<Storage, JitError> {
        if let Some(s) = self.expr_storage[h.index()] {
            return Ok(s);
        }
        let ty = self.ty(h)?;
        let s = match repr(ty)? {
            Repr::Int => Storage::Scalar(self.builder.declare_var(types::I32)),
            Repr::Float => Storage::Scalar(self.builder.declare_var(types::F32)),
            Repr::Triple => Storage::Triple([(); 3].map(|_| self.builder.declare_var(types::F32))),
            Repr::Memory
                if ty == Type::CLOSURE && self.shape_lobes.get(h.index()).copied().flatten().is_some() =>
            {
                let n = self.shape_lobes[h.index()].unwrap_or(0);
                Storage::Closure(self.shape_vars(n))
            }
            Repr::Memory => {
                let size = self.size(ty)?;
                Storage::Memory(self.builder.create_sized_stack_slot(StackSlotData::new(
                    StackSlotKind::ExplicitSlot,
                    size.max(4),
                    2,
                )))
            }
        };
        self.expr_storage[h.index()] = Some(s);
        Ok(s)
    }

    pub(super) fn set_value(&mut self, h: Handle<Expression>, v: Lowered) -> Result<(), JitError> {
        match (self.storage_of(h)?, v) {
            (Storage::Scalar(var), Lowered::Scalar(x)) => self.builder.def_var(var, x),
            (Storage::Triple(vars), Lowered::Triple(t)) => {
                for (var, x) in vars.into_iter().zip(t) {
                    self.builder.def_var(var, x);
                }
            }
            (Storage::Memory(slot), Lowered::Memory(src)) => {
                let ty = self.ty(h)?;
                let size = self.size(ty)?;
                let dst = self.builder.ins().stack_addr(PTR, slot, 0);
                self.copy(dst, src, size);
            }
            (Storage::Closure(vars), Lowered::Closure(s)) => self.def_shape(vars, s)?,
            (Storage::Memory(slot), Lowered::Closure(s)) => {
                let dst = self.builder.ins().stack_addr(PTR, slot, 0);
                self.store_shape(dst, s);
            }
            _ => return Err(JitError::InvalidIr(format!("expression {h:?} has a value of the wrong shape"))),
        }
        Ok(())
    }

    pub(super) fn emit(&mut self, h: Handle<Expression>) -> Result<(), JitError> {
        let e = self.expr(h)?;
        if e.needs_no_emit() || self.is_pointer(h)? {
            // Pointers and literals are lowered at each use.
            return Ok(());
        }
        let dst = match self.storage_of(h)? {
            Storage::Memory(slot) => Some(self.builder.ins().stack_addr(PTR, slot, 0)),
            _ => None,
        };
        let v = self.compute(h, dst)?;
        match (self.storage_of(h)?, v) {
            (Storage::Memory(_), Lowered::Memory(addr)) if Some(addr) == dst => Ok(()),
            _ => self.set_value(h, v),
        }
    }

    /// The value of expression `h` at this point.
    pub(super) fn value(&mut self, h: Handle<Expression>) -> Result<Lowered, JitError> {
        let e = self.expr(h)?;
        if let Expression::Literal(lit) = e {
            let ty = self.ty(h)?;
            if let (Literal::NullClosure, true) = (lit, ty == Type::CLOSURE) {
                return Ok(Lowered::Closure(self.null_shape()));
            }
            return self.literal(lit, ty, None);
        }
        if self.is_pointer(h)? {
            return Err(JitError::InvalidIr(format!("pointer expression {h:?} used as a value")));
        }
        let Some(slot) = self.expr_storage[h.index()] else {
            return Err(JitError::InvalidIr(format!("expression {h:?} used before it is evaluated")));
        };
        Ok(match slot {
            Storage::Scalar(v) => Lowered::Scalar(self.builder.use_var(v)),
            Storage::Triple(v) => Lowered::Triple(v.map(|v| self.builder.use_var(v))),
            Storage::Memory(s) => Lowered::Memory(self.builder.ins().stack_addr(PTR, s, 0)),
            Storage::Closure(v) => Lowered::Closure(self.use_shape(v)),
        })
    }

    /// The variables of `h` if it names a promoted local or (in the
    /// shader) a promoted parameter.
    pub(super) fn promoted_local(&self, h: Handle<Expression>) -> Result<Option<Storage>, JitError> {
        Ok(match self.expr(h)? {
            Expression::Local(l) => self.promoted_locals.get(l.index()).copied().flatten(),
            Expression::Argument(i) => self.promoted_args.get(*i as usize).copied().flatten(),
            _ => None,
        })
    }

    /// Fresh variables for a value of type `ty` (int, float or triple),
    /// defined as zero at this point.
    pub(super) fn zeroed_var(&mut self, ty: Type) -> Result<Storage, JitError> {
        Ok(match repr(ty)? {
            Repr::Int => {
                let var = self.builder.declare_var(types::I32);
                let z = self.builder.ins().iconst(types::I32, 0);
                self.builder.def_var(var, z);
                Storage::Scalar(var)
            }
            Repr::Float => {
                let var = self.builder.declare_var(types::F32);
                let z = self.builder.ins().f32const(0.0);
                self.builder.def_var(var, z);
                Storage::Scalar(var)
            }
            Repr::Triple => {
                let vars = [(); 3].map(|_| self.builder.declare_var(types::F32));
                let z = self.builder.ins().f32const(0.0);
                vars.iter().for_each(|v| self.builder.def_var(*v, z));
                Storage::Triple(vars)
            }
            Repr::Memory => return Err(JitError::InvalidIr(format!("no variable for a {ty}"))),
        })
    }

    pub(super) fn is_pointer(&self, h: Handle<Expression>) -> Result<bool, JitError> {
        Ok(match self.expr(h)? {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => {
                if *base >= h {
                    return Err(JitError::InvalidIr(format!("expression {h:?} uses a later operand")));
                }
                self.is_pointer(*base)?
            }
            _ => false,
        })
    }

    fn literal(&mut self, lit: &Literal, ty: Type, dst: Option<Value>) -> Result<Lowered, JitError> {
        let r = repr(ty)?;
        Ok(match (lit, r) {
            (Literal::Int(i), Repr::Int) => Lowered::Scalar(self.builder.ins().iconst(types::I32, *i as i64)),
            (Literal::Int(i), Repr::Float) => Lowered::Scalar(self.builder.ins().f32const(*i as f32)),
            (Literal::Float(x), Repr::Float) => Lowered::Scalar(self.builder.ins().f32const(*x)),
            (Literal::Float(x), Repr::Triple) => {
                let v = self.builder.ins().f32const(*x);
                Lowered::Triple([v; 3])
            }
            (Literal::Triple(t), Repr::Triple) => Lowered::Triple(t.map(|x| self.builder.ins().f32const(x))),
            (Literal::String(s), Repr::Int) if ty.base == BaseType::String => {
                let id = self.shared.intern(s);
                Lowered::Scalar(self.builder.ins().iconst(types::I32, id as i64))
            }
            (_, Repr::Memory) => {
                let size = self.size(ty)?;
                let dst = match dst {
                    Some(d) => d,
                    None => self.temp(size),
                };
                self.write_literal(lit, ty, dst, 0)?;
                Lowered::Memory(dst)
            }
            _ => return Err(JitError::InvalidIr(format!("literal {lit:?} of type {ty}"))),
        })
    }

    fn write_literal(&mut self, lit: &Literal, ty: Type, addr: Value, off: u32) -> Result<(), JitError> {
        if let Some(n) = ty.array {
            let Literal::Aggregate(elems) = lit else {
                return Err(JitError::InvalidIr(format!("literal {lit:?} of array type {ty}")));
            };
            if elems.len() != n as usize {
                return Err(JitError::InvalidIr(format!(
                    "array literal of {} elements for {ty}",
                    elems.len()
                )));
            }
            let et = ty.element();
            let es = self.size(et)?;
            for (i, e) in elems.iter().enumerate() {
                self.write_literal(e, et, addr, off + i as u32 * es)?;
            }
            return Ok(());
        }
        match (lit, ty.base) {
            (Literal::Matrix(m), BaseType::Matrix) => {
                for (k, x) in m.iter().enumerate() {
                    let v = self.builder.ins().f32const(*x);
                    self.builder.ins().store(mem(), v, addr, (off + 4 * k as u32) as i32);
                }
            }
            (Literal::Float(x), BaseType::Matrix) => {
                let v = self.builder.ins().f32const(*x);
                let z = self.builder.ins().f32const(0.0);
                for k in 0..16u32 {
                    self.builder.ins().store(
                        mem(),
                        if k % 5 == 0 { v } else { z },
                        addr,
                        (off + 4 * k) as i32,
                    );
                }
            }
            (Literal::NullClosure, BaseType::Closure) => {
                let a = self.builder.ins().iadd_imm_s(addr, off as i64);
                self.zero(a, std::mem::size_of::<nimbus_lang::closure::ClosureValue>() as u32);
            }
            (Literal::Aggregate(fields), BaseType::Struct(_)) => {
                for (i, fl) in fields.iter().enumerate() {
                    let (fo, fty) = abi::field_offset(self.module(), ty.base, i as u32)?;
                    self.write_literal(fl, fty, addr, off + fo)?;
                }
            }
            _ => {
                let v = self.literal(lit, ty, None)?;
                let a = self.builder.ins().iadd_imm_s(addr, off as i64);
                self.store(a, ty, v)?;
            }
        }
        Ok(())
    }

    /// Clamps a dynamic index to `[0, len)`, counting a clamp.
    pub(super) fn clamp_index(&mut self, idx: Value, len: u32) -> Value {
        let hi = self.builder.ins().iconst(types::I32, len.saturating_sub(1) as i64);
        let below = self.builder.ins().icmp_imm_s(IntCC::SignedLessThan, idx, 0);
        let above = self.builder.ins().icmp(IntCC::SignedGreaterThan, idx, hi);
        let bad = self.builder.ins().bor(below, above);
        let bad = self.builder.ins().uextend(types::I64, bad);
        self.ctx_add(ExecContext::offset_index_clamps(), bad);
        let zero = self.builder.ins().iconst(types::I32, 0);
        let c = self.builder.ins().smax(idx, zero);
        self.builder.ins().smin(c, hi)
    }

    /// Element type, element size and element count of an indexable type.
    fn element_of(&self, ty: Type) -> Result<(Type, u32, u32), JitError> {
        if let Some(n) = ty.array {
            let et = ty.element();
            return Ok((et, self.size(et)?, n));
        }
        if ty.base.is_triple() {
            return Ok((Type::FLOAT, 4, 3));
        }
        Err(JitError::InvalidIr(format!("indexing a value of type {ty}")))
    }

    /// Byte offset (as an i64 value) and element type of an access.
    fn access_offset(&mut self, h: Handle<Expression>) -> Result<(Handle<Expression>, Value), JitError> {
        match self.expr(h)? {
            Expression::Access { base, index } => {
                let bty = self.ty(*base)?;
                let (_, es, n) = self.element_of(bty)?;
                let i = self.value(*index)?.scalar()?;
                let i = self.clamp_index(i, n);
                let i = self.builder.ins().sextend(PTR, i);
                let off = self.builder.ins().imul_imm_s(i, es as i64);
                Ok((*base, off))
            }
            Expression::AccessIndex { base, index } => {
                let bty = self.ty(*base)?;
                let off = if let BaseType::Struct(_) = bty.base
                    && bty.array.is_none()
                {
                    abi::field_offset(self.module(), bty.base, *index)?.0
                } else {
                    let (_, es, n) = self.element_of(bty)?;
                    if *index >= n {
                        return Err(JitError::InvalidIr(format!(
                            "constant index {index} out of range for {bty}"
                        )));
                    }
                    index * es
                };
                Ok((*base, self.builder.ins().iconst(PTR, off as i64)))
            }
            Expression::AccessMatrix { base, row, col } => {
                let r = self.value(*row)?.scalar()?;
                let c = self.value(*col)?.scalar()?;
                let r = self.clamp_index(r, 4);
                let c = self.clamp_index(c, 4);
                let r4 = self.builder.ins().imul_imm_s(r, 4);
                let k = self.builder.ins().iadd(r4, c);
                let k = self.builder.ins().sextend(PTR, k);
                Ok((*base, self.builder.ins().imul_imm_s(k, 4)))
            }
            _ => Err(JitError::InvalidIr("not an access".into())),
        }
    }

    /// The address a pointer expression names.
    pub(super) fn pointer(&mut self, h: Handle<Expression>) -> Result<Value, JitError> {
        match self.expr(h)? {
            Expression::Local(l) => {
                let slot =
                    *self.locals.get(l.index()).ok_or_else(|| JitError::InvalidIr("unknown local".into()))?;
                Ok(self.builder.ins().stack_addr(PTR, slot, 0))
            }
            Expression::Argument(i) => self.arg_addr(*i),
            Expression::Global(ir::Global::Ci) => Ok(self.ci),
            Expression::Global(g) => {
                let o = abi::global_offset(*g).unwrap_or(0);
                Ok(self.builder.ins().iadd_imm_s(self.globals, o as i64))
            }
            Expression::Access { .. } | Expression::AccessIndex { .. } | Expression::AccessMatrix { .. } => {
                let (base, off) = self.access_offset(h)?;
                let b = self.pointer(base)?;
                Ok(self.builder.ins().iadd(b, off))
            }
            _ => Err(JitError::InvalidIr(format!("expression {h:?} is not a pointer"))),
        }
    }

    /// Access on a value held in memory (array value, struct, matrix).
    pub(super) fn value_access(
        &mut self,
        h: Handle<Expression>,
        ty: Type,
        dst: Option<Value>,
    ) -> Result<Lowered, JitError> {
        let (base, off) = self.access_offset(h)?;
        let b = self.value(base)?.address()?;
        let addr = self.builder.ins().iadd(b, off);
        self.load(addr, ty, dst)
    }
}
