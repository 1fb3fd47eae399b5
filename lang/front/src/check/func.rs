//! The per-function builder: the IR function under construction, lexical
//! scopes, and the emitter that places `Emit` statements.
//!
//! Emitter invariant: `emit_start` is the first handle of the run of
//! value expressions appended since the last statement; the run is closed
//! (one `Emit` pushed on the innermost open block) before any statement is
//! pushed, before a block opens or closes, and before a never-emitted
//! expression (literal, pointer, `CallResult`) is appended. So each value
//! expression is in exactly one `Emit`, in the block where it was built,
//! before its first use.

use std::collections::HashMap;

use super::{Checker, UserFn, consts, conv};
use crate::ast;
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Expression, Handle};
use crate::span::Span;
use crate::types::{BaseType, Type};

/// A checked value: an expression handle, its type, and whether it is a
/// pointer (storage) or a value.
#[derive(Copy, Clone, Debug)]
pub struct Val {
    pub h: Handle<Expression>,
    pub ty: Type,
    pub ptr: bool,
}

#[derive(Clone, Debug)]
pub enum Binding {
    Local {
        h: Handle<ir::LocalVariable>,
        ty: Type,
        span: Span,
    },
    /// `writable`: output params. `param` is the span of the declaration.
    Arg {
        index: u32,
        ty: Type,
        writable: bool,
        span: Span,
    },
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Ctx {
    Shader,
    User,
}

pub struct Lower<'c, 'a> {
    pub ck: &'c mut Checker<'a>,
    pub f: ir::Function,
    pub is_ptr: Vec<bool>,
    pub blocks: Vec<ir::Block>,
    emit_start: Option<usize>,
    pub scopes: Vec<HashMap<String, Binding>>,
    pub loop_depth: u32,
    pub ctx: Ctx,
    pub returns: u32,
    /// Shader input parameters the body writes, by name: the argument
    /// index and the local that stands for the parameter in the body.
    pub param_copies: HashMap<String, (u32, Handle<ir::LocalVariable>)>,
    /// Per scope (in step with `scopes`): for each name a nested function
    /// definition declared in it, the overloads visible before, restored
    /// when the scope ends.
    nested_fns: Vec<Vec<(String, Vec<UserFn>)>>,
}

impl<'c, 'a> Lower<'c, 'a> {
    pub fn new(ck: &'c mut Checker<'a>, f: ir::Function, ctx: Ctx) -> Lower<'c, 'a> {
        Lower {
            ck,
            f,
            is_ptr: Vec::new(),
            blocks: vec![ir::Block::new()],
            emit_start: None,
            scopes: vec![HashMap::new()],
            loop_depth: 0,
            ctx,
            returns: 0,
            param_copies: HashMap::new(),
            nested_fns: vec![Vec::new()],
        }
    }

    pub fn error(&mut self, d: Diagnostic) {
        self.ck.error(d);
    }

    pub fn tname(&self, t: Type) -> String {
        self.ck.module.type_name(t)
    }

    // --- emitter ---

    /// Appends an expression. `ptr` marks pointer-valued expressions
    /// (never emitted).
    pub fn add(&mut self, e: Expression, ty: Type, span: Span, ptr: bool) -> Handle<Expression> {
        if ptr || e.needs_no_emit() {
            self.flush();
        } else if self.emit_start.is_none() {
            self.emit_start = Some(self.f.expressions.len());
        }
        self.is_ptr.push(ptr);
        self.f.add_expr(e, ty, span)
    }

    pub fn value(&mut self, e: Expression, ty: Type, span: Span) -> Val {
        let h = self.add(e, ty, span, false);
        Val { h, ty, ptr: false }
    }

    pub fn literal(&mut self, l: ir::Literal, ty: Type, span: Span) -> Val {
        self.value(Expression::Literal(l), ty, span)
    }

    pub fn flush(&mut self) {
        if let Some(s) = self.emit_start.take() {
            let end = self.f.expressions.len();
            if end > s {
                let first = Handle::from_index(s);
                let span = self.f.expressions.get_span(first);
                self.top().push(ir::Statement::Emit(ir::Range::from_indices(s, end)), span);
            }
        }
    }

