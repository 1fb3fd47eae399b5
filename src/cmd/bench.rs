//! `nimbus bench <name> [--json]`: runs a benchmark and prints its table.
//!
//! `traversal`: segments per ray, fraction of ray length skipped against
//! marching the bounding box, and rays/second for the DDA and kd-tree paths
//! on cloud64 and a synthetic sparse frustum buffer
//! ([`nimbus_runtime::traversal::bench`]).

use std::path::PathBuf;
use std::process::ExitCode;

use nimbus_runtime::traversal::bench::{BenchRow, traversal_bench};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    which: Which,
}

#[derive(clap::Subcommand)]
enum Which {
    /// Traversal of occupied space (DDA and kd-tree).
    Traversal {
        /// Print the rows as JSON.
        #[arg(long)]
        json: bool,
        /// Rays per row.
        #[arg(long, default_value_t = 20_000)]
        rays: usize,
        /// The cloud64 raw volume (density_64.raw or its .json).
        #[arg(long, default_value = "/work/shared/reference/cloud64/density_64.raw")]
        cloud64: PathBuf,
    },
}

pub fn run(args: Args) -> ExitCode {
    match args.which {
        Which::Traversal { json, rays, cloud64 } => match traversal_bench(&cloud64, rays.max(1)) {
            Ok(rows) => {
                if json {
                    match serde_json::to_string_pretty(&rows) {
                        Ok(s) => println!("{s}"),
                        Err(e) => {
                            eprintln!("nimbus bench traversal: {e}");
                            return ExitCode::FAILURE;
                        }
                    }
                } else {
                    print_table(&rows);
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("nimbus bench traversal: {e}");
                ExitCode::FAILURE
            }
        },
    }
}

fn print_table(rows: &[BenchRow]) {
    println!(
        "{:<16} {:<5} {:>8} {:>12} {:>13} {:>9} {:>12}",
        "volume", "path", "rays", "occupied", "segments/ray", "skipped", "rays/s"
    );
    for r in rows {
        println!(
            "{:<16} {:<5} {:>8} {:>12} {:>13.2} {:>8.1}% {:>12.0}",
            r.volume,
            r.path,
            r.rays,
            r.occupied_blocks,
            r.segments_per_ray,
            100.0 * r.skipped_fraction,
            r.rays_per_second
        );
    }
}
