//! `nimbus serve SCENE.toml [--port P] [--host H]`: live shader editing in
//! a browser. A local HTTP server shows the scene's image, refined
//! progressively, re-rendered the moment a file the scene reads is saved
//! or a parameter is moved on the page.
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

pub mod http;
pub mod params;
pub mod session;
pub mod watch;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use nimbus_runtime::film::Film;
use nimbus_runtime::render::{Progress, render_with};
use serde_json::{Value, json};

use session::{Change, Session};

#[derive(clap::Args)]
pub struct Args {
    /// The scene file (TOML).
    pub scene: PathBuf,
    /// Port (0: any free port; the URL is printed).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to bind. Anything but the loopback exposes the server to
    /// the network: only with care.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: std::net::IpAddr,
    /// Render threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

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
    pub controls: Vec<params::Control>,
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
    fn new() -> Shared {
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

    fn take(&self) -> Option<(Change, Instant)> {
        let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        let t = p.1.take()?;
        Some((std::mem::take(&mut p.0), t))
    }

    fn has_pending(&self) -> bool {
        self.pending.lock().unwrap_or_else(|e| e.into_inner()).1.is_some()
    }

    /// Changes the state and wakes the event streams.
    pub fn update(&self, f: impl FnOnce(&mut State)) {
        let mut st = self.state();
        f(&mut st);
        self.wake.notify_all();
    }
}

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

pub fn run(args: Args) -> ExitCode {
    if !args.scene.is_file() {
        eprintln!("error: {}: no such scene file", args.scene.display());
        return ExitCode::FAILURE;
    }
    let running = match start(args.scene.clone(), SocketAddr::new(args.host, args.port), args.threads) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if !args.host.is_loopback() {
        eprintln!("warning: serving on {}, which other machines may reach", args.host);
    }
    // Tests read this line for the port.
    println!("nimbus serve: {} on {}", args.scene.display(), running.url());
    let cancel = nimbus_runtime::render::install_ctrlc();
    while !cancel.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
    }
    running.stop();
    ExitCode::SUCCESS
}

/// PNG bytes of the film's beauty (8-bit sRGB, as `nimbus render` writes).
fn encode_png(film: &Film) -> Vec<u8> {
    let mut data = Vec::with_capacity(film.width as usize * film.height as usize * 3);
    for y in 0..film.height {
        for x in 0..film.width {
            data.extend(film.rgb(x, y).map(nimbus_runtime::output::srgb8));
        }
    }
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, film.width, film.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    // Speed over size: the image is re-sent after every pass.
    enc.set_compression(png::Compression::Fast);
    if let Ok(mut w) = enc.write_header() {
        let _ = w.write_image_data(&data);
    }
    out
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
        *shared.cancel.lock().unwrap_or_else(|e| e.into_inner()) = cancel.clone();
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
            let png = Arc::new(encode_png(film));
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
        if let Err(e) = render_with(&scene, Progress::Quiet, cancel, Some(&mut on_pass)) {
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
