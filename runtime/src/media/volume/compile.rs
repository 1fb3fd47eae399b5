//! From a shader name or file to a checked [`ir::Module`].
//!
//! A shader is named either by a library name (`"root_volume"`: the file
//! `root_volume.osl` of the embedded shader library, `nimbus_shaders`) or
//! by a path to a `.osl` file. Like `oslc`, `stdosl.h` is included
//! implicitly; the library folder is always on the `#include` search path,
//! and the embedded library files are available as virtual files so an
//! installed binary needs no source tree.
//!
//! Errors carry the rendered diagnostics (file, line, column, snippet).

use std::path::Path;

use nimbus_lang::ir;
use nimbus_lang::parser::{FrontEndOptions, parse_file, parse_str};
use nimbus_lang::span::SourceMap;

/// The front-end options every runtime compile uses.
pub fn front_end_options() -> FrontEndOptions {
    FrontEndOptions {
        include_paths: vec![nimbus_shaders::library_dir()],
        virtual_files: nimbus_shaders::SOURCES.iter().map(|(n, s)| (n.to_string(), s.to_string())).collect(),
        defines: Vec::new(),
        implicit_includes: vec!["stdosl.h".to_string()],
    }
}

/// Whether `name` names a library shader (no path separator, no `.osl`).
pub fn is_library_name(name: &str) -> bool {
    !name.contains('/') && !name.contains('\\') && !name.ends_with(".osl")
}

/// Compiles library shader `name` (e.g. `"root_volume"`).
pub fn compile_library(name: &str) -> Result<ir::Module, String> {
    let file = format!("{name}.osl");
    let Some(src) = nimbus_shaders::source(&file) else {
        let mut names: Vec<&str> =
            nimbus_shaders::SOURCES.iter().filter_map(|(n, _)| n.strip_suffix(".osl")).collect();
        names.sort_unstable();
        return Err(format!("no library shader `{name}` (the library has: {})", names.join(", ")));
    };
    compile_source(&file, src)
}

/// Compiles `text` as if read from a file named `name`.
pub fn compile_source(name: &str, text: &str) -> Result<ir::Module, String> {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, name, text, &front_end_options());
    finish(&sm, name, unit, diags)
}

/// Compiles the shader file at `path`.
pub fn compile_path(path: &Path) -> Result<ir::Module, String> {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_file(&mut sm, path, &front_end_options());
    finish(&sm, &path.display().to_string(), unit, diags)
}

fn finish(
    sm: &SourceMap,
    name: &str,
    unit: Option<nimbus_lang::ast::TranslationUnit>,
    mut diags: Vec<nimbus_lang::diagnostics::Diagnostic>,
) -> Result<ir::Module, String> {
    let mut module = None;
    if let Some(unit) = unit {
        let (m, d) = nimbus_lang::check::check(&unit);
        diags.extend(d);
        module = m;
    }
    let errors: Vec<_> = diags.into_iter().filter(|d| d.is_error()).collect();
    if !errors.is_empty() {
        return Err(format!(
            "shader {name} does not compile:\n{}",
            nimbus_lang::report::render(&errors, sm, false).trim_end()
        ));
    }
    let module = module.ok_or_else(|| format!("shader {name} does not compile"))?;
    if module.shader.is_none() {
        return Err(format!("{name} declares no shader (expected a `volume` shader)"));
    }
    Ok(module)
}
