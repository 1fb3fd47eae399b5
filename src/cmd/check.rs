//! `nimbus check FILE...`: preprocess, parse and check shaders; print every
//! diagnostic; exit 1 if any file has an error. `--dump-ir` prints the IR
//! of each file that checks.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use nimbus_lang::span::SourceMap;

#[derive(clap::Args)]
pub struct Args {
    /// Shader source files (.osl).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Add a folder to the #include search path (searched in order, after
    /// the including file's folder and before the shader library).
    #[arg(short = 'I', value_name = "DIR")]
    include: Vec<PathBuf>,
    /// Print the checked IR of each file.
    #[arg(long)]
    dump_ir: bool,
}

/// The front-end options every command uses: the user's include folders,
/// then the shader library (on disk when the source tree is there, and
/// always as embedded files); `stdosl.h` is included implicitly, as `oslc`
/// does.
pub fn front_end_options(include: &[PathBuf]) -> nimbus_lang::parser::FrontEndOptions {
    let mut include_paths = include.to_vec();
    let lib = nimbus_shaders::library_dir();
    if lib.is_dir() {
        include_paths.push(lib);
    }
    nimbus_lang::parser::FrontEndOptions {
        include_paths,
        virtual_files: nimbus_shaders::SOURCES.iter().map(|(n, s)| (n.to_string(), s.to_string())).collect(),
        defines: Vec::new(),
        implicit_includes: vec!["stdosl.h".into()],
    }
}

/// Preprocesses, parses and checks one file, printing its diagnostics to
/// stderr. Returns the source map (to locate later run-time messages) and
/// the checked module, or `None` (after a per-file error count) when the
/// file has errors.
pub fn compile_file(
    file: &Path,
    opts: &nimbus_lang::parser::FrontEndOptions,
    color: bool,
) -> Option<(SourceMap, nimbus_lang::ir::Module)> {
    let mut sm = SourceMap::new();
    let (unit, mut diags) = nimbus_lang::parser::parse_file(&mut sm, file, opts);
    let mut module = None;
    if let Some(unit) = unit {
        let (m, check_diags) = nimbus_lang::check::check(&unit);
        diags.extend(check_diags);
        module = m;
    }
    if !diags.is_empty() {
        eprint!("{}", nimbus_lang::report::render(&diags, &sm, color));
    }
    let errors = diags.iter().filter(|d| d.is_error()).count();
    if errors > 0 {
        eprintln!("{}: {errors} error{}", file.display(), if errors == 1 { "" } else { "s" });
        return None;
    }
    module.map(|m| (sm, m))
}

pub fn run(args: Args) -> ExitCode {
    let opts = front_end_options(&args.include);
    let color = std::io::stderr().is_terminal();
    let mut failed = false;
    for file in &args.files {
        match compile_file(file, &opts, color) {
            None => failed = true,
            Some((_, m)) if args.dump_ir => print!("{}", nimbus_lang::dump::dump_module(&m)),
            Some(_) => {}
        }
    }
    if failed { ExitCode::FAILURE } else { ExitCode::SUCCESS }
}
