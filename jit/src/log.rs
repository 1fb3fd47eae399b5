//! The message log of compiled shaders' `printf`, `warning` and `error`:
//! where the messages of one thread's evaluations go.
//!
//! An `ExecContext` (`abi`) points to a [`MessageLog`] or is null (messages
//! only counted); the message shim (`message`) hands each message to it.
//!
//! Rate limit: a [`MessageLog`] keeps the first `limit` messages of each
//! shader (by shader name) and then only counts them
//! ([`MessageLog::suppressed`]). A log is meant to be per thread (one per
//! `ExecContext`); it is not shared, so no locking is needed. Like `error()`
//! in OSL, a message never stops the shader.
//!
//! Imports nothing of the crate (`abi` names it).

use std::sync::Arc;

use nimbus_lang::interp::Message;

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
    pub(crate) fn admit(&mut self, shader: &Arc<str>) -> bool {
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

    pub(crate) fn push(&mut self, m: Message) {
        if let Some(s) = &mut self.sink {
            s.message(&m);
        }
        self.kept.push(m);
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
