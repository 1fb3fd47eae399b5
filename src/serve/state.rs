//! What the server's threads share: the [`State`] the page reads, and
//! [`Shared`], which holds it with the pending change, the cancel flag of
//! the render in flight and the wake-up condition variable.
//!
//! Imports only `session` and `params` (the change and the controls it
//! carries); the HTTP side, the watcher and the worker import this.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Instant;

use serde_json::{Value, json};

use super::params::Control;
use super::session::Change;

/// What the page reads (`GET /api/status`, the event stream, the image).
#[derive(Clone, Debug, Default)]
pub struct State {
    /// Grows by one with every new image.
    pub generation: u64,
    /// Grows by one with every change taken (a save, posted values).
    pub revision: u64,
    /// The revision the current image was rendered from.
    pub image_revision: u64,
    pub png: Arc<Vec<u8>>,
    pub width: u32,
    pub height: u32,
    /// `preview` or `final`, and their samples per pixel so far / goal.
    pub stage: &'static str,
    pub spp: u32,
    pub target_spp: u32,
    /// Estimated relative RMSE of the current image.
    pub rel_error: Option<f64>,
    /// Time of the last build (compile, link, JIT, fields).
    pub compile_ms: f64,
    /// What the last build rebuilt, for the status line.
    pub rebuilt: String,
    /// The last build's error (rendered diagnostic), if it failed.
    pub error: Option<String>,
    /// True while the worker builds or renders.
    pub busy: bool,
    pub controls: Vec<Control>,
    /// Milliseconds from the change to its first image, last revision.
    pub first_image_ms: Option<f64>,
}

impl State {
    pub fn status_json(&self) -> Value {
        json!({
            "generation": self.generation,
            "revision": self.revision,
            "image_revision": self.image_revision,
            "width": self.width,
            "height": self.height,
            "stage": self.stage,
            "spp": self.spp,
            "target_spp": self.target_spp,
            "rel_error": self.rel_error,
            "compile_ms": self.compile_ms,
            "rebuilt": self.rebuilt,
            "error": self.error,
            "busy": self.busy,
            "first_image_ms": self.first_image_ms,
        })
    }
}

/// State shared by the server, the watcher and the worker.
pub struct Shared {
    state: Mutex<State>,
    /// Wakes the worker (a change) and the event streams (a new state).
    pub wake: Condvar,
    pending: Mutex<(Change, Option<Instant>)>,
    cancel: Mutex<Arc<AtomicBool>>,
    pub shutdown: AtomicBool,
}

impl Shared {
    pub(super) fn new() -> Shared {
        Shared {
            state: Mutex::new(State { stage: "starting", ..State::default() }),
            wake: Condvar::new(),
            pending: Mutex::new((Change::default(), None)),
            cancel: Mutex::new(Arc::new(AtomicBool::new(false))),
            shutdown: AtomicBool::new(false),
        }
    }

    pub fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queues a change and cancels the render in flight.
    pub fn submit(&self, c: Change) {
        self.submit_at(c, Instant::now());
    }

    /// [`Shared::submit`] of a change first seen at `t`.
    pub fn submit_at(&self, c: Change, t: Instant) {
        {
            let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
            p.0.merge(c);
            p.1.get_or_insert(t);
        }
        self.cancel.lock().unwrap_or_else(|e| e.into_inner()).store(true, Ordering::SeqCst);
        let _st = self.state();
        self.wake.notify_all();
    }

    /// The pending change and when it was first seen, if any (it is then
    /// no longer pending).
    pub(super) fn take(&self) -> Option<(Change, Instant)> {
        let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        let t = p.1.take()?;
        Some((std::mem::take(&mut p.0), t))
    }

    pub(super) fn has_pending(&self) -> bool {
        self.pending.lock().unwrap_or_else(|e| e.into_inner()).1.is_some()
    }

    /// Makes `cancel` the flag the next submitted change sets: the
    /// render starting now.
    pub(super) fn set_cancel(&self, cancel: Arc<AtomicBool>) {
        *self.cancel.lock().unwrap_or_else(|e| e.into_inner()) = cancel;
    }

    /// Changes the state and wakes the event streams.
    pub fn update(&self, f: impl FnOnce(&mut State)) {
        let mut st = self.state();
        f(&mut st);
        self.wake.notify_all();
    }
}
