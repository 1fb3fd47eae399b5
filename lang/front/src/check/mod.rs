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
//! scopes, emitter), [`expr`], [`call`] (overload resolution, user and
//! builtin calls), [`intrinsic`] (renderer queries, `isconnected`,
//! closures), [`ctor`] (struct, type and matrix constructors), [`stmt`].

mod call;
mod ctor;
mod intrinsic;
mod consts;
mod conv;
mod expr;
mod func;
mod stmt;
mod written;

use std::collections::HashMap;
use std::rc::Rc;

use crate::ast;
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Handle};
use crate::span::Span;
use crate::types::{BaseType, StructId, Type};

/// The largest array length a declaration may ask for (the memory of one
/// array is validated before anything allocates it).
pub const MAX_ARRAY_LEN: u32 = 1 << 16;

/// Checks a translation unit and lowers it to IR. Returns a module only
/// when there are no errors; the diagnostics (errors and warnings) are in
/// source order per function. Derivative calls (`Dx`, `filterwidth`, ...)
/// are left as builtin calls: consumers take the module from
/// `nimbus_lang_transform::checked::check`, which expands them.
pub fn check(unit: &ast::TranslationUnit) -> (Option<ir::Module>, Vec<Diagnostic>) {
    let mut ck = Checker::new(unit);
    ck.run();
    let mut diags = std::mem::take(&mut ck.diags);
    // A function lowered for several array lengths reports its errors once.
    let mut seen = std::collections::HashSet::new();
    diags.retain(|d| seen.insert((d.message.clone(), d.primary_span())));
    if diags.iter().any(|d| d.is_error()) {
        return (None, diags);
    }
    // Derivative calls are still in the module: the checked IR is what the
    // source says. `nimbus_lang_transform::checked::check` (which
    // `nimbus_lang::check::check` is) expands them for every consumer.
    (Some(ck.module), diags)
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
    /// The signature as written, with struct names from `module`.
    pub fn signature(&self, module: &ir::Module) -> String {
        let ps: Vec<String> = self
            .params
            .iter()
            .map(|p| {
                let t = if p.unsized_array {
                    format!("{}[]", module.type_name(p.ty.element()))
                } else {
                    module.type_name(p.ty)
                };
                if p.is_output { format!("output {t}") } else { t }
            })
            .collect();
        format!("{} {}({})", module.type_name(self.ret), self.name, ps.join(", "))
    }
}

