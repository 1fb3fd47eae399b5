//! The live shader editor behind `nimbus serve` (the command,
//! `src/cmd/serve.rs`, parses its arguments and calls [`start`]): a local
//! HTTP server shows the scene's image, refined progressively, re-rendered
//! the moment a file the scene reads is saved or a parameter is moved on
//! the page.
//!
//! Threads: the HTTP server (`http`), a file watcher (`watch`), and one
//! render worker (here) that owns the [`Session`](session::Session). They
//! share [`Shared`]: a mutex over the [`State`] the page reads, a condition
//! variable that wakes the worker and the event streams, and the cancel
//! flag of the render in flight. A change (a save, a parameter) is queued
//! as a [`Change`](session::Change) and cancels the render in flight; the
//! worker rebuilds what changed ([`session`] says what that is), then
//! renders two stages, each as progressive passes (1, 1, 2, 4, ... spp):
//! the `preview` preset (as `nimbus render --preview`: longer side 160,
//! coarse fields, 4 spp) and then the scene's own settings up to its spp.
//! Every finished pass is a new image: `generation` grows by one. A build
//! that fails keeps the last good image and sets `error` (the loader's
//! located diagnostic: `file:line:col`, the source line, the span). A
//! panic in a build or render is caught and shown as an error; the worker
//! goes on with the next change.
//!
//! Crates, and why:
//! - `tiny_http`: a small, synchronous, maintained HTTP/1.1 server with no
//!   async runtime. This server has one user on the loopback, a handful
//!   of endpoints and one long-lived event stream; a thread per request is
//!   the simplest correct design, and an async stack (axum: tokio, hyper,
//!   tower) would add a minute of build on CI's two cores for nothing.
//! - `notify`: the standard cross-platform file watcher (inotify here).
//! - `serde_json` (already a dependency) for the API, `png` for the image.
//!
//! Security (the server runs code a page can reach, on a developer's
//! machine): it binds 127.0.0.1 unless told otherwise; it serves only its
//! compiled-in assets and the image, routed by exact path, so no request
//! path reaches the file system; it refuses a request whose `Host` is not
//! its own address (DNS rebinding) or whose `Origin`, when present, is not
//! its own; posted values are validated by type and range; bodies are
//! limited to [`http::MAX_BODY`]; bad JSON is a 400 (`http` has the tests).
//!
//! Imports: the scene goes through [`crate::render`] (loading with the
//! preview's options, the partial rebuild [`crate::render::with_media`],
//! the passes, the PNG); the children import one another in the order
//! declared here (`params`, `session`, `state`, `watch`, `http`), and none
//! imports this file.

pub mod params;
pub mod session;
pub mod state;
pub mod watch;
pub mod http;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use nimbus_runtime::film::Film;

use crate::render::{png_bytes_fast, render_passes};
use session::{Change, Session};
pub use state::{Shared, State};

/// A running server: its address, and the handle to stop it.
pub struct Running {
    pub addr: SocketAddr,
    pub shared: Arc<Shared>,
    threads: Vec<std::thread::JoinHandle<()>>,
    server: Arc<tiny_http::Server>,
}

impl Running {
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Stops every thread and waits for them.
    pub fn stop(self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        self.shared.submit(Change::default());
        self.server.unblock();
        for t in self.threads {
            let _ = t.join();
        }
    }
}

