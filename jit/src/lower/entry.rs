//! The shader entry's fixed per-call work: the prologue (loop budget, `Ci`,
//! parameters) and the epilogue (outputs, the non-finite count).
//!
//! What it does, and why it keeps every guarantee of `abi`:
//! - Parameters that `promote::promotable_args` accepts (int, string,
//!   float, triple; named only by loads and stores) live in variables. A
//!   given one is loaded from the parameter block straight into its
//!   variable; a default that is a single store of a literal becomes a
//!   `select` on the given flag (the value bytes are loaded and ignored
//!   when the flag is zero: the block is valid for `params_size` bytes
//!   anyway); any other default runs its code as before. Outputs are
//!   stored to `out` from their variables. Other parameters keep the frame
//!   slot and the copies.
//! - `Ci` in variables (*deferred*, `ci_plan::CiPlan::deferred`): when the shader
//!   writes `Ci` with exactly one store, of a closure of static shape, and
//!   nothing else (no load of `Ci`, no user function naming `Ci`) touches
//!   it, `Ci` lives in variables: zero at entry, set by that store, written
//!   to `*ci` once by the epilogue (every word, as a shape store; zeros and
//!   `lobe_count` 0 on a path where the store did not run). So on every
//!   path out `*ci` holds what the memory version would hold, without the
//!   clearing on entry and without reading it back.
//! - Otherwise `Ci` is cleared on entry unless `ci_plan` proves that a
//!   store to `Ci` runs before the shader can read `Ci` or end (budget
//!   stop, return, a call): every store to `Ci` writes the whole
//!   `ClosureValue` (a shape store writes every word, see `shape`), so the
//!   clearing would be overwritten unread.
//! - The non-finite count reads each output float and each `Ci` float
//!   (emission, sigma_a, diffuse, all lobes: lobes past `lobe_count` are
//!   zero, so this is the interpreter's count). The common case, nothing
//!   non-finite, is one test: the sum of `x - x` over all of them is NaN
//!   exactly when some `x` is NaN or infinite (`x - x` is `+0` for every
//!   finite `x`, and a tree of sums keeps the dependency chain short); only
//!   then does a cold block count them exactly (`nimbus_count_nonfinite`
//!   over the values stored to a buffer). A deferred `Ci` is
//!   counted from its variables (the statically absent lobes are zeros).
//!
//! Imports `function`, `shape` and `ci_plan` of `lower/`.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, Value, types};
use nimbus_lang::ir::{Block, Expression, Function, Handle, Statement};

use super::ci_plan::expr;
use super::function::{Lower, Lowered, PTR, Repr, Storage, mem, repr};
use super::shape::{Shape, ShapeLobe};
use crate::abi::{self, ExecContext, Layout};
use crate::error::JitError;

/// Loads from the parameter block: it is valid for `params_size` bytes
/// and never written during the call (`abi`), so its loads are pure to
/// Cranelift (readonly, movable): one whose value goes unused (an output's
/// initial value that the body overwrites, used only on the budget-stop
/// path) is removed or sunk to where it is used, instead of always being
/// emitted at entry.
fn params_mem() -> cranelift_codegen::ir::MemFlagsData {
    mem().with_readonly().with_can_move()
}

