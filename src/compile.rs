//! Compiling shaders and shader groups: the front end every command uses.
//!
//! Nothing here prints. Each function returns the source map, every
//! diagnostic (warnings included) and the result when there was no error;
//! the CLI renders the diagnostics to stderr (`nimbus check`, `nimbus
//! shade`), the Python package raises them as `nimbus.ShaderError`.
//!
//! Invariants:
//! - The result is `Some` exactly when no diagnostic is an error.
//! - Failures that are not located diagnostics (an unreadable group file, an
//!   instance value naming a layer the group lacks) are
//!   [`CompileError::Failed`] with the whole message as the CLI prints it.

use std::path::{Path, PathBuf};

use nimbus_lang::diagnostics::Diagnostic;
use nimbus_lang::group::{
    self, FieldInput, InstanceValue, LibraryResolver, LinkOptions, LinkedGroup, ParamValue,
};
use nimbus_lang::ir::Module;
use nimbus_lang::parser::FrontEndOptions;
use nimbus_lang::span::SourceMap;

/// What the front end produced: the source map (to locate diagnostics and
/// later run-time messages), every diagnostic, and the result when none is
/// an error.
pub struct Compiled<T> {
    pub sm: SourceMap,
    pub diagnostics: Vec<Diagnostic>,
    pub result: Option<T>,
}

impl<T> Compiled<T> {
    pub fn errors(&self) -> usize {
        self.diagnostics.iter().filter(|d| d.is_error()).count()
    }
}

/// A failure before any diagnostic could be located.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CompileError {
    /// The message, as printed (e.g. "error: cannot read `x.group`: ...").
    Failed(String),
}

impl std::fmt::Display for CompileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CompileError::Failed(m) => f.write_str(m),
        }
    }
}

/// The front-end options every command uses: the user's include folders,
/// then the shader library, `stdosl.h` included implicitly, as `oslc`
/// does (the group resolver's own options).
pub fn front_end_options(include: &[PathBuf]) -> FrontEndOptions {
    nimbus_lang::group::resolve::library_front_end(include)
}

/// True for a shader-group file (`.group`).
pub fn is_group_file(file: &Path) -> bool {
    file.extension().is_some_and(|e| e == "group")
}

/// Preprocesses, parses and checks one `.osl` file.
pub fn compile_file(file: &Path, opts: &FrontEndOptions) -> Compiled<Module> {
    let mut sm = SourceMap::new();
    let (unit, diags) = nimbus_lang::parser::parse_file(&mut sm, file, opts);
    check(sm, unit, diags)
}

/// Preprocesses, parses and checks OSL source text as a file named `name`
/// (includes resolve relative to `name`'s folder, then the options' paths).
pub fn compile_source(name: &str, text: &str, opts: &FrontEndOptions) -> Compiled<Module> {
    let mut sm = SourceMap::new();
    let (unit, diags) = nimbus_lang::parser::parse_str(&mut sm, name, text, opts);
    check(sm, unit, diags)
}

fn check(
    sm: SourceMap,
    unit: Option<nimbus_lang::ast::TranslationUnit>,
    mut diagnostics: Vec<Diagnostic>,
) -> Compiled<Module> {
    let mut result = None;
    if let Some(unit) = unit {
        let (m, check_diags) = nimbus_lang::check::check(&unit);
        diagnostics.extend(check_diags);
        result = m;
    }
    if diagnostics.iter().any(Diagnostic::is_error) {
        result = None;
    }
    Compiled { sm, diagnostics, result }
}

/// Reads, parses and links a `.group` file. `values` are extra instance
/// values (`layer`, `param`, value) that replace the file's; `fields` are
/// the fields parameters may bind to by name. The linker's warnings are
/// among the diagnostics.
pub fn compile_group(
    file: &Path,
    opts: &FrontEndOptions,
    values: &[(String, String, ParamValue)],
    fields: &[FieldInput],
) -> Result<Compiled<LinkedGroup>, CompileError> {
    let mut sm = SourceMap::new();
    let text = std::fs::read_to_string(file)
        .map_err(|e| CompileError::Failed(format!("error: cannot read `{}`: {e}", file.display())))?;
    let id =
        sm.add(file.display().to_string(), text).map_err(|e| CompileError::Failed(format!("error: {e}")))?;
    let (g, mut diagnostics) = group::parse(&sm, id);
    let mut result = None;
    if let Some(mut g) = g {
        for (layer, param, value) in values {
            let Some(l) = g.layers.iter_mut().find(|l| &l.name == layer) else {
                let names: Vec<&str> = g.layers.iter().map(|l| l.name.as_str()).collect();
                return Err(CompileError::Failed(format!(
                    "error: --param {layer}.{param}: the group has no layer `{layer}` (its layers: {})",
                    names.join(", ")
                )));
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
                diagnostics.extend(l.warnings.iter().cloned());
                result = Some(l);
            }
            Err(ds) => diagnostics.extend(ds),
        }
    }
    if diagnostics.iter().any(Diagnostic::is_error) {
        result = None;
    }
    Ok(Compiled { sm, diagnostics, result })
}
