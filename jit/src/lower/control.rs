//! Lowering of statements and control flow: blocks, `if`, loops with
//! their per-evaluation budget, `break`/`continue`, `return`, stores
//! (to promoted locals, memory, or a deferred `Ci`), and statement calls of
//! user functions and builtins.
//!
//! Every function has an `abort` block. A loop whose budget runs out
//! counts one budget stop and jumps to it; in the shader, `abort` runs the
//! normal exit (copy out the outputs, count non-finite results); in a user
//! function it returns status 1, and the caller, seeing a non-zero status
//! after the call, jumps to its own `abort` (`calls`).
//!
//! Imports `function` and `calls` of `lower/`.

use cranelift_codegen::ir::{self as clif, InstBuilder, types};
use nimbus_lang::ir::{self, Expression, Statement};

use super::calls::{builtin_name, message_kind};
use super::function::{LoopTargets, Lower, Lowered, Storage, mem};
use crate::abi::ExecContext;
use crate::error::JitError;

impl<'m> Lower<'_, '_, 'm> {
    fn is_open(&self) -> bool {
        // A block is open if it has no terminator yet.
        match self.builder.current_block() {
            Some(blk) => match self.builder.func.layout.last_inst(blk) {
                Some(inst) => !self.builder.func.dfg.insts[inst].opcode().is_terminator(),
                None => true,
            },
            None => false,
        }
    }

    pub(super) fn jump_if_open(&mut self, to: clif::Block) {
        if self.is_open() {
            self.builder.ins().jump(to, &[]);
        }
    }

    /// After a terminator, continue in a fresh (unreachable) block so the
    /// statements that follow still lower.
    fn dead_block(&mut self) {
        let blk = self.builder.create_block();
        self.builder.switch_to_block(blk);
    }

    pub(super) fn block(&mut self, blk: &'m ir::Block) -> Result<(), JitError> {
        for (i, stmt) in blk.stmts.iter().enumerate() {
            if !self.is_open() {
                self.dead_block();
            }
            self.span = blk.spans.get(i).copied().unwrap_or(nimbus_lang::span::Span::DUMMY);
            self.statement(stmt)?;
        }
        Ok(())
    }