pub(crate) struct Checker<'a> {
    pub unit: &'a ast::TranslationUnit,
    pub module: ir::Module,
    pub diags: Vec<Diagnostic>,
    pub structs: HashMap<String, (StructId, Span)>,
    /// Visible user functions by name, overloads in declaration order.
    pub funcs: HashMap<String, Vec<UserFn>>,
    pub fn_decls: Vec<Rc<ast::FunctionDecl>>,
    /// Top-level definitions already declared by an earlier prototype (a
    /// forward declaration), by address in the unit, with their signature.
    pub forwarded: HashMap<*const ast::FunctionDecl, UserFn>,
    /// Prototypes that bind to nothing Nimbus has: by name, where each was
    /// declared and its signature. A call that finds nothing else names it.
    pub missing: HashMap<String, Vec<(Span, String)>>,
    /// While a nested function definition is lowered: the variables of the
    /// bodies around it (which it cannot see), for a help line.
    pub enclosing_vars: Vec<String>,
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
            forwarded: HashMap::new(),
            missing: HashMap::new(),
            enclosing_vars: Vec::new(),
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
        for (i, item) in unit.items.iter().enumerate() {
            match item {
                ast::Item::Struct(s) => self.declare_struct(s),
                ast::Item::Function(f) if f.body.is_none() => self.declare_prototype(f, &unit.items[i + 1..]),
                ast::Item::Function(f) => match self.forwarded.get(&(f as *const _)).cloned() {
                    Some(uf) => {
                        if !uf.params.iter().any(|p| p.unsized_array) {
                            self.instantiate(&uf, &[]);
                        }
                    }
                    None => {
                        self.declare_function(Rc::new(f.clone()), true);
                    }
                },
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
                // A closure field is a closure value like any other (OSL
                // allows it; MaterialX-style shaders carry their lobes in
                // structs).
                Some(t) if t.base == BaseType::Void => {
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

    /// The result type and parameters of a declaration (reports unknown
    /// types and bad array lengths). `None` on error.
    pub fn signature_of(&mut self, f: &ast::FunctionDecl) -> Option<(Type, Vec<ParamSig>)> {
        let rbase = self.base_type(&f.ret)?;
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
        ok.then_some((ret, params))
    }

    /// Declares a function definition (visible from here on). Lowers it
    /// now when `lower_now` and it has no unsized array parameters, so
    /// errors in functions nobody calls are reported.
    pub fn declare_function(&mut self, f: Rc<ast::FunctionDecl>, lower_now: bool) -> Option<UserFn> {
        if self.check_name_free(&f.name).is_some() {
            return None;
        }
        let (ret, params) = self.signature_of(&f)?;
        // A closure's name is free for functions of other arities (sky
        // shaders define `float rayleigh(float mu)`): a call with a user
        // function's arity calls it (`check::call`). The closure's own
        // arity would hide the closure, and is an error.
        if let Some((_, _, ps)) = crate::builtins::CLOSURES.iter().find(|(n, _, _)| *n == f.name.name)
            && ps.len() == params.len()
        {
            self.error(Diagnostic::error(
                format!("`{}` is a closure and cannot be redefined", f.name.name),
                f.name.span,
            ));
            return None;
        }
        let decl = self.fn_decls.len();
        let name = f.name.name.clone();
        let span = f.name.span;
        self.fn_decls.push(f);
        let uf = UserFn { decl, name: name.clone(), params, ret, span };
        let overloads = self.funcs.entry(name.clone()).or_default();
        if let Some(prev) = overloads.iter().find(|o| same_params(&o.params, &uf.params)) {
            let first = prev.span;
            self.error(
                Diagnostic::error(
                    format!("function `{name}` is defined more than once with the same parameters"),
                    span,
                )
                .with_label_text("redefined here")
                .with_secondary(first, "first defined here"),
            );
            return None;
        }
        let has_unsized = uf.params.iter().any(|p| p.unsized_array);
        overloads.push(uf.clone());
        if lower_now && !has_unsized {
            self.instantiate(&uf, &[]);
        }
        Some(uf)
    }

    /// A declaration without a body (`closure color f(normal N) BUILTIN;`,
    /// as in OSL's stdosl.h and Cycles' stdcycles.h). In order:
    /// - a definition with the same parameters among `later` items makes it
    ///   a forward declaration: the function is visible from here;
    /// - a user function already defined with those parameters: nothing to
    ///   do;
    /// - a builtin or closure Nimbus has: it binds to it when one of its
    ///   overloads has these parameters and result (the same parameters
    ///   with another result is a located error);
    /// - otherwise it is remembered, and a call that finds nothing else is
    ///   an error that names it (so a header may declare what Nimbus lacks,
    ///   as long as the shader does not call it).
    pub fn declare_prototype(&mut self, f: &ast::FunctionDecl, later: &'a [ast::Item]) {
        if self.check_name_free(&f.name).is_some() {
            return;
        }
        let Some((ret, params)) = self.signature_of(f) else { return };
        let name = f.name.name.as_str();
        let wrong_result = |ck: &mut Self, found: Type, first: Span, what: &str| {
            let (r, t) = (ck.module.type_name(ret), ck.module.type_name(found));
            ck.error(
                Diagnostic::error(
                    format!("declaration of `{name}` returns `{r}` but {what} returns `{t}`"),
                    f.ret.span,
                )
                .with_label_text(format!("declared `{r}`"))
                .with_secondary(first, format!("returns `{t}`")),
            );
        };
        for item in later {
            let ast::Item::Function(d) = item else { continue };
            if d.body.is_none() || d.name.name != name {
                continue;
            }
            // Quietly: a later definition may use a struct declared after
            // this point (it is reported, if at all, where it is declared).
            let n = self.diags.len();
            let sig = self.signature_of(d);
            self.diags.truncate(n);
            let Some((r2, p2)) = sig else { continue };
            if !same_params(&params, &p2) {
                continue;
            }
            if r2 != ret {
                wrong_result(self, r2, d.name.span, "its definition");
                return;
            }
            if let Some(uf) = self.declare_function(Rc::new(d.clone()), false) {
                self.forwarded.insert(d as *const _, uf);
            }
            return;
        }
        if let Some(prev) =
            self.funcs.get(name).and_then(|os| os.iter().find(|o| same_params(&o.params, &params)))
        {
            let (r2, s2) = (prev.ret, prev.span);
            if r2 != ret {
                wrong_result(self, r2, s2, "its definition");
            }
            return;
        }
        if crate::builtins::unsupported(name).is_some() {
            // The call reports that the feature is unsupported.
            return;
        }
        match call::builtin_declaration(name, &params, ret) {
            call::DeclMatch::Binds => {}
            call::DeclMatch::WrongResult(found, sigs) => {
                let (r, t) = (self.module.type_name(ret), self.module.type_name(found));
                let mut d = Diagnostic::error(
                    format!("declaration of builtin `{name}` returns `{r}`, but Nimbus's returns `{t}`"),
                    f.ret.span,
                )
                .with_label_text(format!("declared `{r}`"));
                for s in sigs {
                    d = d.with_note(format!("Nimbus has: {s}"));
                }
                self.error(d.with_help("declare it as Nimbus has it, or remove the declaration"));
            }
            call::DeclMatch::Missing => {
                let sig = UserFn { decl: 0, name: name.to_string(), params, ret, span: f.name.span }
                    .signature(&self.module);
                self.missing.entry(name.to_string()).or_default().push((f.name.span, sig));
            }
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
        let decl = Rc::clone(&self.fn_decls[uf.decl]);
        let errors_before = self.diags.iter().filter(|d| d.is_error()).count();
        let func = func::lower_user_function(self, &decl, uf, lens);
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

/// Two parameter lists that declare the same function (types and array
/// shapes equal; names and `output` do not matter, as for overloads).
pub(crate) fn same_params(a: &[ParamSig], b: &[ParamSig]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.ty == y.ty && x.unsized_array == y.unsized_array)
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
