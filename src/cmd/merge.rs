//! `nimbus merge CROP.exr... -o FULL.exr`: assemble crops of one render
//! (`nimbus render --crop`) into the whole image, bit-identical to
//! rendering it whole (`nimbus_runtime::output::merge`).
//!
//! Exit status: 0 on success; 1 when the crops overlap, leave a gap, come
//! from different renders or cannot be read (nothing is written then).

use std::path::PathBuf;
use std::process::ExitCode;

use nimbus_runtime::output::merge::merge;

#[derive(clap::Args)]
pub struct Args {
    /// The crops' EXR files, in any order.
    #[arg(required = true)]
    pub crops: Vec<PathBuf>,
    /// The whole image's EXR.
    #[arg(short = 'o', long = "output", required = true)]
    pub output: PathBuf,
}

pub fn run(args: Args) -> ExitCode {
    match merge(&args.crops, &args.output) {
        Ok(r) => {
            eprintln!("wrote {} ({}x{} from {} crops)", args.output.display(), r.width, r.height, r.crops);
            eprintln!("summary: {}", r.summary);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
