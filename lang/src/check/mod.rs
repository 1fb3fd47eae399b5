//! The checker: names, types, overloads, conversions and OSL's rules, and
//! lowering of the checked tree to IR, in one pass per function.
//!
//! [`check`] indexes the unit's structs, then walks its items in order.
//! As in OSL, a function is visible only after its definition (so the only
//! possible recursion is a call to itself, which is an error: Nimbus
//! shaders are not recursive). A user function body is lowered when its
//! first caller is lowered, once per distinct set of lengths of its unsized
//! array parameters (monomorphization), so every IR type is concrete;
//! functions nobody calls are still lowered once (when they have no unsized
//! parameters) so their errors are reported.
//!
//! Invariants of the produced [`ir::Module`] (see [`crate::ir`]):
//! - every expression has its type in `expr_types`; operands precede users;
//! - pointer expressions, literals and `CallResult`s are never inside an
//!   `Emit`, every other expression is inside exactly one `Emit` that runs
//!   before any use;
//! - binary operands have been converted to a common type (except matrix
//!   products and closure algebra, which have their own expressions);
//! - a module is returned only when no error was reported.
//!
//! Submodules: [`conv`] (implicit conversions and their ranking),
//! [`consts`] (constant expressions), [`func`] (the per-function builder:
//! scopes, emitter), [`expr`], [`call`] (overload resolution, builtins,
//! constructors), [`stmt`].

mod call;
mod consts;
mod conv;
mod expr;
mod func;
mod stmt;

use std::collections::HashMap;

use crate::ast;
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Handle};
use crate::span::Span;
use crate::types::{BaseType, StructId, Type};

pub use consts::MAX_ARRAY_LEN;

/// Checks a translation unit and lowers it to IR. Returns a module only
/// when there are no errors; the diagnostics (errors and warnings) are in
/// source order per function.
pub fn check(unit: &ast::TranslationUnit) -> (Option<ir::Module>, Vec<Diagnostic>) {
    let mut ck = Checker::new(unit);
    ck.run();
    let mut diags = std::mem::take(&mut ck.diags);
    // A function lowered for several array lengths reports its errors once.
    let mut seen = std::collections::HashSet::new();
    diags.retain(|d| seen.insert((d.message.clone(), d.primary_span())));
    if diags.iter().any(|d| d.is_error()) { (None, diags) } else { (Some(ck.module), diags) }
}

/// A user function's declaration as seen by callers.
#[derive(Clone, Debug)]
pub(crate) struct UserFn {
    pub decl: usize,
    pub name: String,
    pub params: Vec<ParamSig>,
    pub ret: Type,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub(crate) struct ParamSig {
    pub name: String,
    /// For an unsized array parameter, `array` is `Some(0)` here; calls
    /// instantiate the length.
    pub ty: Type,
    pub unsized_array: bool,
    pub is_output: bool,
}

impl UserFn {
    pub fn signature(&self) -> String {
        let ps: Vec<String> = self
            .params
            .iter()
            .map(|p| {
                let t = if p.unsized_array { format!("{}[]", p.ty.element()) } else { p.ty.to_string() };
                if p.is_output { format!("output {t}") } else { t }
            })
            .collect();
        format!("{} {}({})", self.ret, self.name, ps.join(", "))
    }
}

pub(crate) struct Checker<'a> {
    pub unit: &'a ast::TranslationUnit,
    pub module: ir::Module,
    pub diags: Vec<Diagnostic>,
    pub structs: HashMap<String, (StructId, Span)>,
    /// Visible user functions by name, overloads in declaration order.
    pub funcs: HashMap<String, Vec<UserFn>>,
    pub fn_decls: Vec<&'a ast::FunctionDecl>,
    /// Lowered instances: (declaration, lengths of unsized params).
    pub instances: HashMap<(usize, Vec<u32>), Handle<ir::Function>>,
    /// Declarations whose bodies are being lowered (to detect recursion).
    pub in_progress: Vec<usize>,
    /// Instances whose lowering reported errors (not retried per call).
    pub failed: std::collections::HashSet<(usize, Vec<u32>)>,
}