/// Starts the server, the watcher and the worker.
pub fn start(scene: PathBuf, addr: SocketAddr, threads: usize) -> Result<Running, String> {
    let server = tiny_http::Server::http(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
    let addr = server.server_addr().to_ip().ok_or("the server has no IP address")?;
    let server = Arc::new(server);
    let shared = Arc::new(Shared::new());
    let session = Session::new(&scene);
    let watcher = watch::Watcher::new(shared.clone()).map_err(|e| format!("cannot watch files: {e}"))?;
    let mut handles = Vec::new();
    {
        let (sh, srv) = (shared.clone(), server.clone());
        handles.push(std::thread::spawn(move || http::serve(&srv, &sh, addr)));
    }
    {
        let sh = shared.clone();
        handles.push(std::thread::spawn(move || worker(session, watcher, &sh, threads)));
    }
    // The first build.
    shared.submit(Change::default());
    Ok(Running { addr, shared, threads: handles, server })
}

/// The render worker: waits for a change, rebuilds, renders both stages.
fn worker(mut session: Session, mut watcher: watch::Watcher, shared: &Shared, threads: usize) {
    loop {
        // Wait for a change.
        let (change, since, revision) = {
            let mut st = shared.state();
            loop {
                if shared.shutdown.load(Ordering::SeqCst) {
                    return;
                }
                if let Some((c, t)) = shared.take() {
                    st.revision += 1;
                    st.busy = true;
                    break (c, t, st.revision);
                }
                st.busy = false;
                shared.wake.notify_all();
                st = shared.wake.wait(st).unwrap_or_else(|e| e.into_inner());
            }
        };
        let cancel = Arc::new(AtomicBool::new(false));
        shared.set_cancel(cancel.clone());
        if shared.has_pending() {
            // A change arrived meanwhile: take it too, after this build.
            cancel.store(true, Ordering::SeqCst);
        }
        // A panic in a build or a render is reported, not fatal: the
        // server goes on with the next change.
        let job = Job { change: &change, since, revision, cancel: &cancel, threads };
        let run = std::panic::AssertUnwindSafe(|| process(&mut session, &mut watcher, shared, &job));
        if std::panic::catch_unwind(run).is_err() {
            shared.update(|st| {
                st.error = Some("internal error: the build or render panicked (see the terminal)".into())
            });
        }
    }
}

/// One change to build and render.
struct Job<'a> {
    change: &'a Change,
    since: Instant,
    revision: u64,
    cancel: &'a AtomicBool,
    threads: usize,
}

/// Takes the change, then builds and renders stage by stage.
fn process(session: &mut Session, watcher: &mut watch::Watcher, shared: &Shared, job: &Job) {
    let Job { change, since, revision, cancel, threads } = *job;
    if let Err(e) = session.take_change(change) {
        shared.update(|st| st.error = Some(e));
        return;
    }
    // Stage by stage: the preview's build and first pass come before
    // the final stage is built (the first image sooner).
    let mut compile_ms = 0.0;
    let mut first = true;
    let mut refreshed = false;
    for k in 0..session.stages.len() {
        if cancel.load(Ordering::SeqCst) {
            break;
        }
        if k == 1 {
            refresh(session, watcher, shared);
            refreshed = true;
        }
        match session.build_stage(k) {
            Err(e) => {
                shared.update(|st| st.error = Some(e));
                break;
            }
            Ok(b) => {
                compile_ms += b.compile_ms;
                shared.update(|st| {
                    st.error = None;
                    st.compile_ms = compile_ms;
                    if k == 0 {
                        st.rebuilt = match &b.rebuilt {
                            None => "scene".into(),
                            Some(v) if v.is_empty() => "nothing".into(),
                            Some(v) => {
                                let names: Vec<String> =
                                    v.iter().map(|i| format!("volume {}", i + 1)).collect();
                                names.join(", ")
                            }
                        };
                    }
                });
            }
        }
        let stage = &session.stages[k];
        let Some(scene) = &stage.scene else { continue };
        let mut scene = scene.clone();
        let target = scene.settings.spp;
        let s = &mut scene.settings;
        s.threads = threads;
        s.sampling.target_error = None;
        s.sampling.time_limit = Some(1e9);
        s.sampling.max_spp = Some(target);
        let name = stage.name;
        let mut on_pass = |film: &Film, spp: u32| {
            if cancel.load(Ordering::SeqCst) {
                return;
            }
            // Encoding into memory cannot fail in practice; if it did, the
            // page keeps the previous pass's image.
            let Ok(png) = png_bytes_fast(film) else { return };
            let png = Arc::new(png);
            let rel = film.relative_rmse();
            shared.update(|st| {
                st.generation += 1;
                st.image_revision = revision;
                st.png = png;
                st.width = film.width;
                st.height = film.height;
                st.stage = name;
                st.spp = spp;
                st.target_spp = target;
                st.rel_error = rel;
                if first {
                    st.first_image_ms = Some(since.elapsed().as_secs_f64() * 1e3);
                }
            });
            first = false;
        };
        if let Err(e) = render_passes(&scene, cancel, &mut on_pass) {
            shared.update(|st| st.error = Some(e));
            break;
        }
    }
    if !refreshed {
        refresh(session, watcher, shared);
    }
}

/// Watches the files the scene reads now and publishes its controls.
fn refresh(session: &mut Session, watcher: &mut watch::Watcher, shared: &Shared) {
    session.refresh();
    watcher.watch(&session.watched());
    shared.update(|st| st.controls = session.controls.clone());
}
