//! What the command line shows and hears while it works: the render's
//! progress on the terminal, and Ctrl-C. These belong to the command line,
//! not to the library or the runtime: the Python package reports progress
//! to a callback and takes Ctrl-C as `KeyboardInterrupt` instead.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nimbus_runtime::render::{Observer, TileProgress};

/// How progress is shown.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Mode {
    /// A bar with ETA on a terminal, plain periodic lines otherwise.
    Auto,
    /// Plain lines every few seconds on stderr.
    Plain,
    Quiet,
}

/// A render's progress on stderr: a bar with the round, the tiles done,
/// the ETA and the running error on a terminal; otherwise a plain line
/// every 5 s (the first after 5 s too).
pub struct ProgressDisplay {
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    start: Instant,
    last_print: Mutex<Instant>,
}

impl ProgressDisplay {
    pub fn new(mode: Mode) -> ProgressDisplay {
        let bar = match mode {
            Mode::Auto if std::io::stderr().is_terminal() => {
                let b = indicatif::ProgressBar::new(0);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "render {bar:40} {pos}/{len} tiles  {elapsed_precise} eta {eta}  {msg}",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                Some(b)
            }
            _ => None,
        };
        let plain = mode == Mode::Plain || (mode == Mode::Auto && bar.is_none());
        let start = Instant::now();
        ProgressDisplay { bar, plain, start, last_print: Mutex::new(start) }
    }

    /// Clears the bar once the render has returned.
    pub fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}

impl Observer for ProgressDisplay {
    fn round_started(&self, label: &str, tiles: usize) {
        if let Some(b) = &self.bar {
            b.set_length(tiles as u64);
            b.set_position(0);
            b.reset_eta();
            b.set_message(label.to_string());
        }
    }

    fn tile_done(&self, label: &str, p: TileProgress) {
        if let Some(b) = &self.bar {
            b.inc(1);
            if let Some(e) = p.rel_rmse {
                b.set_message(format!("{label} rel. RMSE {:.2}%", 100.0 * e));
            }
        } else if self.plain
            && let Ok(mut lp) = self.last_print.lock()
            && lp.elapsed() >= Duration::from_secs(5)
        {
            *lp = Instant::now();
            let (n, total) = (p.done, p.tiles);
            let el = self.start.elapsed().as_secs_f64();
            let eta = el * (total as f64 - n as f64) / n as f64;
            let e = p.rel_rmse.map_or(String::new(), |e| format!(", rel. RMSE {:.2}%", 100.0 * e));
            eprintln!(
                "render: {label}{:5.1}% ({n}/{total} tiles), elapsed {el:.1}s, eta {eta:.1}s{e}",
                100.0 * n as f64 / total as f64
            );
        }
    }

    fn round_done(&self, line: &str) {
        if let Some(b) = &self.bar {
            b.set_message(line.to_string());
        } else if self.plain {
            eprintln!("render: {line}, elapsed {:.1}s", self.start.elapsed().as_secs_f64());
        }
    }
}

/// A flag that Ctrl-C sets (the handler is installed once per process;
/// later calls return the same flag). A second Ctrl-C exits at once with
/// status 130.
pub fn install_ctrlc() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        // If a handler cannot be installed, Ctrl-C keeps its default
        // meaning (terminate); rendering still works.
        let _ = ctrlc::set_handler(move || {
            if g.swap(true, Ordering::SeqCst) {
                // Second Ctrl-C: the user insists.
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: finishing the tiles in flight, then writing what is done (Ctrl-C again to abort)");
        });
        f
    })
    .clone()
}