/// Which arguments of `f` some code reads or writes: an expression
/// operand or statement use of an `Argument` expression anywhere, except
/// the store by which an argument's own default sets it.
fn read_args(f: &Function) -> Vec<bool> {
    let mut read = vec![false; f.arguments.len()];
    let arg_of = |h: Handle<Expression>| match expr(f, h) {
        Some(Expression::Argument(i)) => Some(*i as usize),
        _ => None,
    };
    let mark = |h: Handle<Expression>, read: &mut Vec<bool>| {
        if let Some(i) = arg_of(h)
            && let Some(r) = read.get_mut(i)
        {
            *r = true;
        }
    };
    for (_, e) in f.expressions.iter() {
        for op in e.operands() {
            mark(op, &mut read);
        }
    }
    fn uses(b: &Block, own: Option<usize>, f: &Function, out: &mut Vec<Handle<Expression>>) {
        for s in &b.stmts {
            match s {
                Statement::Emit(_)
                | Statement::Break
                | Statement::Continue
                | Statement::Return { value: None } => {}
                Statement::Block(b) => uses(b, own, f, out),
                Statement::If { condition, accept, reject } => {
                    out.push(*condition);
                    uses(accept, own, f, out);
                    uses(reject, own, f, out);
                }
                Statement::Loop { body, continuing, break_if } => {
                    out.extend(break_if.iter().copied());
                    uses(body, own, f, out);
                    uses(continuing, own, f, out);
                }
                Statement::Return { value: Some(v) } => out.push(*v),
                Statement::Store { pointer, value } => {
                    let own_store = matches!(expr(f, *pointer), Some(Expression::Argument(i)) if Some(*i as usize) == own);
                    if !own_store {
                        out.push(*pointer);
                    }
                    out.push(*value);
                }
                Statement::Call { arguments, result, .. }
                | Statement::CallBuiltin { arguments, result, .. } => {
                    out.extend(arguments.iter().copied().chain(result.iter().copied()));
                }
            }
        }
    }
    let mut hs = Vec::new();
    uses(&f.body, None, f, &mut hs);
    for (i, a) in f.arguments.iter().enumerate() {
        if let Some(d) = &a.default {
            uses(d, Some(i), f, &mut hs);
        }
    }
    for h in hs {
        mark(h, &mut read);
    }
    read
}

impl<'m> Lower<'_, '_, 'm> {
    pub(super) fn shader_prologue(&mut self, params: Value, layout: &Layout) -> Result<(), JitError> {
        let budget = self.builder.ins().load(types::I64, mem(), self.ctx, ExecContext::offset_loop_budget());
        self.builder.ins().store(mem(), budget, self.ctx, ExecContext::offset_budget_left());
        if let Some((_, lobes)) = self.ci_plan.deferred {
            let vars = self.shape_vars(lobes);
            let zero = self.null_shape();
            let zi = self.builder.ins().iconst(types::I32, 0);
            let z = zero.emission[0];
            let lobe = (lobes > 0).then_some(ShapeLobe { sigma_s: zero.emission, kind: zi, g: z, param: z });
            let zero = Shape { lobe, ..zero };
            self.def_shape(vars, zero)?;
            let count = self.builder.declare_var(types::I32);
            let z = self.builder.ins().iconst(types::I32, 0);
            self.builder.def_var(count, z);
            self.deferred_ci = Some((vars, count));
        } else if self.ci_plan.first_store.is_none() {
            self.zero(self.ci, std::mem::size_of::<nimbus_lang::closure::ClosureValue>() as u32);
        }
        let f = self.function;
        let read = read_args(f);
        for (i, (arg, al)) in f.arguments.iter().zip(&layout.args).enumerate() {
            // An input nothing reads (a parameter specialization folded
            // away) whose default has no effect: neither load nor run it.
            if !arg.is_output && !read[i] && (arg.default.is_none() || self.literal_default(i)?.is_some()) {
                continue;
            }
            // `load` + `uextend` rather than `uload8`: only `load` is pure.
            let flag = self.builder.ins().load(types::I8, params_mem(), params, i as i32);
            let flag = self.builder.ins().uextend(types::I32, flag);
            if let Some(slot) = self.promoted_args.get(i).copied().flatten() {
                if let Some(lit) = self.literal_default(i)? {
                    // Branch-free: the given value or the literal.
                    let given = self.load_param(params, al.offset, arg.ty)?;
                    let c = self.builder.ins().icmp_imm_s(IntCC::NotEqual, flag, 0);
                    let v = match (given, lit) {
                        (Lowered::Scalar(g), Lowered::Scalar(d)) => {
                            Lowered::Scalar(self.builder.ins().select(c, g, d))
                        }
                        (Lowered::Triple(g), Lowered::Triple(d)) => {
                            Lowered::Triple([0, 1, 2].map(|k| self.builder.ins().select(c, g[k], d[k])))
                        }
                        _ => return Err(JitError::InvalidIr("a default of the wrong shape".into())),
                    };
                    self.def_promoted(slot, v)?;
                    continue;
                }
                let (given, default, next) =
                    (self.builder.create_block(), self.builder.create_block(), self.builder.create_block());
                self.builder.ins().brif(flag, given, &[], default, &[]);
                self.builder.switch_to_block(given);
                let v = self.load_param(params, al.offset, arg.ty)?;
                self.def_promoted(slot, v)?;
                self.builder.ins().jump(next, &[]);
                self.builder.switch_to_block(default);
                // The variable already holds zero (set at entry).
                if let Some(d) = &arg.default {
                    self.block(d)?;
                }
                self.jump_if_open(next);
                self.builder.switch_to_block(next);
                continue;
            }
            let given = self.builder.create_block();
            let default = self.builder.create_block();
            let next = self.builder.create_block();
            self.builder.ins().brif(flag, given, &[], default, &[]);
            self.builder.switch_to_block(given);
            let dst = self.arg_addr(i as u32)?;
            let src = self.builder.ins().iadd_imm_s(params, al.offset as i64);
            self.copy(dst, src, al.size);
            self.builder.ins().jump(next, &[]);
            self.builder.switch_to_block(default);
            let dst = self.arg_addr(i as u32)?;
            self.zero(dst, al.size);
            if let Some(d) = &arg.default {
                self.block(d)?;
            }
            self.jump_if_open(next);
            self.builder.switch_to_block(next);
        }
        Ok(())
    }

