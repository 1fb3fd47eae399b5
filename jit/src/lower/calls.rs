//! How generated code calls out: user functions (copy-in, copy-out, the
//! status check), shims through the module's imports ([`Lower::call_shim`],
//! the argument blocks of `abi::ARG_STRIDE`), pure builtins through the
//! generic shim (`builtins::nimbus_generic`), and `printf`/`warning`/
//! `error` through the message shim (`message`). Also which builtins have
//! a fast form ([`Lower::fast_builtin`], lowered in `math`).
//!
//! User functions are separate Cranelift functions with the signature
//! `(globals, ci, ctx, ret_ptr, arg_ptr...) -> i32 status`; the caller
//! copies each input argument into a fresh slot (copy-in) and passes
//! `output` arguments through a fresh slot copied back after the call
//! (copy-out), as the IR specifies. A non-zero status (the callee stopped
//! on the loop budget) jumps to the caller's own `abort`.
//!
//! Imports `function` of `lower/`.

use cranelift_codegen::ir::{InstBuilder, StackSlot, StackSlotData, StackSlotKind, Value, types};
use cranelift_module::Module;
use nimbus_lang::builtins::TABLE;
use nimbus_lang::interp::MessageKind;
use nimbus_lang::ir::{self, Expression, Handle, Literal};
use nimbus_lang::types::{BaseType, Type};

use super::function::{Lower, Lowered, PTR, Repr, repr};
use crate::abi::ARG_STRIDE;
use crate::builtins;
use crate::error::JitError;
use crate::message::{MessageCall, MsgArg};