    fn statement(&mut self, stmt: &'m Statement) -> Result<(), JitError> {
        match stmt {
            Statement::Emit(range) => {
                if range.end as usize > self.function.expressions.len() {
                    return Err(JitError::InvalidIr("emit range out of bounds".into()));
                }
                for h in range.iter() {
                    self.emit(h)?;
                }
            }
            Statement::Block(b) => self.block(b)?,
            Statement::If { condition, accept, reject } => {
                let c = self.value(*condition)?;
                let cty = self.ty(*condition)?;
                let c = self.truth(c, cty)?;
                let (then_b, else_b, join) =
                    (self.builder.create_block(), self.builder.create_block(), self.builder.create_block());
                self.builder.ins().brif(c, then_b, &[], else_b, &[]);
                self.builder.switch_to_block(then_b);
                self.block(accept)?;
                self.jump_if_open(join);
                self.builder.switch_to_block(else_b);
                self.block(reject)?;
                self.jump_if_open(join);
                self.builder.switch_to_block(join);
            }
            Statement::Loop { body, continuing, break_if } => {
                let header = self.builder.create_block();
                let body_b = self.builder.create_block();
                let cont_b = self.builder.create_block();
                let exit_b = self.builder.create_block();
                let stop_b = self.builder.create_block();
                self.builder.ins().jump(header, &[]);
                // Each iteration spends one unit of the evaluation's budget.
                self.builder.switch_to_block(header);
                let left =
                    self.builder.ins().load(types::I64, mem(), self.ctx, ExecContext::offset_budget_left());
                self.builder.ins().brif(left, body_b, &[], stop_b, &[]);
                self.builder.set_cold_block(stop_b);
                self.builder.switch_to_block(stop_b);
                let one = self.builder.ins().iconst(types::I64, 1);
                self.ctx_add(ExecContext::offset_budget_stops(), one);
                self.builder.ins().jump(self.abort, &[]);
                self.builder.switch_to_block(body_b);
                let left = self.builder.ins().iadd_imm_s(left, -1);
                self.builder.ins().store(mem(), left, self.ctx, ExecContext::offset_budget_left());
                self.loops.push(LoopTargets { continue_to: cont_b, break_to: exit_b });
                self.block(body)?;
                self.jump_if_open(cont_b);
                self.builder.switch_to_block(cont_b);
                self.block(continuing)?;
                self.loops.pop();
                if self.is_open() {
                    match break_if {
                        Some(c) => {
                            let v = self.value(*c)?;
                            let cty = self.ty(*c)?;
                            let t = self.truth(v, cty)?;
                            self.builder.ins().brif(t, exit_b, &[], header, &[]);
                        }
                        None => {
                            self.builder.ins().jump(header, &[]);
                        }
                    }
                }
                self.builder.switch_to_block(exit_b);
            }
            Statement::Break => {
                let targets =
                    self.loops.last().ok_or_else(|| JitError::InvalidIr("break outside a loop".into()))?;
                let to = targets.break_to;
                self.builder.ins().jump(to, &[]);
            }
            Statement::Continue => {
                let targets =
                    self.loops.last().ok_or_else(|| JitError::InvalidIr("continue outside a loop".into()))?;
                let to = targets.continue_to;
                self.builder.ins().jump(to, &[]);
            }
            Statement::Return { value } => {
                if let Some(v) = value {
                    let ptr = self
                        .ret_ptr
                        .ok_or_else(|| JitError::InvalidIr("the shader returns a value".into()))?;
                    let rv = self.value(*v)?;
                    let ty = self.function.result;
                    self.store(ptr, ty, rv)?;
                }
                self.builder.ins().jump(self.exit, &[]);
            }
            Statement::Store { pointer, value } => {
                let ty = self.ty(*pointer)?;
                let v = self.value(*value)?;
                let vty = self.ty(*value)?;
                let v = self.coerce(v, vty, ty)?;
                if let (Some((vars, count)), Some((h, n)), Expression::Global(ir::Global::Ci)) =
                    (self.deferred_ci, self.ci_plan.deferred, self.expr(*pointer)?)
                    && h == Some(*value)
                {
                    // The one store of a deferred Ci: the epilogue writes it.
                    let Lowered::Closure(s) = v else {
                        return Err(JitError::InvalidIr("a deferred Ci store of a closure in memory".into()));
                    };
                    self.def_shape(vars, s)?;
                    let c = self.builder.ins().iconst(types::I32, n as i64);
                    self.builder.def_var(count, c);
                    return Ok(());
                }
                match (self.promoted_local(*pointer)?, v) {
                    (Some(Storage::Scalar(var)), Lowered::Scalar(x)) => self.builder.def_var(var, x),
                    (Some(Storage::Triple(vars)), Lowered::Triple(t)) => {
                        for (var, x) in vars.into_iter().zip(t) {
                            self.builder.def_var(var, x);
                        }
                    }
                    (Some(_), _) => return Err(JitError::InvalidIr("store of the wrong shape".into())),
                    (None, v) => {
                        let addr = self.pointer(*pointer)?;
                        self.store(addr, ty, v)?;
                    }
                }
            }
            Statement::Call { function, arguments, result } => self.call(*function, arguments, *result)?,
            Statement::CallBuiltin { func, arguments, result } => {
                let name = builtin_name(*func)?;
                if let Some(done) = self.output_builtin(name, arguments, *result)? {
                    return Ok(done);
                }
                if let (Some(kind), None) = (message_kind(name), result) {
                    return self.message(kind, name, arguments);
                }
                if !self.fast_builtin(name, arguments, result.map(|r| self.ty(r)).transpose()?)? {
                    let Some(r) = result else {
                        return Err(JitError::Unsupported(format!("builtin `{name}` as a statement")));
                    };
                    let rty = self.ty(*r)?;
                    let v = match self.direct_builtin(name, arguments, rty)? {
                        Some(v) => v,
                        None => self.generic_builtin(name, arguments, rty)?,
                    };
                    self.set_value(*r, v)?;
                    return Ok(());
                }
                let mut args = Vec::with_capacity(arguments.len());
                for a in arguments {
                    if self.is_pointer(*a)? {
                        return Err(JitError::Unsupported(format!("builtin `{name}` with output arguments")));
                    }
                    args.push((self.value(*a)?, self.ty(*a)?));
                }
                let Some(r) = result else {
                    return Err(JitError::Unsupported(format!("builtin `{name}` as a statement")));
                };
                let rty = self.ty(*r)?;
                let v = self.builtin(name, &args, rty)?;
                self.set_value(*r, v)?;
            }
        }
        Ok(())
    }
}
