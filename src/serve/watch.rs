//! Watching the scene's files (`notify`; inotify on Linux).
//!
//! The folders of the watched files are watched, not the files: editors
//! save by writing a temporary file and renaming it over the original,
//! which a watch on the old file would miss. Events are filtered to the
//! watched files and gathered for [`DEBOUNCE`] (an editor's save is several
//! events), then submitted as one change.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use notify::{EventKind, RecursiveMode, Watcher as _};

use super::session::Change;
use super::state::Shared;

/// How long events are gathered after the first.
pub const DEBOUNCE: Duration = Duration::from_millis(15);

pub struct Watcher {
    inner: notify::RecommendedWatcher,
    files: Arc<Mutex<BTreeSet<PathBuf>>>,
    dirs: BTreeSet<PathBuf>,
}

impl Watcher {
    pub fn new(shared: Arc<Shared>) -> notify::Result<Watcher> {
        let files: Arc<Mutex<BTreeSet<PathBuf>>> = Arc::default();
        let (tx, rx) = mpsc::channel::<PathBuf>();
        let f2 = files.clone();
        let inner = notify::recommended_watcher(move |res: notify::Result<notify::Event>| {
            let Ok(ev) = res else { return };
            if matches!(ev.kind, EventKind::Access(_) | EventKind::Other) {
                return;
            }
            let files = f2.lock().unwrap_or_else(|e| e.into_inner());
            for p in ev.paths {
                if files.contains(&p) {
                    let _ = tx.send(p);
                }
            }
        })?;
        std::thread::spawn(move || {
            while let Ok(first) = rx.recv() {
                let t0 = Instant::now();
                let mut change = Change::default();
                change.files.insert(first);
                while let Some(left) = DEBOUNCE.checked_sub(t0.elapsed()) {
                    match rx.recv_timeout(left) {
                        Ok(p) => {
                            change.files.insert(p);
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => break,
                        Err(mpsc::RecvTimeoutError::Disconnected) => return,
                    }
                }
                if shared.shutdown.load(std::sync::atomic::Ordering::SeqCst) {
                    return;
                }
                shared.submit_at(change, t0);
            }
        });
        Ok(Watcher { inner, files, dirs: BTreeSet::new() })
    }

    /// Watches exactly `files` (their folders), from now on.
    pub fn watch(&mut self, files: &BTreeSet<PathBuf>) {
        let dirs: BTreeSet<PathBuf> = files.iter().filter_map(|f| f.parent().map(PathBuf::from)).collect();
        for d in self.dirs.difference(&dirs) {
            let _ = self.inner.unwatch(d);
        }
        for d in dirs.difference(&self.dirs) {
            if let Err(e) = self.inner.watch(d, RecursiveMode::NonRecursive) {
                eprintln!("warning: cannot watch {}: {e}", d.display());
            }
        }
        self.dirs = dirs;
        *self.files.lock().unwrap_or_else(|e| e.into_inner()) = files.clone();
    }
}
