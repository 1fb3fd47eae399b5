//! `printf`, `warning` and `error` in compiled shaders: the call sites.
//!
//! A call site is lowered to one call of [`nimbus_message`] with a
//! [`MessageCall`] descriptor (built at compile time, owned by the compiled
//! shader) and a buffer holding the argument values. The shim counts the
//! message in [`ExecContext::messages`] and, if the context has a
//! [`MessageLog`](crate::log::MessageLog) (`ExecContext::log`, null by default), hands it over.
//!
//! Formatting is the interpreter's own [`format_osl`] on the same values, so
//! the text is identical to what `nimbus_lang::interp` records; a message is
//! formatted only if the log will keep it, so a shader printing in a hot
//! loop costs one counter bump per call once its quota is spent (see `log`).
//!
//! Imports `strings` and `abi` (and fills `log`'s `MessageLog`).

use std::sync::Arc;

use nimbus_lang::interp::{Message, MessageKind, Value, format_osl};
use nimbus_lang::span::Span;

use crate::abi::{ARG_STRIDE, ExecContext};
use crate::strings::StringTable;

/// How one argument of a message is stored in the argument buffer.
#[derive(Clone, Debug, PartialEq)]
pub enum MsgArg {
    /// An `i32` at the start of the entry.
    Int,
    /// An `f32`.
    Float,
    /// Three `f32`.
    Triple,
    /// A pointer to 16 `f32`.
    Matrix,
    /// A string id (`i32`), resolved through the shader's string table.
    Str,
    /// A compile-time constant string; nothing is stored.
    ConstStr(String),
    /// A pointer to `n` consecutive elements of this kind (`Int`, `Float`,
    /// `Triple` or `Str`).
    Array(Box<MsgArg>, u32),
}

impl MsgArg {
    fn elem_size(&self) -> usize {
        match self {
            MsgArg::Triple => 12,
            MsgArg::Matrix => 64,
            _ => 4,
        }
    }

    /// # Safety
    /// `p` points to a readable value of this (non-array) kind.
    unsafe fn read(&self, p: *const u8, table: &StringTable) -> Value {
        // SAFETY: see the function docs; read unaligned, no layout assumed.
        unsafe {
            match self {
                MsgArg::Int => Value::Int((p as *const i32).read_unaligned()),
                MsgArg::Float => Value::Float((p as *const f32).read_unaligned()),
                MsgArg::Triple => Value::Triple((p as *const [f32; 3]).read_unaligned()),
                MsgArg::Matrix => Value::Matrix((p as *const [f32; 16]).read_unaligned()),
                MsgArg::Str => {
                    Value::String(table.get((p as *const i32).read_unaligned()).unwrap_or_default())
                }
                MsgArg::ConstStr(s) => Value::String(s.clone()),
                MsgArg::Array(..) => Value::Aggregate(Vec::new()),
            }
        }
    }
}

/// The compile-time descriptor of one `printf`/`warning`/`error` call.
pub struct MessageCall {
    pub kind: MessageKind,
    pub shader: Arc<str>,
    pub span: Span,
    /// The format string first, then the other arguments.
    pub args: Vec<MsgArg>,
    /// The compiled shader's string table (outlives the code).
    pub table: *const StringTable,
}

impl MessageCall {
    /// # Safety
    /// `buf` is laid out as the lowering writes it for `self.args`, and
    /// `self.table` is live.
    unsafe fn values(&self, buf: *const u8) -> Vec<Value> {
        // SAFETY: see the function docs.
        let table = unsafe { &*self.table };
        let mut out = Vec::with_capacity(self.args.len());
        for (i, a) in self.args.iter().enumerate() {
            // SAFETY: see the function docs.
            unsafe {
                let entry = buf.add(i * ARG_STRIDE as usize);
                out.push(match a {
                    MsgArg::Matrix => a.read((entry as *const *const u8).read_unaligned(), table),
                    MsgArg::Array(e, n) => {
                        let base = (entry as *const *const u8).read_unaligned();
                        Value::Aggregate(
                            (0..*n as usize).map(|k| e.read(base.add(k * e.elem_size()), table)).collect(),
                        )
                    }
                    _ => a.read(entry, table),
                });
            }
        }
        out
    }
}

/// Emits one message (see the module docs).
///
/// # Safety
/// `ctx` is the evaluation's exclusive context, whose `log` is null or a
/// live, exclusively used [`MessageLog`](crate::log::MessageLog); `call` is a live descriptor and
/// `args` its argument buffer.
pub unsafe extern "C" fn nimbus_message(ctx: *mut ExecContext, call: *const MessageCall, args: *const u8) {
    // SAFETY: see the function docs.
    unsafe {
        let ctx = &mut *ctx;
        ctx.messages += 1;
        let Some(log) = ctx.log.as_mut() else { return };
        let call = &*call;
        if !log.admit(&call.shader) {
            return;
        }
        let vals = call.values(args);
        let fmt = match vals.first() {
            Some(Value::String(s)) => s.as_str(),
            _ => "",
        };
        let text = format_osl(fmt, vals.get(1..).unwrap_or(&[]));
        log.push(Message { kind: call.kind, shader: call.shader.to_string(), text, span: call.span });
    }
}