impl Lower<'_, '_, '_> {
    pub(super) fn call(
        &mut self,
        function: Handle<ir::Function>,
        arguments: &[Handle<Expression>],
        result: Option<Handle<Expression>>,
    ) -> Result<(), JitError> {
        let module = self.module();
        if function.index() >= module.functions.len() {
            return Err(JitError::InvalidIr("call of an unknown function".into()));
        }
        let callee = &module.functions[function];
        if callee.arguments.len() != arguments.len() {
            return Err(JitError::InvalidIr(format!(
                "call of {} with {} arguments",
                callee.name,
                arguments.len()
            )));
        }
        let fref = match self.func_refs.get(&function) {
            Some(r) => *r,
            None => {
                let id =
                    *self.shared.func_ids.get(&function).ok_or_else(|| {
                        JitError::InvalidIr(format!("function {} not declared", callee.name))
                    })?;
                let r = self.shared.jit.declare_func_in_func(id, self.builder.func);
                self.func_refs.insert(function, r);
                r
            }
        };
        let ret = if callee.result != Type::VOID {
            let size = self.size(callee.result)?;
            let p = self.temp(size);
            self.zero(p, size);
            p
        } else {
            self.builder.ins().iconst(PTR, 0)
        };
        let mut call_args = vec![self.globals, self.ci, self.ctx, ret];
        let mut copy_back = Vec::new();
        for (param, &a) in callee.arguments.iter().zip(arguments) {
            let size = self.size(param.ty)?;
            let tmp = self.temp(size);
            if param.is_output {
                let p = self.pointer(a)?;
                self.copy(tmp, p, size);
                copy_back.push((p, tmp, size));
            } else {
                let v = self.value(a)?;
                let vty = self.ty(a)?;
                let v = self.coerce(v, vty, param.ty)?;
                self.store(tmp, param.ty, v)?;
            }
            call_args.push(tmp);
        }
        let inst = self.builder.ins().call(fref, &call_args);
        let status = self.builder.inst_results(inst)[0];
        for (p, tmp, size) in copy_back {
            self.copy(p, tmp, size);
        }
        if let Some(r) = result {
            let v = self.load(ret, callee.result, None)?;
            self.set_value(r, v)?;
        }
        let cont = self.builder.create_block();
        self.builder.ins().brif(status, self.abort, &[], cont, &[]);
        self.builder.switch_to_block(cont);
        Ok(())
    }

    pub(super) fn call_shim(
        &mut self,
        name: &'static str,
        args: &[Value],
    ) -> Result<Option<Value>, JitError> {
        let fref = match self.shim_refs.get(name) {
            Some(r) => *r,
            None => {
                let id = self.shared.shim_id(name)?;
                let r = self.shared.jit.declare_func_in_func(id, self.builder.func);
                self.shim_refs.insert(name, r);
                r
            }
        };
        self.shared.shim_calls.push(name);
        let inst = self.builder.ins().call(fref, args);
        Ok(self.builder.inst_results(inst).first().copied())
    }

    /// Stores argument values into `buf`, value `i` at `i * ARG_STRIDE` (a
    /// scalar, a triple's three scalars, or a pointer to memory): the
    /// argument block that the generic and message shims read.
    fn store_args(&mut self, vals: &[Option<Lowered>], buf: StackSlot) {
        for (i, v) in vals.iter().enumerate() {
            let off = (i as u32 * ARG_STRIDE) as i32;
            match v {
                None => {}
                Some(Lowered::Scalar(x)) | Some(Lowered::Memory(x)) => {
                    self.builder.ins().stack_store(PTR, *x, buf, off);
                }
                Some(Lowered::Triple(t)) => {
                    for (k, x) in t.iter().enumerate() {
                        self.builder.ins().stack_store(PTR, *x, buf, off + 4 * k as i32);
                    }
                }
                // No builtin or message takes a closure (their argument
                // specs reject it before any value is stored).
                Some(Lowered::Closure(_)) => {}
            }
        }
    }

    /// Whether `name(args) -> rty` has a direct lowering (an inline
    /// sequence or a scalar shim); otherwise it goes through
    /// [`Self::generic_builtin`].
    pub(super) fn fast_builtin(
        &self,
        name: &str,
        args: &[Handle<Expression>],
        rty: Option<Type>,
    ) -> Result<bool, JitError> {
        if builtins::lookup(name, args.len()).is_none() {
            return Ok(false);
        }
        for a in args {
            let t = self.ty(*a)?;
            if t.array.is_some() || !matches!(repr(t)?, Repr::Int | Repr::Float | Repr::Triple) {
                return Ok(false);
            }
        }
        // Int results only for the int forms the direct path implements.
        Ok(match rty {
            Some(t) if repr(t)? == Repr::Int => {
                matches!(name, "min" | "max" | "clamp" | "sign" | "abs" | "fabs")
            }
            Some(t) => matches!(repr(t)?, Repr::Float | Repr::Triple),
            None => false,
        })
    }

    /// A pure builtin through `nimbus_generic` (see `builtins`): the
    /// arguments are stored to a buffer, the result read back.
    pub(super) fn generic_builtin(
        &mut self,
        name: &'static str,
        args: &[Handle<Expression>],
        rty: Type,
    ) -> Result<Lowered, JitError> {
        if name == "isconnected" {
            // No shader network in Nimbus: never connected (as the
            // interpreter).
            return Ok(Lowered::Scalar(self.builder.ins().iconst(types::I32, 0)));
        }
        let mut specs = Vec::with_capacity(args.len());
        let mut vals = Vec::with_capacity(args.len());
        for a in args {
            let ty = self.ty(*a)?;
            if ty.base == BaseType::String && ty.array.is_none() {
                let Expression::Literal(Literal::String(s)) = self.expr(*a)? else {
                    return Err(JitError::Unsupported(format!(
                        "builtin `{name}` with a string argument that is not a constant"
                    )));
                };
                specs.push(builtins::ArgSpec::Str(s.clone()));
                vals.push(None);
                continue;
            }
            let spec = builtins::ArgSpec::of(ty)
                .ok_or_else(|| JitError::Unsupported(format!("builtin `{name}` with a {ty} argument")))?;
            specs.push(spec);
            vals.push(Some(self.value(*a)?));
        }
        let call = builtins::GenericCall::new(name, specs, rty).map_err(JitError::Unsupported)?;
        let size = builtins::GenericCall::result_size(rty)
            .ok_or_else(|| JitError::Unsupported(format!("builtin `{name}` returning {rty}")))?;
        let call = Box::new(call);
        let desc = self.builder.ins().iconst(PTR, &*call as *const builtins::GenericCall as i64);
        self.shared.generic_calls.push(call);
        let buf = self.builder.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            (args.len() as u32).max(1) * ARG_STRIDE,
            3,
        ));
        self.store_args(&vals, buf);
        let out =
            self.builder.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, size, 2));
        let args_addr = self.builder.ins().stack_addr(PTR, buf, 0);
        let out_addr = self.builder.ins().stack_addr(PTR, out, 0);
        self.call_shim("nimbus_generic", &[desc, args_addr, out_addr])?;
        Ok(match repr(rty)? {
            Repr::Int => Lowered::Scalar(self.builder.ins().stack_load(PTR, types::I32, out, 0)),
            Repr::Float => Lowered::Scalar(self.builder.ins().stack_load(PTR, types::F32, out, 0)),
            Repr::Triple => {
                Lowered::Triple([0, 4, 8].map(|o| self.builder.ins().stack_load(PTR, types::F32, out, o)))
            }
            _ => Lowered::Memory(out_addr),
        })
    }

    /// `printf`/`warning`/`error(fmt, ...)` as a statement (see `crate::message`).
    pub(super) fn message(
        &mut self,
        kind: MessageKind,
        name: &'static str,
        args: &[Handle<Expression>],
    ) -> Result<(), JitError> {
        if args.is_empty() {
            return Err(JitError::InvalidIr(format!("{name} needs a format string")));
        }
        let mut specs = Vec::with_capacity(args.len());
        let mut vals = Vec::with_capacity(args.len());
        for a in args {
            let ty = self.ty(*a)?;
            if let Some(s) = self.const_string(*a)? {
                specs.push(MsgArg::ConstStr(s.to_owned()));
                vals.push(None);
                continue;
            }
            let elem = |t: Type| -> Option<MsgArg> {
                Some(match t.base {
                    BaseType::Int => MsgArg::Int,
                    BaseType::Float => MsgArg::Float,
                    BaseType::String => MsgArg::Str,
                    b if b.is_triple() => MsgArg::Triple,
                    BaseType::Matrix => MsgArg::Matrix,
                    _ => return None,
                })
            };
            let spec = match ty.array {
                None => elem(ty),
                Some(n) => match elem(ty.element()) {
                    Some(MsgArg::Matrix) | None => None,
                    Some(e) => Some(MsgArg::Array(Box::new(e), n)),
                },
            }
            .ok_or_else(|| JitError::Unsupported(format!("{name} of a {ty} value")))?;
            specs.push(spec);
            vals.push(Some(self.value(*a)?));
        }
        let call = Box::new(MessageCall {
            kind,
            shader: self.shared.shader_name.clone(),
            span: self.span,
            args: specs,
            table: &*self.shared.strings,
        });
        let desc = self.builder.ins().iconst(PTR, &*call as *const MessageCall as i64);
        self.shared.messages.push(call);
        let (buf, buf_addr) = self.slot(args.len() as u32 * ARG_STRIDE);
        self.store_args(&vals, buf);
        let ctx = self.ctx;
        self.call_shim("nimbus_message", &[ctx, desc, buf_addr])?;
        Ok(())
    }
}

/// The kind of message builtin `name` emits, if it is one.
pub(super) fn message_kind(name: &str) -> Option<MessageKind> {
    Some(match name {
        "printf" => MessageKind::Printf,
        "warning" => MessageKind::Warning,
        "error" => MessageKind::Error,
        _ => return None,
    })
}

/// The name of a resolved builtin, checked against the table (an index
/// out of range must be an error, not a panic).
pub(super) fn builtin_name(r: nimbus_lang::builtins::BuiltinRef) -> Result<&'static str, JitError> {
    TABLE
        .get(r.builtin as usize)
        .map(|b| b.name)
        .ok_or_else(|| JitError::InvalidIr(format!("builtin #{} is not in the builtin table", r.builtin)))
}
