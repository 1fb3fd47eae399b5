//! `printf`, `warning` and `error` in compiled shaders.
//!
//! A call site is lowered to one call of [`nimbus_message`] with a
//! [`MessageCall`] descriptor (built at compile time, owned by the compiled
//! shader) and a buffer holding the argument values. The shim counts the
//! message in [`ExecContext::messages`] and, if the context has a
//! [`MessageLog`] (`ExecContext::log`, null by default), hands it over.
//!
//! Formatting is the interpreter's own [`format_osl`] on the same values, so
//! the text is identical to what `nimbus_lang::interp` records; a message is
//! formatted only if the log will keep it, so a shader printing in a hot
//! loop costs one counter bump per call once its quota is spent.
//!
//! Rate limit: a [`MessageLog`] keeps the first `limit` messages of each
//! shader (by shader name) and then only counts them
//! ([`MessageLog::suppressed`]). A log is meant to be per thread (one per
//! `ExecContext`); it is not shared, so no locking is needed. Like `error()`
//! in OSL, a message never stops the shader.

use std::sync::Arc;

use nimbus_lang::interp::{Message, MessageKind, Value, format_osl};
use nimbus_lang::span::Span;

use crate::StringTable;
use crate::abi::{ARG_STRIDE, ExecContext};

/// Where a message goes besides the log's own list (e.g. stderr).
pub trait LogSink: Send {
    fn message(&mut self, m: &Message);
}

impl<F: FnMut(&Message) + Send> LogSink for F {
    fn message(&mut self, m: &Message) {
        self(m)
    }
}

/// Per-thread message log with a per-shader rate limit (see the module
/// docs).
pub struct MessageLog {
    limit: u64,
    kept: Vec<Message>,
    /// Shader name, messages kept, messages suppressed.
    counts: Vec<(Arc<str>, u64, u64)>,
    sink: Option<Box<dyn LogSink>>,
}

impl std::fmt::Debug for MessageLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MessageLog")
            .field("limit", &self.limit)
            .field("kept", &self.kept)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl MessageLog {
    /// Default quota per shader: the interpreter's per-evaluation limit.
    pub const DEFAULT_LIMIT: u64 = nimbus_lang::interp::MAX_MESSAGES as u64;

    /// A log keeping the first `limit` messages of each shader.
    pub fn new(limit: u64) -> MessageLog {
        MessageLog { limit, kept: Vec::new(), counts: Vec::new(), sink: None }
    }

    /// Also passes every kept message to `sink` as it arrives.
    pub fn with_sink(mut self, sink: impl LogSink + 'static) -> MessageLog {
        self.sink = Some(Box::new(sink));
        self
    }

    /// The kept messages, oldest first.
    pub fn messages(&self) -> &[Message] {
        &self.kept
    }

    /// Removes and returns the kept messages (the quotas stay spent).
    pub fn take_messages(&mut self) -> Vec<Message> {
        std::mem::take(&mut self.kept)
    }

    /// Messages of shader `shader` counted but not kept.
    pub fn suppressed(&self, shader: &str) -> u64 {
        self.counts.iter().find(|(n, _, _)| &**n == shader).map_or(0, |c| c.2)
    }

    /// Messages of all shaders counted but not kept.
    pub fn suppressed_total(&self) -> u64 {
        self.counts.iter().map(|c| c.2).sum()
    }

    /// Whether a message of `shader` would be kept; counts it either way.
    fn admit(&mut self, shader: &Arc<str>) -> bool {
        let i = match self.counts.iter().position(|(n, _, _)| Arc::ptr_eq(n, shader) || n == shader) {
            Some(i) => i,
            None => {
                self.counts.push((shader.clone(), 0, 0));
                self.counts.len() - 1
            }
        };
        let c = &mut self.counts[i];
        if c.1 < self.limit {
            c.1 += 1;
            true
        } else {
            c.2 += 1;
            false
        }
    }

    fn push(&mut self, m: Message) {
        if let Some(s) = &mut self.sink {
            s.message(&m);
        }
        self.kept.push(m);
    }
}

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
/// live, exclusively used [`MessageLog`]; `call` is a live descriptor and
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quota_is_per_shader() {
        let mut log = MessageLog::new(2);
        let (a, b): (Arc<str>, Arc<str>) = ("a".into(), "b".into());
        let got: Vec<bool> = (0..4).map(|_| log.admit(&a)).collect();
        assert_eq!(got, [true, true, false, false]);
        assert!(log.admit(&b));
        // Equal names share a quota even through different Arcs.
        assert!(!log.admit(&Arc::from("a")));
        assert_eq!(log.suppressed("a"), 3);
        assert_eq!(log.suppressed("b"), 0);
        assert_eq!(log.suppressed_total(), 3);
    }
}