impl<'a> Checker<'a> {
    fn new(unit: &'a ast::TranslationUnit) -> Checker<'a> {
        Checker {
            unit,
            module: ir::Module::default(),
            diags: Vec::new(),
            structs: HashMap::new(),
            funcs: HashMap::new(),
            fn_decls: Vec::new(),
            instances: HashMap::new(),
            in_progress: Vec::new(),
            failed: Default::default(),
        }
    }

    pub fn error(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn run(&mut self) {
        let unit = self.unit;
        let mut shader_seen: Option<Span> = None;
        for item in &unit.items {
            match item {
                ast::Item::Struct(s) => self.declare_struct(s),
                ast::Item::Function(f) => self.declare_function(f),
                ast::Item::Shader(s) => {
                    if let Some(first) = shader_seen {
                        self.error(
                            Diagnostic::error("a file may declare only one shader", s.name.span)
                                .with_label_text("second shader")
                                .with_secondary(first, "first shader declared here"),
                        );
                        continue;
                    }
                    shader_seen = Some(s.name.span);
                    self.shader(s);
                }
            }
        }
    }

    /// Resolves a written type to a base type (reports unknown structs).
    pub fn base_type(&mut self, ts: &ast::TypeSpec) -> Option<BaseType> {
        Some(match &ts.name {
            ast::TypeName::Void => BaseType::Void,
            ast::TypeName::Int => BaseType::Int,
            ast::TypeName::Float => BaseType::Float,
            ast::TypeName::Color => BaseType::Color,
            ast::TypeName::Point => BaseType::Point,
            ast::TypeName::Vector => BaseType::Vector,
            ast::TypeName::Normal => BaseType::Normal,
            ast::TypeName::Matrix => BaseType::Matrix,
            ast::TypeName::String => BaseType::String,
            ast::TypeName::Closure => BaseType::Closure,
            ast::TypeName::Struct(n) => match self.structs.get(n) {
                Some((id, _)) => BaseType::Struct(*id),
                None => {
                    self.error(
                        Diagnostic::error(format!("unknown type `{n}`"), ts.span)
                            .with_label_text("not a type"),
                    );
                    return None;
                }
            },
        })
    }

    /// The length of a sized array suffix (a constant int in
    /// `1..=MAX_ARRAY_LEN`); `Ok(None)` for `[]`.
    pub fn array_len(&mut self, suffix: &ast::ArraySuffix) -> Result<Option<u32>, ()> {
        match suffix {
            ast::ArraySuffix::Unsized(_) => Ok(None),
            ast::ArraySuffix::Sized(e) => match consts::eval(self, e) {
                Some(ir::Literal::Int(n)) if n >= 1 && n as u64 <= MAX_ARRAY_LEN as u64 => Ok(Some(n as u32)),
                Some(ir::Literal::Int(n)) => {
                    self.error(
                        Diagnostic::error(format!("array length {n} is out of range"), e.span)
                            .with_help(format!("an array has 1 to {MAX_ARRAY_LEN} elements")),
                    );
                    Err(())
                }
                _ => {
                    self.error(
                        Diagnostic::error("array length must be a constant integer expression", e.span)
                            .with_label_text("not a constant int"),
                    );
                    Err(())
                }
            },
        }
    }

    /// `type name[suffix]` for a declaration that must be sized.
    pub fn sized_type(
        &mut self,
        ts: &ast::TypeSpec,
        suffix: Option<&ast::ArraySuffix>,
        what: &str,
    ) -> Option<Type> {
        let base = self.base_type(ts)?;
        match suffix {
            None => Some(Type::scalar(base)),
            Some(s) => match self.array_len(s).ok()? {
                Some(n) => Some(Type::array_of(base, n)),
                None => {
                    let span = match s {
                        ast::ArraySuffix::Unsized(sp) => *sp,
                        ast::ArraySuffix::Sized(e) => e.span,
                    };
                    self.error(
                        Diagnostic::error(format!("{what} `{}` needs an array length", ts_name(ts)), span)
                            .with_help(
                                "only shader and function parameters may be unsized arrays (`float a[]`)",
                            ),
                    );
                    None
                }
            },
        }
    }

    fn declare_struct(&mut self, s: &ast::StructDecl) {
        if let Some((_, first)) = self.structs.get(&s.name.name) {
            let first = *first;
            self.error(
                Diagnostic::error(format!("struct `{}` is defined more than once", s.name.name), s.name.span)
                    .with_label_text("redefined here")
                    .with_secondary(first, "first defined here"),
            );
            return;
        }
        if self.check_name_free(&s.name).is_some() {
            return;
        }
        let mut fields: Vec<ir::StructFieldDef> = Vec::new();
        let mut spans: Vec<Span> = Vec::new();
        let mut ok = true;
        for f in &s.fields {
            if let Some(i) = fields.iter().position(|x| x.name == f.name.name) {
                self.error(
                    Diagnostic::error(format!("field `{}` is declared twice", f.name.name), f.name.span)
                        .with_secondary(spans[i], "first defined here"),
                );
                ok = false;
                continue;
            }
            match self.sized_type(&f.ty, f.array.as_ref(), "struct field") {
                Some(t) if t.base == BaseType::Void || t.base == BaseType::Closure => {
                    self.error(Diagnostic::error(
                        format!("a struct field cannot have type `{t}`"),
                        f.ty.span,
                    ));
                    ok = false;
                }
                Some(t) => {
                    fields.push(ir::StructFieldDef { name: f.name.name.clone(), ty: t });
                    spans.push(f.name.span);
                }
                None => ok = false,
            }
        }
        if !ok {
            return;
        }
        let id = StructId(self.module.structs.len() as u32);
        self.module.structs.push(ir::StructDef { name: s.name.name.clone(), fields, span: s.name.span });
        self.structs.insert(s.name.name.clone(), (id, s.name.span));
    }

    /// Reports a definition whose name is a global. Returns Some on error.
    fn check_name_free(&mut self, name: &ast::Ident) -> Option<()> {
        if ir::Global::from_name(&name.name).is_some() {
            self.error(Diagnostic::error(
                format!("`{}` is a shader global and cannot be redefined", name.name),
                name.span,
            ));
            return Some(());
        }
        None
    }

    fn declare_function(&mut self, f: &'a ast::FunctionDecl) {
        if self.check_name_free(&f.name).is_some() {
            return;
        }
        if crate::builtins::CLOSURES.iter().any(|(n, _, _)| *n == f.name.name) {
            self.error(Diagnostic::error(
                format!("`{}` is a closure and cannot be redefined", f.name.name),
                f.name.span,
            ));
            return;
        }
        let Some(rbase) = self.base_type(&f.ret) else { return };
        let ret = Type::scalar(rbase);
        let mut params = Vec::new();
        let mut ok = true;
        for p in &f.params {
            let Some(base) = self.base_type(&p.ty) else {
                ok = false;
                continue;
            };
            if base == BaseType::Void {
                self.error(Diagnostic::error("a parameter cannot have type `void`", p.ty.span));
                ok = false;
                continue;
            }
            let (ty, unsized_array) = match &p.array {
                None => (Type::scalar(base), false),
                Some(s) => match self.array_len(s) {
                    Ok(Some(n)) => (Type::array_of(base, n), false),
                    Ok(None) => (Type::array_of(base, 0), true),
                    Err(()) => {
                        ok = false;
                        continue;
                    }
                },
            };
            params.push(ParamSig { name: p.name.name.clone(), ty, unsized_array, is_output: p.is_output });
        }
        if !ok {
            return;
        }
        let decl = self.fn_decls.len();
        self.fn_decls.push(f);
        let uf = UserFn { decl, name: f.name.name.clone(), params, ret, span: f.name.span };
        let overloads = self.funcs.entry(f.name.name.clone()).or_default();
        if let Some(prev) = overloads.iter().find(|o| {
            o.params.len() == uf.params.len()
                && o.params
                    .iter()
                    .zip(&uf.params)
                    .all(|(a, b)| a.ty == b.ty && a.unsized_array == b.unsized_array)
        }) {
            let first = prev.span;
            self.error(
                Diagnostic::error(
                    format!("function `{}` is defined more than once with the same parameters", f.name.name),
                    f.name.span,
                )
                .with_label_text("redefined here")
                .with_secondary(first, "first defined here"),
            );
            return;
        }
        let has_unsized = uf.params.iter().any(|p| p.unsized_array);
        overloads.push(uf.clone());
        if !has_unsized {
            // Lower now, so errors in functions nobody calls are reported.
            self.instantiate(&uf, &[]);
        }
    }

    /// The IR function for `uf` with the given lengths of its unsized
    /// array params, lowering it on first use. `None` on error.
    pub fn instantiate(&mut self, uf: &UserFn, lens: &[u32]) -> Option<Handle<ir::Function>> {
        let key = (uf.decl, lens.to_vec());
        if let Some(h) = self.instances.get(&key) {
            return Some(*h);
        }
        if self.in_progress.contains(&uf.decl) || self.failed.contains(&key) {
            return None;
        }
        self.in_progress.push(uf.decl);
        let decl = self.fn_decls[uf.decl];
        let errors_before = self.diags.iter().filter(|d| d.is_error()).count();
        let func = func::lower_user_function(self, decl, uf, lens);
        self.in_progress.pop();
        let errors_after = self.diags.iter().filter(|d| d.is_error()).count();
        let func = match func {
            Some(f) if errors_after == errors_before => f,
            _ => {
                self.failed.insert(key);
                return None;
            }
        };
        let h = self.module.functions.append(func, decl.span);
        self.instances.insert(key, h);
        Some(h)
    }

    fn shader(&mut self, s: &ast::ShaderDecl) {
        match s.kind {
            ast::ShaderKind::Volume | ast::ShaderKind::Shader | ast::ShaderKind::Surface => {}
            ast::ShaderKind::Displacement | ast::ShaderKind::Light => {
                let k = if s.kind == ast::ShaderKind::Light { "light" } else { "displacement" };
                self.error(
                    Diagnostic::error(format!("`{k}` shaders are not supported in Nimbus"), s.kind_span)
                        .with_label_text("unsupported shader kind")
                        .with_help(
                            "write a `volume` shader, a `shader` (pattern node) or a simple `surface`",
                        ),
                );
                return;
            }
        }
        if let Some(f) = func::lower_shader(self, s) {
            let h = self.module.functions.append(f, s.span);
            self.module.shader = Some(h);
        }
    }
}

pub(crate) fn ts_name(ts: &ast::TypeSpec) -> String {
    match &ts.name {
        ast::TypeName::Void => "void".into(),
        ast::TypeName::Int => "int".into(),
        ast::TypeName::Float => "float".into(),
        ast::TypeName::Color => "color".into(),
        ast::TypeName::Point => "point".into(),
        ast::TypeName::Vector => "vector".into(),
        ast::TypeName::Normal => "normal".into(),
        ast::TypeName::Matrix => "matrix".into(),
        ast::TypeName::String => "string".into(),
        ast::TypeName::Closure => "closure color".into(),
        ast::TypeName::Struct(n) => n.clone(),
    }
}

/// A type's name for messages, with struct names resolved.
pub(crate) fn type_name(module: &ir::Module, t: Type) -> String {
    let base = match t.base {
        BaseType::Struct(id) => module.structs.get(id.0 as usize).map(|s| s.name.clone()).unwrap_or_default(),
        b => b.name().to_string(),
    };
    match t.array {
        Some(n) => format!("{base}[{n}]"),
        None => base,
    }
}
