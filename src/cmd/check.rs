//! `nimbus check FILE...`: preprocess, parse and check shaders; print every
//! diagnostic; exit 1 if any file has an error. `--dump-ir` prints the IR
//! of each file that checks.
//!
//! A `.group` file is a shader group (see `nimbus_lang::group`): it is
//! parsed and linked (every layer's shader checked, every value and
//! connection checked against them), and `--dump-ir` prints the linked
//! group function. Library shader names resolve to the embedded library,
//! paths to `.osl` files relative to the group file's folder.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use std::process::ExitCode;

use nimbus_lang::span::SourceMap;

#[derive(clap::Args)]
pub struct Args {
    /// Shader source files (.osl) or shader groups (.group).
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

/// Compiles one file, printing its diagnostics to stderr. Returns the
/// source map (to locate later run-time messages) and the checked module,
/// or `None` (after a per-file error count) when the file has errors.
pub fn compile_file(
    file: &Path,
    opts: &nimbus_lang::parser::FrontEndOptions,
    color: bool,
) -> Option<(SourceMap, nimbus_lang::ir::Module)> {
    let c = nimbus::compile::compile_file(file, opts);
    if !report(file, &c.diagnostics, &c.sm, color) {
        return None;
    }
    c.result.map(|m| (c.sm, m))
}

/// Prints `diags` (if any) and, when there are errors, their count for
/// `file`; true when there are none.
pub fn report(
    file: &Path,
    diags: &[nimbus_lang::diagnostics::Diagnostic],
    sm: &SourceMap,
    color: bool,
) -> bool {
    if !diags.is_empty() {
        eprint!("{}", nimbus_lang::report::render(diags, sm, color));
    }
    let errors = diags.iter().filter(|d| d.is_error()).count();
    if errors > 0 {
        eprintln!("{}: {errors} error{}", file.display(), if errors == 1 { "" } else { "s" });
    }
    errors == 0
}

/// Reads, parses and links a `.group` file ([`nimbus::compile::compile_group`]),
/// printing its diagnostics (warnings included) to stderr. Returns `None`
/// (after an error count) when the group has errors.
pub fn compile_group(
    file: &Path,
    opts: &nimbus_lang::parser::FrontEndOptions,
    values: &[(String, String, nimbus_lang::group::ParamValue)],
    fields: &[nimbus_lang::group::FieldInput],
    color: bool,
) -> Option<(SourceMap, nimbus_lang::group::LinkedGroup)> {
    let c = match nimbus::compile::compile_group(file, opts, values, fields) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            return None;
        }
    };
    if !report(file, &c.diagnostics, &c.sm, color) {
        return None;
    }
    c.result.map(|l| (c.sm, l))
}

pub fn run(args: Args) -> ExitCode {
    let opts = nimbus::compile::front_end_options(&args.include);
    let color = std::io::stderr().is_terminal();
    let mut failed = false;
    for file in &args.files {
        if nimbus::compile::is_group_file(file) {
            match compile_group(file, &opts, &[], &[], color) {
                None => failed = true,
                Some((_, l)) if args.dump_ir => print!("{}", nimbus_lang::dump::dump_module(&l.module)),
                Some(_) => {}
            }
            continue;
        }
        match compile_file(file, &opts, color) {
            None => failed = true,
            Some((_, m)) if args.dump_ir => print!("{}", nimbus_lang::dump::dump_module(&m)),
            Some(_) => {}
        }
    }
    if failed { ExitCode::FAILURE } else { ExitCode::SUCCESS }
}
