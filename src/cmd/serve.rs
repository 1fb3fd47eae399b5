//! `nimbus serve SCENE.toml [--port P] [--host H]`: live shader editing in
//! a browser ([`nimbus::serve`]): prints the URL, serves until Ctrl-C.
//!
//! Exit status: 0 after Ctrl-C; 1 when the scene file is missing or the
//! server cannot start.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Duration;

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

pub fn run(args: Args) -> ExitCode {
    if !args.scene.is_file() {
        eprintln!("error: {}: no such scene file", args.scene.display());
        return ExitCode::FAILURE;
    }
    if nimbus_usd::is_stage(&args.scene) {
        // The page edits scene-file text; a stage is edited in its DCC.
        eprintln!(
            "error: {}: nimbus serve edits TOML scene files, not USD stages (render a stage with nimbus render)",
            args.scene.display()
        );
        return ExitCode::FAILURE;
    }
    let addr = SocketAddr::new(args.host, args.port);
    let running = match nimbus::serve::start(args.scene.clone(), addr, args.threads) {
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
    let cancel = super::terminal::install_ctrlc();
    while !cancel.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
    }
    running.stop();
    ExitCode::SUCCESS
}
