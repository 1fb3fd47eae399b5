//! `nimbus proxy FILE -o proxy.obj`: write a geometric proxy of a volume
//! file's field for layout: its occupied blocks as merged boxes in world
//! space at shutter open, as OBJ ([`nimbus_runtime::output::proxy`]).
//!
//! The field is `--field NAME` (as `nimbus info` names them: `name:attribute`,
//! or the attribute or name alone when unambiguous), else the field whose
//! attribute or name is `density`, else the file's first field. Only that
//! field is read.
//!
//! Exit codes: 0 written; 1 the file cannot be read or the proxy written.

use std::path::PathBuf;
use std::process::ExitCode;

use nimbus_runtime::io;
use nimbus_runtime::output::proxy::Proxy;

#[derive(clap::Args)]
pub struct Args {
    /// The volume file (.vdb, .f3d, .raw).
    file: PathBuf,
    /// The OBJ file to write.
    #[arg(short = 'o', value_name = "OUT.obj")]
    output: PathBuf,
    /// The field to proxy (default: `density`, else the first field).
    #[arg(long, value_name = "NAME")]
    field: Option<String>,
}

pub fn run(args: Args) -> ExitCode {
    let file = match io::open(&args.file) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let index = match &args.field {
        Some(name) => file.find(name),
        None if file.fields().is_empty() => {
            eprintln!("{}: the file holds no fields", args.file.display());
            return ExitCode::FAILURE;
        }
        None => Ok(file
            .fields()
            .iter()
            .position(|f| f.attribute == "density" || f.name == "density")
            .unwrap_or(0)),
    };
    let field = match index.and_then(|i| file.load_index(i)) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let proxy = Proxy::of_field(&field);
    let source = format!("{} field {}:{}", args.file.display(), field.name, field.attribute);
    if let Err(e) = proxy.write_obj(&args.output, &source) {
        eprintln!("nimbus proxy: {e}");
        return ExitCode::FAILURE;
    }
    match proxy.bounds() {
        Some((lo, hi)) => println!(
            "{}: {} boxes from {} occupied blocks, world bounds ({} {} {}) - ({} {} {}) at time {}",
            args.output.display(),
            proxy.voxel_boxes.len(),
            proxy.occupied_blocks,
            lo.x,
            lo.y,
            lo.z,
            hi.x,
            hi.y,
            hi.z,
            proxy.time
        ),
        None => println!("{}: the field has no occupied blocks; the proxy is empty", args.output.display()),
    }
    ExitCode::SUCCESS
}
