//! `nimbus-dev bench traversal`: segments per ray, fraction of ray length
//! skipped against marching the bounding box, and rays/second for the DDA
//! and kd-tree paths on cloud64 and a synthetic sparse frustum buffer
//! ([`nimbus_runtime::traversal::bench`]).

use std::path::Path;
use std::process::ExitCode;

use nimbus_runtime::traversal::bench::{BenchRow, traversal_bench};

pub fn run(json: bool, rays: usize, cloud64: &Path) -> ExitCode {
    match traversal_bench(cloud64, rays.max(1)) {
        Ok(rows) => {
            if json {
                match serde_json::to_string_pretty(&rows) {
                    Ok(s) => println!("{s}"),
                    Err(e) => {
                        eprintln!("nimbus-dev bench traversal: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            } else {
                print_table(&rows);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("nimbus-dev bench traversal: {e}");
            ExitCode::FAILURE
        }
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