    /// A scalar or triple parameter value at `offset` in the block.
    fn load_param(
        &mut self,
        params: Value,
        offset: u32,
        ty: nimbus_lang::types::Type,
    ) -> Result<Lowered, JitError> {
        let o = offset as i32;
        Ok(match repr(ty)? {
            Repr::Int => Lowered::Scalar(self.builder.ins().load(types::I32, params_mem(), params, o)),
            Repr::Float => Lowered::Scalar(self.builder.ins().load(types::F32, params_mem(), params, o)),
            Repr::Triple => Lowered::Triple(
                [0, 4, 8].map(|k| self.builder.ins().load(types::F32, params_mem(), params, o + k)),
            ),
            Repr::Memory => return Err(JitError::InvalidIr(format!("a {ty} parameter in a variable"))),
        })
    }

    /// The value of parameter `i`'s default when its default code is one
    /// store of a literal into the parameter (coerced to its type).
    fn literal_default(&mut self, i: usize) -> Result<Option<Lowered>, JitError> {
        let f = self.function;
        let Some(d) = f.arguments.get(i).and_then(|a| a.default.as_ref()) else { return Ok(None) };
        let [Statement::Store { pointer, value }] = d.stmts.as_slice() else { return Ok(None) };
        if !matches!(self.expr(*pointer)?, Expression::Argument(k) if *k as usize == i)
            || !matches!(self.expr(*value)?, Expression::Literal(_))
        {
            return Ok(None);
        }
        let v = self.value(*value)?;
        let (vty, ty) = (self.ty(*value)?, self.ty(*pointer)?);
        Ok(Some(self.coerce(v, vty, ty)?))
    }

    fn def_promoted(&mut self, slot: Storage, v: Lowered) -> Result<(), JitError> {
        match (slot, v) {
            (Storage::Scalar(var), Lowered::Scalar(x)) => self.builder.def_var(var, x),
            (Storage::Triple(vars), Lowered::Triple(t)) => {
                for (var, x) in vars.into_iter().zip(t) {
                    self.builder.def_var(var, x);
                }
            }
            _ => return Err(JitError::InvalidIr("store of the wrong shape".into())),
        }
        Ok(())
    }

