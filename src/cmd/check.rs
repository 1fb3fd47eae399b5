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
    if !report(file, &diags, &sm, color) {
        return None;
    }
    module.map(|m| (sm, m))
}

/// Prints `diags` (if any) and, when there are errors, their count for
/// `file`; true when there are none.
fn report(file: &Path, diags: &[nimbus_lang::diagnostics::Diagnostic], sm: &SourceMap, color: bool) -> bool {
    if !diags.is_empty() {
        eprint!("{}", nimbus_lang::report::render(diags, sm, color));
    }
    let errors = diags.iter().filter(|d| d.is_error()).count();
    if errors > 0 {
        eprintln!("{}: {errors} error{}", file.display(), if errors == 1 { "" } else { "s" });
    }
    errors == 0
}

/// True for a shader-group file (`.group`).
pub fn is_group_file(file: &Path) -> bool {
    file.extension().is_some_and(|e| e == "group")
}

/// Reads, parses and links a `.group` file, printing its diagnostics
/// (warnings included) to stderr. `values` are extra instance values
/// (`layer`, `param`, value) that replace the file's; `fields` are the
/// fields parameters may bind to by name. Returns `None` (after an error
/// count) when the group has errors.
pub fn compile_group(
    file: &Path,
    opts: &nimbus_lang::parser::FrontEndOptions,
    values: &[(String, String, nimbus_lang::group::ParamValue)],
    fields: &[nimbus_lang::group::FieldInput],
    color: bool,
) -> Option<(SourceMap, nimbus_lang::group::LinkedGroup)> {
    use nimbus_lang::group::{self, InstanceValue, LibraryResolver, LinkOptions};
    let mut sm = SourceMap::new();
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", file.display());
            return None;
        }
    };
    let id = match sm.add(file.display().to_string(), text) {
        Ok(id) => id,
        Err(e) => {
            eprintln!("error: {e}");
            return None;
        }
    };
    let (g, mut diags) = group::parse(&sm, id);
    let mut linked = None;
    if let Some(mut g) = g {
        for (layer, param, value) in values {
            let Some(l) = g.layers.iter_mut().find(|l| &l.name == layer) else {
                let names: Vec<&str> = g.layers.iter().map(|l| l.name.as_str()).collect();
                eprintln!(
                    "error: --param {layer}.{param}: the group has no layer `{layer}` (its layers: {})",
                    names.join(", ")
                );
                return None;
            };
            l.values.retain(|v| &v.param != param);
            l.values.push(InstanceValue {
                param: param.clone(),
                declared: None,
                value: value.clone(),
                span: nimbus_lang::span::Span::DUMMY,
            });
        }
        let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let link_opts = LinkOptions { fields: fields.to_vec(), optimize: false };
        let mut r = LibraryResolver::new(&mut sm, base);
        r.options = opts.clone();
        match group::link(&g, &link_opts, &mut |req| r.resolve(req)) {
            Ok(l) => {
                diags.extend(l.warnings.iter().cloned());
                linked = Some(l);
            }
            Err(ds) => diags.extend(ds),
        }
    }
    if !report(file, &diags, &sm, color) {
        return None;
    }
    linked.map(|l| (sm, l))
}

pub fn run(args: Args) -> ExitCode {
    let opts = front_end_options(&args.include);
    let color = std::io::stderr().is_terminal();
    let mut failed = false;
    for file in &args.files {
        if is_group_file(file) {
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