    fn top(&mut self) -> &mut ir::Block {
        if self.blocks.is_empty() {
            self.blocks.push(ir::Block::new());
        }
        let n = self.blocks.len() - 1;
        &mut self.blocks[n]
    }

    pub fn push(&mut self, s: ir::Statement, span: Span) {
        self.flush();
        self.top().push(s, span);
    }

    pub fn begin_block(&mut self) {
        self.flush();
        self.blocks.push(ir::Block::new());
    }

    pub fn end_block(&mut self) -> ir::Block {
        self.flush();
        if self.blocks.len() > 1 { self.blocks.pop().unwrap_or_default() } else { ir::Block::new() }
    }

    /// Appends the statements of `b` to the current block.
    pub fn splice(&mut self, b: ir::Block) {
        self.flush();
        for (s, sp) in b.stmts.into_iter().zip(b.spans) {
            self.top().push(s, sp);
        }
    }

    /// Reads a value (loads pointers).
    pub fn load(&mut self, v: Val, span: Span) -> Val {
        if v.ptr { self.value(Expression::Load { pointer: v.h }, v.ty, span) } else { v }
    }

    /// A fresh local variable (not in any scope), as a pointer.
    pub fn temp(&mut self, name: &str, ty: Type, span: Span) -> Val {
        let h = self.f.locals.append(ir::LocalVariable { name: name.to_string(), ty, span }, span);
        let p = self.add(Expression::Local(h), ty, span, true);
        Val { h: p, ty, ptr: true }
    }

    // --- scopes ---

    pub fn push_scope(&mut self) {
        self.scopes.push(HashMap::new());
        self.nested_fns.push(Vec::new());
    }
    pub fn pop_scope(&mut self) {
        self.scopes.pop();
        for (name, before) in self.nested_fns.pop().unwrap_or_default().into_iter().rev() {
            if before.is_empty() {
                self.ck.funcs.remove(&name);
            } else {
                self.ck.funcs.insert(name, before);
            }
        }
    }

    /// A function defined (or declared) inside a body. As in OSL, its name
    /// is visible from its definition to the end of the enclosing block,
    /// and hides a function of the same parameters from outside that
    /// block. Its body sees what a top-level function sees (globals,
    /// structs, the functions visible here, its own parameters), not the
    /// enclosing body's variables: Nimbus functions do not capture.
    pub fn nested_function(&mut self, f: &std::rc::Rc<ast::FunctionDecl>) {
        let name = &f.name.name;
        let n = self.nested_fns.len() - 1;
        if !self.nested_fns[n].iter().any(|(k, _)| k == name) {
            let before = self.ck.funcs.get(name).cloned().unwrap_or_default();
            self.nested_fns[n].push((name.clone(), before));
            if let Some((_, params)) = self.ck.signature_of(f)
                && let Some(os) = self.ck.funcs.get_mut(name)
            {
                os.retain(|o| !super::same_params(&o.params, &params));
            }
        }
        if f.body.is_some() {
            // For the help line of a name the body cannot see.
            let outer: Vec<String> = self.scopes.iter().flat_map(|s| s.keys().cloned()).collect();
            let saved = std::mem::replace(&mut self.ck.enclosing_vars, outer);
            self.ck.declare_function(std::rc::Rc::clone(f), true);
            self.ck.enclosing_vars = saved;
        } else {
            self.ck.declare_prototype(f, &[]);
        }
    }

    pub fn lookup(&self, name: &str) -> Option<Binding> {
        self.scopes.iter().rev().find_map(|s| s.get(name).cloned())
    }

