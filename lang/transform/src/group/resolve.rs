//! The default way to find a layer's shader: [`LibraryResolver`].
//!
//! - A name without `/` and without the `.osl` suffix (`fbm_fog`) is a
//!   shader of the Nimbus library, compiled from the sources embedded in
//!   `nimbus_shaders` (named `NAME.osl` in diagnostics), so a group means the
//!   same from an installed binary as from the source tree.
//! - Anything else is a path to a `.osl` file, relative to the group file's
//!   folder ([`LibraryResolver::base_dir`]).
//!
//! Sources go through the ordinary front end (preprocess, parse, check)
//! into the caller's [`SourceMap`], so diagnostics of a layer's shader and
//! of the group file render together. For an unsized array parameter that
//! the group gives another length ([`ShaderRequest::array_lengths`]), the
//! parameter's default is replaced by an array of that many zeros before
//! checking (the group's value then replaces it), exactly as if the shader
//! had been written with that default.

use std::path::{Path, PathBuf};

use super::link::ShaderRequest;
use nimbus_lang_front::ast::{self, Expr, ExprKind, TypeName};
use nimbus_lang_front::diagnostics::Diagnostic;
use nimbus_lang_front::ir::Module;
use nimbus_lang_front::parser::FrontEndOptions;
use nimbus_lang_front::span::SourceMap;

/// Resolves layer shaders from the library or from files (see the module
/// docs).
pub struct LibraryResolver<'a> {
    pub sm: &'a mut SourceMap,
    pub options: FrontEndOptions,
    /// The folder relative paths are taken from (the group file's folder).
    pub base_dir: PathBuf,
    /// (file name, contents) of the library; `nimbus_shaders::SOURCES`.
    pub library: &'static [(&'static str, &'static str)],
}

/// Front-end options for library shaders: the library folder on the include
/// path (when the source tree is there), every library file as a virtual
/// file, and `stdosl.h` included implicitly (as `oslc` does).
pub fn library_front_end(include: &[PathBuf]) -> FrontEndOptions {
    let mut include_paths = include.to_vec();
    let lib = nimbus_shaders::library_dir();
    if lib.is_dir() {
        include_paths.push(lib);
    }
    FrontEndOptions {
        include_paths,
        virtual_files: nimbus_shaders::SOURCES.iter().map(|(n, s)| (n.to_string(), s.to_string())).collect(),
        defines: Vec::new(),
        implicit_includes: vec!["stdosl.h".into()],
    }
}

impl<'a> LibraryResolver<'a> {
    /// A resolver over the Nimbus library, with paths relative to `base_dir`.
    pub fn new(sm: &'a mut SourceMap, base_dir: impl Into<PathBuf>) -> LibraryResolver<'a> {
        LibraryResolver {
            sm,
            options: library_front_end(&[]),
            base_dir: base_dir.into(),
            library: nimbus_shaders::SOURCES,
        }
    }

    /// The names of the library's shaders (file names without `.osl`).
    pub fn library_names(&self) -> Vec<&'static str> {
        self.library.iter().filter_map(|(n, _)| n.strip_suffix(".osl")).collect()
    }

    /// Compiles the requested shader.
    pub fn resolve(&mut self, req: &ShaderRequest) -> Result<Module, Vec<Diagnostic>> {
        let name = req.shader;
        let is_path = name.contains('/') || name.contains('\\') || name.ends_with(".osl");
        let (unit, mut diags) = if is_path {
            let path = self.base_dir.join(Path::new(name));
            if !path.is_file() {
                return Err(vec![
                    Diagnostic::error(format!("cannot find shader file `{}`", path.display()), req.span)
                        .with_label_text("named here")
                        .with_help("paths are relative to the group file's folder"),
                ]);
            }
            nimbus_lang_front::parser::parse_file(self.sm, &path, &self.options)
        } else {
            let file = format!("{name}.osl");
            let Some((_, text)) = self.library.iter().find(|(n, _)| *n == file) else {
                let names = self.library_names();
                let mut d = Diagnostic::error(format!("no shader named `{name}` in the library"), req.span)
                    .with_label_text("unknown shader");
                d = d.with_help(format!(
                    "the library has {}; a path to a .osl file works too",
                    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                ));
                return Err(vec![d]);
            };
            nimbus_lang_front::parser::parse_str(self.sm, &file, text, &self.options)
        };
        let Some(mut unit) = unit else { return Err(diags) };
        for (param, len) in req.array_lengths {
            set_unsized_length(&mut unit, param, *len);
        }
        let (module, check_diags) = crate::checked::check(&unit);
        diags.extend(check_diags);
        match module {
            Some(m) if !diags.iter().any(Diagnostic::is_error) => Ok(m),
            _ => Err(diags),
        }
    }
}

/// Replaces the default of the shader's unsized array parameter `param`
/// by `len` zeros of its element type.
fn set_unsized_length(unit: &mut ast::TranslationUnit, param: &str, len: u32) {
    for item in &mut unit.items {
        let ast::Item::Shader(s) = item else { continue };
        for p in &mut s.params {
            if p.name.name != param || !matches!(p.array, Some(ast::ArraySuffix::Unsized(_))) {
                continue;
            }
            let zero = match p.ty.name {
                TypeName::Int => ExprKind::IntLit(0),
                TypeName::String => ExprKind::StringLit(String::new()),
                _ => ExprKind::FloatLit(0.0),
            };
            let span = p.span;
            let elems = (0..len).map(|_| Expr { kind: zero.clone(), span }).collect();
            p.default = Some(Expr { kind: ExprKind::InitList(elems), span });
        }
    }
}