    /// `outputs`: write (and count) the outputs; the extinction entry
    /// leaves `out` untouched.
    pub(super) fn shader_epilogue(
        &mut self,
        out: Value,
        layout: &Layout,
        outputs: bool,
    ) -> Result<(), JitError> {
        let mut floats = Vec::new();
        for (i, al) in layout.args.iter().enumerate() {
            let Some(o) = al.out_offset.filter(|_| outputs) else { continue };
            let dst = self.builder.ins().iadd_imm_s(out, o as i64);
            match self.promoted_args.get(i).copied().flatten() {
                Some(Storage::Scalar(var)) => {
                    let x = self.builder.use_var(var);
                    self.builder.ins().store(mem(), x, dst, 0);
                    if repr(al.ty)? == Repr::Float {
                        floats.push(x);
                    }
                }
                Some(Storage::Triple(vars)) => {
                    for (k, var) in vars.into_iter().enumerate() {
                        let x = self.builder.use_var(var);
                        self.builder.ins().store(mem(), x, dst, 4 * k as i32);
                        floats.push(x);
                    }
                }
                _ => {
                    let src = self.arg_addr(i as u32)?;
                    self.copy(dst, src, al.size);
                    let mut offs = Vec::new();
                    abi::float_offsets(self.module(), al.ty, 0, &mut offs)?;
                    for off in offs {
                        floats.push(self.builder.ins().load(types::F32, mem(), dst, off as i32));
                    }
                }
            }
        }
        match self.deferred_ci {
            Some((vars, count)) => {
                let s = self.use_shape(vars);
                let n = self.builder.use_var(count);
                self.store_shape_counted(self.ci, s, n);
                floats.extend(s.floats());
            }
            None => {
                let mut offs = Vec::new();
                abi::closure_float_offsets(0, &mut offs);
                for off in offs {
                    floats.push(self.builder.ins().load(types::F32, mem(), self.ci, off as i32));
                }
            }
        }
        self.count_nonfinite(&floats)
    }

    /// Adds the number of non-finite values among `xs` to
    /// `ExecContext::nonfinite_results` (see the module docs).
    fn count_nonfinite(&mut self, xs: &[Value]) -> Result<(), JitError> {
        // Finite constants (e.g. a null `Ci`'s zeros) count nothing.
        let xs: Vec<Value> =
            xs.iter().copied().filter(|x| !self.const_f32(*x).is_some_and(f32::is_finite)).collect();
        let xs = xs.as_slice();
        if xs.is_empty() {
            return Ok(());
        }
        let mut layer: Vec<Value> = xs.iter().map(|x| self.builder.ins().fsub(*x, *x)).collect();
        while layer.len() > 1 {
            layer = layer
                .chunks(2)
                .map(|c| if c.len() == 2 { self.builder.ins().fadd(c[0], c[1]) } else { c[0] })
                .collect();
        }
        let any = self.builder.ins().fcmp(FloatCC::Unordered, layer[0], layer[0]);
        let (slow, done) = (self.builder.create_block(), self.builder.create_block());
        self.builder.ins().brif(any, slow, &[], done, &[]);
        self.builder.set_cold_block(slow);
        self.builder.switch_to_block(slow);
        // Rare (some value is NaN or infinite): the exact count by a shim
        // over the values stored to a buffer, which is less code to
        // compile than counting inline.
        let (buf, addr) = self.slot(4 * xs.len() as u32);
        for (i, x) in xs.iter().enumerate() {
            self.builder.ins().stack_store(PTR, *x, buf, 4 * i as i32);
        }
        let n = self.builder.ins().iconst(types::I64, xs.len() as i64);
        let ctx = self.ctx;
        self.call_shim("nimbus_count_nonfinite", &[ctx, addr, n])?;
        self.builder.ins().jump(done, &[]);
        self.builder.switch_to_block(done);
        Ok(())
    }
}