    /// Declares a name in the innermost scope; a second declaration in the
    /// same scope is an error (shadowing an outer scope, or a global such
    /// as `u`, is allowed, as in C and OSL).
    pub fn declare(&mut self, name: &ast::Ident, b: Binding) -> bool {
        let n = self.scopes.len() - 1;
        if let Some(prev) = self.scopes[n].get(&name.name) {
            let first = match prev {
                Binding::Local { span, .. } | Binding::Arg { span, .. } => *span,
            };
            self.error(
                Diagnostic::error(format!("`{}` is already declared in this scope", name.name), name.span)
                    .with_label_text("redeclared here")
                    .with_secondary(first, "first defined here"),
            );
            return false;
        }
        self.scopes[n].insert(name.name.clone(), b);
        true
    }

    /// Declares a local variable and returns its pointer.
    pub fn declare_local(&mut self, name: &ast::Ident, ty: Type) -> Val {
        let h = self
            .f
            .locals
            .append(ir::LocalVariable { name: name.name.clone(), ty, span: name.span }, name.span);
        self.declare(name, Binding::Local { h, ty, span: name.span });
        let p = self.add(Expression::Local(h), ty, name.span, true);
        Val { h: p, ty, ptr: true }
    }

    /// Converts a value to `to` implicitly, or reports a mismatch.
    /// `what` says where the value goes ("initializer", "argument 2", ...).
    pub fn coerce(&mut self, v: Val, to: Type, span: Span, what: &str) -> Option<Val> {
        let v = self.load(v, span);
        if v.ty == to {
            return Some(v);
        }
        if conv::rank(v.ty, to).is_none() {
            let (from, to_s) = (self.tname(v.ty), self.tname(to));
            let mut d =
                Diagnostic::error(format!("mismatched types: expected `{to_s}`, found `{from}`"), span)
                    .with_label_text(format!("{what} of type `{from}`"));
            if v.ty == Type::FLOAT && to == Type::INT {
                d = d.with_help("float does not convert to int implicitly; write `int(...)` to truncate");
            }
            self.error(d);
            return None;
        }
        Some(self.convert(v, to, span))
    }

    /// An explicit or already-checked conversion (no diagnostics).
    pub fn convert(&mut self, v: Val, to: Type, span: Span) -> Val {
        let v = self.load(v, span);
        if v.ty == to {
            return v;
        }
        if let Expression::Literal(l) = &self.f.expressions[v.h] {
            // Fold conversions of literals so constants stay literals.
            let folded = match (l, to.base) {
                (ir::Literal::Float(f), BaseType::Int) if !to.is_array() => {
                    Some(ir::Literal::Int(consts::float_to_int(*f)))
                }
                _ => consts::convert(l.clone(), v.ty, to),
            };
            if let Some(l) = folded {
                return self.literal(l, to, span);
            }
        }
        self.value(Expression::Convert { operand: v.h, to }, to, span)
    }

    /// A condition as an int (non-zero is true): ints as is, floats and
    /// triples compared with zero, strings non-empty is not OSL, so not
    /// allowed.
    pub fn truth(&mut self, v: Val, span: Span) -> Option<Val> {
        let v = self.load(v, span);
        if v.ty.is_array() {
            let t = self.tname(v.ty);
            self.error(Diagnostic::error(
                format!("an array of type `{t}` cannot be used as a condition"),
                span,
            ));
            return None;
        }
        match v.ty.base {
            BaseType::Int => Some(v),
            BaseType::Float | BaseType::Color | BaseType::Point | BaseType::Vector | BaseType::Normal => {
                let zero = if v.ty.base == BaseType::Float {
                    self.literal(ir::Literal::Float(0.0), v.ty, span)
                } else {
                    self.literal(ir::Literal::Triple([0.0; 3]), v.ty, span)
                };
                Some(self.value(
                    Expression::Binary { op: ir::BinaryOp::Ne, left: v.h, right: zero.h },
                    Type::INT,
                    span,
                ))
            }
            _ => {
                let t = self.tname(v.ty);
                self.error(
                    Diagnostic::error(format!("a value of type `{t}` cannot be used as a condition"), span)
                        .with_label_text("expected int, float or a triple"),
                );
                None
            }
        }
    }

    pub fn finish(mut self) -> ir::Function {
        self.flush();
        let body = if self.blocks.is_empty() { ir::Block::new() } else { self.blocks.swap_remove(0) };
        self.f.body = body;
        self.f
    }
}

/// Lowers a user function for the given unsized-param lengths.
pub fn lower_user_function(
    ck: &mut Checker<'_>,
    decl: &ast::FunctionDecl,
    uf: &UserFn,
    lens: &[u32],
) -> Option<ir::Function> {
    let mut f = ir::Function::new(decl.name.name.clone(), ir::FunctionKind::User, uf.ret, decl.span);
    let mut lens_iter = lens.iter();
    let mut types = Vec::new();
    for (p, ast_p) in uf.params.iter().zip(&decl.params) {
        let ty = if p.unsized_array { Type::array_of(p.ty.base, *lens_iter.next()?) } else { p.ty };
        types.push(ty);
        f.arguments.push(ir::Argument {
            name: p.name.clone(),
            ty,
            is_output: p.is_output,
            default: None,
            default_value: None,
            unsized_array: p.unsized_array,
            metadata: Vec::new(),
            span: ast_p.span,
        });
    }
    let mut lw = Lower::new(ck, f, Ctx::User);
    for (i, (p, ast_p)) in uf.params.iter().zip(&decl.params).enumerate() {
        lw.declare(
            &ast_p.name,
            Binding::Arg { index: i as u32, ty: types[i], writable: p.is_output, span: ast_p.name.span },
        );
    }
    lw.push_scope();
    for s in decl.body.iter().flat_map(|b| &b.stmts) {
        lw.stmt(s);
    }
    lw.pop_scope();
    if uf.ret != Type::VOID && lw.returns == 0 {
        let r = lw.tname(uf.ret);
        lw.error(
            Diagnostic::error(
                format!("function `{}` must return a value of type `{r}`", decl.name.name),
                decl.name.span,
            )
            .with_label_text("no `return` in this function"),
        );
    }
    Some(lw.finish())
}

/// Lowers the shader: parameters (types, defaults, metadata) and body.
pub fn lower_shader(ck: &mut Checker<'_>, s: &ast::ShaderDecl) -> Option<ir::Function> {
    let kind = ir::FunctionKind::Shader(s.kind);
    let mut f = ir::Function::new(s.name.name.clone(), kind, Type::VOID, s.span);
    f.metadata = metadata(ck, &s.metadata);
    let mut lw = Lower::new(ck, f, Ctx::Shader);
    for (i, p) in s.params.iter().enumerate() {
        lw.shader_param(i as u32, p);
    }
    lw.push_scope();
    // OSL lets the body assign to an input parameter: the parameter is a
    // local initialized with its value (instance value, connection or
    // default). Only the inputs the body may write get a local, so every
    // other parameter stays an argument (which the group linker and
    // `isconnected` see as such).
    let mut written = std::collections::HashSet::new();
    super::written::names_in_block(lw.ck, &s.body.stmts, &mut written);
    for (i, p) in s.params.iter().enumerate() {
        if p.is_output || !written.contains(&p.name.name) {
            continue;
        }
        let Some(Binding::Arg { index, ty, .. }) = lw.lookup(&p.name.name) else { continue };
        if index != i as u32 {
            continue;
        }
        let arg = lw.add(Expression::Argument(index), ty, p.name.span, true);
        let value = lw.load(Val { h: arg, ty, ptr: true }, p.name.span);
        let local = lw.declare_local(&p.name, ty);
        lw.push(ir::Statement::Store { pointer: local.h, value: value.h }, p.name.span);
        if let Some(Binding::Local { h, .. }) = lw.lookup(&p.name.name) {
            lw.param_copies.insert(p.name.name.clone(), (index, h));
        }
    }
    for st in &s.body.stmts {
        lw.stmt(st);
    }
    lw.pop_scope();
    Some(lw.finish())
}

/// Evaluates metadata entries; a non-constant value is an error.
pub fn metadata(ck: &mut Checker<'_>, md: &[ast::Metadata]) -> Vec<ir::Metadata> {
    let mut out = Vec::new();
    for m in md {
        let Some(base) = ck.base_type(&m.ty) else { continue };
        let ty = match &m.array {
            None => Type::scalar(base),
            Some(_) => match consts::eval_typed(&m.value) {
                Some((_, t)) if t.is_array() => Type::array_of(base, t.array.unwrap_or(0)),
                _ => Type::array_of(base, 0),
            },
        };
        match consts::eval_typed(&m.value) {
            Some((lit, t)) => match consts::convert(lit, t, ty) {
                Some(value) => out.push(ir::Metadata { name: m.name.name.clone(), ty, value }),
                None => ck.error(
                    Diagnostic::error(
                        format!("metadata `{}` has type `{ty}` but its value is `{t}`", m.name.name),
                        m.value.span,
                    )
                    .with_label_text(format!("a `{t}`")),
                ),
            },
            None => ck.error(
                Diagnostic::error(format!("metadata `{}` must be a constant", m.name.name), m.value.span)
                    .with_label_text("not a constant expression")
                    .with_help("metadata values are literals or arithmetic on literals"),
            ),
        }
    }
    out
}

impl Lower<'_, '_> {
    fn shader_param(&mut self, index: u32, p: &ast::ShaderParam) {
        let md = metadata(self.ck, &p.metadata);
        let Some(base) = self.ck.base_type(&p.ty) else { return };
        if base == BaseType::Void {
            self.error(Diagnostic::error("a shader parameter cannot have type `void`", p.ty.span));
            return;
        }
        let mut unsized_array = false;
        let mut ty = match &p.array {
            None => Some(Type::scalar(base)),
            Some(sfx) => match self.ck.array_len(sfx) {
                Ok(Some(n)) => Some(Type::array_of(base, n)),
                Ok(None) => {
                    unsized_array = true;
                    None
                }
                Err(()) => return,
            },
        };
        let Some(default) = &p.default else {
            self.error(
                Diagnostic::error(
                    format!("shader parameter `{}` has no default value", p.name.name),
                    p.name.span,
                )
                .with_label_text("needs `= value`")
                .with_help("OSL requires every shader parameter to have a default, e.g. `float density = 1`"),
            );
            return;
        };
        if unsized_array {
            // The length comes from the default's value.
            let n = match &default.kind {
                ast::ExprKind::InitList(items) => items.len() as u32,
                _ => {
                    let v = self.expr_probe_type(default);
                    match v.and_then(|t| t.array) {
                        Some(n) => n,
                        None => {
                            self.error(
                                Diagnostic::error(
                                    format!(
                                        "unsized array parameter `{}` needs an array default",
                                        p.name.name
                                    ),
                                    default.span,
                                )
                                .with_help("write the elements, e.g. `float knots[] = { 0, 0.5, 1 }`"),
                            );
                            return;
                        }
                    }
                }
            };
            if n == 0 || n > super::MAX_ARRAY_LEN {
                self.error(Diagnostic::error(format!("array length {n} is out of range"), default.span));
                return;
            }
            ty = Some(Type::array_of(base, n));
        }
        let Some(ty) = ty else { return };
        // The default block: may read earlier parameters only (a parameter
        // enters the scope after its own default).
        self.begin_block();
        let ptr = self.add(Expression::Argument(index), ty, p.name.span, true);
        let ok = match self.coerce_expr(default, ty, "default value") {
            Some(v) => {
                self.push(ir::Statement::Store { pointer: ptr, value: v.h }, default.span);
                true
            }
            None => false,
        };
        let block = self.end_block();
        let default_value = if ty == Type::CLOSURE {
            matches!(default.kind, ast::ExprKind::IntLit(0)).then_some(ir::Literal::NullClosure)
        } else {
            consts::eval_typed(default).and_then(|(l, t)| consts::convert(l, t, ty))
        };
        self.f.arguments.push(ir::Argument {
            name: p.name.name.clone(),
            ty,
            is_output: p.is_output,
            default: if ok { Some(block) } else { None },
            default_value,
            unsized_array,
            metadata: md,
            span: p.span,
        });
        self.declare(&p.name, Binding::Arg { index, ty, writable: p.is_output, span: p.name.span });
    }
}
