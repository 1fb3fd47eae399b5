//! The IR validator: checks the invariants `ir.rs` states, so that the
//! interpreter, optimizer and JIT can trust a module once it passes.
//!
//! Checked, per function:
//! - `expr_types` has one entry per expression;
//! - every operand handle is smaller than its user's, and in range;
//!   locals, arguments, functions, structs and builtins referenced exist;
//! - literals have the shape of their type;
//! - operand types: `Access` on an array or triple with an int index,
//!   `AccessIndex` in range of its array / triple / struct, `AccessMatrix`
//!   on a matrix, `Load` of a pointer, `Binary` operands of one type (any two
//!   triples, or matrix with float for `*` and `/`) with the right result,
//!   `Select` with an int condition and equal branches, `Convert` to its
//!   own type, `Compose` with the right parts, closure operands;
//! - pointer vs value: value operands are never pointers, `Load` and
//!   `Store` take pointers, only `Ci` among globals is stored to, and
//!   `output` arguments of calls are pointers of the parameter's type;
//! - emission: expressions that need evaluation are covered by an `Emit`
//!   before any use, and are used only where that `Emit` is in scope (the
//!   same block or an enclosing one; a loop's `continuing` and `break_if`
//!   see its body); `Emit` never covers literals, pointers or call results;
//!   a `CallResult` belongs to exactly one call, which must run before its
//!   use;
//! - builtin calls match their overload in [`crate::builtins::TABLE`]:
//!   argument count (with `...`), concrete types up to triple relabelling,
//!   one gentype `T` per call, arrays for `X[]`, pointers exactly for `out`
//!   parameters (and no `out` parameters in a pure `Builtin` expression),
//!   and the result type;
//! - `Break`/`Continue` only inside a loop body, `Return` values of the
//!   function's result type.

use std::fmt;

use crate::builtins::TABLE;
use crate::ir::{BinaryOp, Block, Expression, Function, Handle, Literal, Module, Statement, UnaryOp};
use crate::span::Span;
use crate::types::{BaseType, Type};

/// One broken invariant.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidationError {
    /// The function it was found in.
    pub function: String,
    pub message: String,
    pub span: Span,
}

impl fmt::Display for ValidationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "in function `{}`: {}", self.function, self.message)
    }
}

impl std::error::Error for ValidationError {}

/// True if `h` is a pointer expression: `Local`, `Argument`, `Global`, or
/// an access chain whose base is a pointer. Malformed chains (a base that
/// is not earlier) are not pointers.
pub fn is_pointer_expr(func: &Function, h: Handle<Expression>) -> bool {
    let mut cur = h;
    loop {
        if cur.index() >= func.expressions.len() {
            return false;
        }
        match &func.expressions[cur] {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => return true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => {
                if *base >= cur {
                    return false;
                }
                cur = *base;
            }
            _ => return false,
        }
    }
}

/// The root of a pointer chain (`Local`, `Argument` or `Global`).
fn pointer_root(func: &Function, h: Handle<Expression>) -> Option<&Expression> {
    let mut cur = h;
    loop {
        if cur.index() >= func.expressions.len() {
            return None;
        }
        match &func.expressions[cur] {
            e @ (Expression::Local(_) | Expression::Argument(_) | Expression::Global(_)) => return Some(e),
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => {
                if *base >= cur {
                    return None;
                }
                cur = *base
            }
            _ => return None,
        }
    }
}

/// Validates every function of the module.
pub fn validate(module: &Module) -> Result<(), Vec<ValidationError>> {
    let mut errors = Vec::new();
    if let Some(s) = module.shader
        && s.index() >= module.functions.len()
    {
        errors.push(ValidationError {
            function: String::new(),
            message: "the shader handle is out of range".into(),
            span: Span::DUMMY,
        });
    }
    for (fh, func) in module.functions.iter() {
        let mut v = FnValidator {
            module,
            func,
            is_shader: module.shader == Some(fh),
            errors: &mut errors,
            emitted: vec![false; func.expressions.len()],
            call_result_owned: vec![false; func.expressions.len()],
        };
        v.run();
    }
    if errors.is_empty() { Ok(()) } else { Err(errors) }
}

struct FnValidator<'a> {
    module: &'a Module,
    func: &'a Function,
    is_shader: bool,
    errors: &'a mut Vec<ValidationError>,
    /// Expressions whose value is available at the current point.
    emitted: Vec<bool>,
    /// CallResults already claimed by a call.
    call_result_owned: Vec<bool>,
}

/// Where a block sits, for `break`/`continue` checks.
#[derive(Copy, Clone, PartialEq)]
enum Ctx {
    Plain,
    LoopBody,
    Continuing,
}

fn literal_fits(module: &Module, lit: &Literal, ty: Type) -> bool {
    if let Some(n) = ty.array {
        return match lit {
            Literal::Aggregate(items) => {
                items.len() == n as usize && items.iter().all(|l| literal_fits(module, l, ty.element()))
            }
            _ => false,
        };
    }
    match (lit, ty.base) {
        (Literal::Int(_), BaseType::Int) | (Literal::Float(_), BaseType::Float) => true,
        (Literal::Triple(_), b) => b.is_triple(),
        (Literal::Matrix(_), BaseType::Matrix)
        | (Literal::String(_), BaseType::String)
        | (Literal::NullClosure, BaseType::Closure) => true,
        (Literal::Aggregate(items), BaseType::Struct(id)) => match module.structs.get(id.0 as usize) {
            Some(def) => {
                def.fields.len() == items.len()
                    && def.fields.iter().zip(items).all(|(f, l)| literal_fits(module, l, f.ty))
            }
            None => false,
        },
        _ => false,
    }
}

/// Type of element `index` of a value of type `ty` (constant index).
fn element_type(module: &Module, ty: Type, index: Option<u32>) -> Option<Type> {
    if let Some(n) = ty.array {
        return match index {
            Some(i) if i >= n => None,
            _ => Some(ty.element()),
        };
    }
    match ty.base {
        b if b.is_triple() => match index {
            Some(i) if i >= 3 => None,
            _ => Some(Type::FLOAT),
        },
        BaseType::Struct(id) => {
            let i = index?;
            module.structs.get(id.0 as usize)?.fields.get(i as usize).map(|f| f.ty)
        }
        _ => None,
    }
}

fn same_kind(a: Type, b: Type) -> bool {
    a == b || (a.is_triple() && b.is_triple())
}

/// Checks a builtin call's argument types (and, for `out` parameters,
/// pointer-ness) against its overload in [`TABLE`]. Returns a message for
/// the first mismatch.
pub fn check_signature(
    b: crate::builtins::BuiltinRef,
    args: &[(Type, bool)],
    result: Option<Type>,
    allow_out: bool,
) -> Result<(), String> {
    let entry =
        TABLE.get(b.builtin as usize).ok_or_else(|| format!("builtin index {} out of range", b.builtin))?;
    let ov = entry
        .overloads
        .get(b.overload as usize)
        .ok_or_else(|| format!("builtin `{}` has no overload {}", entry.name, b.overload))?;
    let variadic = ov.params.last().is_some_and(|p| p.ends_with("..."));
    let fixed = if variadic { ov.params.len() - 1 } else { ov.params.len() };
    if args.len() < fixed || (!variadic && args.len() != fixed) {
        return Err(format!(
            "`{}` overload {} takes {} arguments, given {}",
            entry.name,
            b.overload,
            fixed,
            args.len()
        ));
    }
    let mut gentype: Option<Type> = None;
    let mut check = |word: &str, ty: Type, what: &str| -> Result<(), String> {
        let (word, array) = match word.strip_suffix("[]") {
            Some(w) => (w, true),
            None => (word, false),
        };
        if word == "?" {
            return Ok(());
        }
        if array != ty.is_array() {
            return Err(format!(
                "`{}`: {what} is a {ty}, the signature says `{word}{}`",
                entry.name,
                if array { "[]" } else { "" }
            ));
        }
        let elem = ty.element();
        let ok = if word == "T" {
            let is_gen = elem == Type::FLOAT || elem.is_triple();
            match gentype {
                Some(g) => is_gen && same_kind(g, elem),
                None => {
                    gentype = Some(elem);
                    is_gen
                }
            }
        } else {
            BaseType::from_name(word).map(Type::scalar).is_some_and(|t| same_kind(t, elem))
        };
        if ok {
            Ok(())
        } else {
            Err(format!("`{}`: {what} is a {ty}, the signature says `{word}`", entry.name))
        }
    };
    for (i, (ty, is_ptr)) in args.iter().enumerate() {
        let word = ov.params.get(i.min(ov.params.len().saturating_sub(1))).copied().unwrap_or("?");
        let word = word.strip_suffix("...").unwrap_or(word);
        let (word, is_out) = match word.strip_prefix("out ") {
            Some(w) => (w, true),
            None => (word, false),
        };
        if is_out && !allow_out {
            return Err(format!("`{}` has an output parameter and cannot be a pure expression", entry.name));
        }
        if is_out != *is_ptr {
            let want = if is_out { "a pointer (output)" } else { "a value" };
            return Err(format!("`{}`: argument {i} must be {want}", entry.name));
        }
        check(word, *ty, &format!("argument {i}"))?;
    }
    match (ov.ret, result) {
        ("void", None) => Ok(()),
        ("void", Some(_)) => Err(format!("`{}` returns void but the call has a result", entry.name)),
        (_, None) => Ok(()),
        (r, Some(t)) => check(r, t, "the result"),
    }
}

impl<'a> FnValidator<'a> {
    fn error(&mut self, span: Span, msg: impl Into<String>) {
        self.errors.push(ValidationError { function: self.func.name.clone(), message: msg.into(), span });
    }

    fn expr_err(&mut self, h: Handle<Expression>, msg: impl fmt::Display) {
        let span = self.func.expressions.get_span(h);
        self.error(span, format!("expression %{}: {msg}", h.index()));
    }

    fn ty(&self, h: Handle<Expression>) -> Type {
        self.func.expr_types.get(h.index()).copied().unwrap_or(Type::VOID)
    }

    fn run(&mut self) {
        let func = self.func;
        if func.expr_types.len() != func.expressions.len() {
            self.error(
                func.span,
                format!(
                    "expr_types has {} entries for {} expressions",
                    func.expr_types.len(),
                    func.expressions.len()
                ),
            );
            return;
        }
        let before = self.errors.len();
        for (h, e) in func.expressions.iter() {
            self.check_expression(h, e);
        }
        if self.errors.len() > before {
            // Statement checks assume well-formed expressions.
            return;
        }
        for (i, arg) in func.arguments.iter().enumerate() {
            if let Some(d) = &arg.default {
                if !self.is_shader {
                    self.error(
                        arg.span,
                        format!("argument `{}` of a non-shader function has a default", arg.name),
                    );
                }
                let saved = self.emitted.clone();
                self.check_block(d, Ctx::Plain);
                self.emitted = saved;
            }
            if let Some(lit) = &arg.default_value
                && !literal_fits(self.module, lit, arg.ty)
            {
                self.error(
                    arg.span,
                    format!("default value of argument {i} does not fit its type {}", arg.ty),
                );
            }
        }
        self.check_block(&func.body, Ctx::Plain);
    }

    /// Operand `op` of expression `h` (value or pointer as `want_pointer`).
    fn operand(&mut self, h: Handle<Expression>, op: Handle<Expression>, want_pointer: bool) -> bool {
        if op >= h {
            self.expr_err(h, format!("operand %{} is not earlier", op.index()));
            return false;
        }
        let p = is_pointer_expr(self.func, op);
        if p != want_pointer {
            let what = if want_pointer { "a pointer" } else { "a value" };
            self.expr_err(h, format!("operand %{} must be {what}", op.index()));
            return false;
        }
        true
    }

    fn check_expression(&mut self, h: Handle<Expression>, e: &Expression) {
        let ty = self.ty(h);
        let module = self.module;
        match e {
            Expression::Literal(lit) => {
                if !literal_fits(module, lit, ty) {
                    self.expr_err(h, format!("literal {lit:?} does not fit type {ty}"));
                }
            }
            Expression::Local(l) => match (l.index() < self.func.locals.len()).then(|| &self.func.locals[*l])
            {
                Some(local) if local.ty == ty => {}
                Some(local) => {
                    let lt = local.ty;
                    self.expr_err(h, format!("local has type {lt}, expression says {ty}"))
                }
                None => self.expr_err(h, "local variable handle out of range"),
            },
            Expression::Argument(i) => match self.func.arguments.get(*i as usize) {
                Some(a) if a.ty == ty => {}
                Some(a) => {
                    let at = a.ty;
                    self.expr_err(h, format!("argument has type {at}, expression says {ty}"))
                }
                None => self.expr_err(h, format!("argument index {i} out of range")),
            },
            Expression::Global(g) => {
                if g.ty() != ty {
                    self.expr_err(
                        h,
                        format!("global `{}` has type {}, expression says {ty}", g.name(), g.ty()),
                    );
                }
            }
            Expression::Access { base, index } => {
                let p = *base < h && is_pointer_expr(self.func, *base);
                if self.operand(h, *base, p) && self.operand(h, *index, false) {
                    if self.ty(*index) != Type::INT {
                        self.expr_err(h, "dynamic index must be an int");
                    }
                    let bt = self.ty(*base);
                    let ok = (bt.is_array() && ty == bt.element()) || (bt.is_triple() && ty == Type::FLOAT);
                    if !ok {
                        self.expr_err(h, format!("cannot index a {bt} dynamically giving {ty}"));
                    }
                }
            }
            Expression::AccessIndex { base, index } => {
                let p = *base < h && is_pointer_expr(self.func, *base);
                if self.operand(h, *base, p) {
                    match element_type(module, self.ty(*base), Some(*index)) {
                        Some(t) if t == ty => {}
                        _ => {
                            let bt = self.ty(*base);
                            self.expr_err(h, format!("index {index} of a {bt} is not a {ty}"))
                        }
                    }
                }
            }
            Expression::AccessMatrix { base, row, col } => {
                let p = *base < h && is_pointer_expr(self.func, *base);
                if self.operand(h, *base, p) && self.operand(h, *row, false) && self.operand(h, *col, false) {
                    if self.ty(*base) != Type::MATRIX || ty != Type::FLOAT {
                        self.expr_err(h, "matrix access needs a matrix and gives a float");
                    }
                    if self.ty(*row) != Type::INT || self.ty(*col) != Type::INT {
                        self.expr_err(h, "matrix indices must be ints");
                    }
                }
            }
            Expression::Load { pointer } => {
                if self.operand(h, *pointer, true) && self.ty(*pointer) != ty {
                    let pt = self.ty(*pointer);
                    self.expr_err(h, format!("load of a {pt} pointer typed {ty}"));
                }
            }
            Expression::Unary { op, operand } => {
                if self.operand(h, *operand, false) {
                    let ot = self.ty(*operand);
                    let ok = match op {
                        UnaryOp::Negate => ot == ty && !ot.is_array() && ot.base.is_numeric(),
                        UnaryOp::Not => ty == Type::INT && (ot == Type::INT || ot == Type::FLOAT),
                        UnaryOp::BitNot => ty == Type::INT && ot == Type::INT,
                    };
                    if !ok {
                        self.expr_err(h, format!("{op:?} of a {ot} cannot give a {ty}"));
                    }
                }
            }
            Expression::Binary { op, left, right } => {
                if self.operand(h, *left, false) && self.operand(h, *right, false) {
                    self.check_binary(h, *op, self.ty(*left), self.ty(*right), ty);
                }
            }
            Expression::Select { condition, accept, reject } => {
                if self.operand(h, *condition, false)
                    && self.operand(h, *accept, false)
                    && self.operand(h, *reject, false)
                {
                    if self.ty(*condition) != Type::INT {
                        self.expr_err(h, "select condition must be an int");
                    }
                    if !same_kind(self.ty(*accept), ty) || !same_kind(self.ty(*reject), ty) {
                        self.expr_err(h, "select branches must have the select's type");
                    }
                }
            }
            Expression::Convert { operand, to } => {
                if self.operand(h, *operand, false) {
                    if *to != ty {
                        self.expr_err(h, format!("conversion to {to} typed {ty}"));
                    }
                    let from = self.ty(*operand);
                    let scalar = |t: Type| t == Type::INT || t == Type::FLOAT;
                    let ok = (scalar(from) && (scalar(*to) || to.is_triple() || *to == Type::MATRIX))
                        || (from.is_triple() && to.is_triple())
                        || (from == *to);
                    if !ok {
                        self.expr_err(h, format!("no conversion from {from} to {to}"));
                    }
                }
            }
            Expression::Compose { components } => {
                if components.iter().all(|c| self.operand(h, *c, false)) {
                    let types: Vec<Type> = components.iter().map(|c| self.ty(*c)).collect();
                    let ok = if let Some(n) = ty.array {
                        types.len() == n as usize && types.iter().all(|t| *t == ty.element())
                    } else {
                        match ty.base {
                            b if b.is_triple() => types.len() == 3 && types.iter().all(|t| *t == Type::FLOAT),
                            BaseType::Matrix => types.len() == 16 && types.iter().all(|t| *t == Type::FLOAT),
                            BaseType::Struct(id) => match module.structs.get(id.0 as usize) {
                                Some(def) => {
                                    def.fields.len() == types.len()
                                        && def.fields.iter().zip(&types).all(|(f, t)| f.ty == *t)
                                }
                                None => false,
                            },
                            _ => false,
                        }
                    };
                    if !ok {
                        self.expr_err(h, format!("cannot compose a {ty} from {} parts", types.len()));
                    }
                }
            }
            Expression::Builtin { func, args } => {
                if args.iter().all(|a| self.operand(h, *a, false)) {
                    let types: Vec<(Type, bool)> = args.iter().map(|a| (self.ty(*a), false)).collect();
                    if let Err(msg) = check_signature(*func, &types, Some(ty), false) {
                        self.expr_err(h, msg);
                    }
                }
            }
            Expression::CallResult => {}
            Expression::Closure { kind, args } => {
                if ty != Type::CLOSURE {
                    self.expr_err(h, "a closure primitive must have type closure color");
                }
                if args.iter().all(|a| self.operand(h, *a, false)) {
                    use crate::ir::ClosureKind as K;
                    let types: Vec<Type> = args.iter().map(|a| self.ty(*a)).collect();
                    let ok = match kind {
                        K::Emission | K::Absorption | K::Isotropic | K::Rayleigh | K::Transparent => {
                            types.is_empty()
                        }
                        K::HenyeyGreenstein => types == [Type::FLOAT],
                        K::Draine | K::FournierForand => types == [Type::FLOAT, Type::FLOAT],
                        K::MediumVdf => {
                            types.len() == 6
                                && types[0].is_triple()
                                && types[1] == Type::FLOAT
                                && types[2].is_triple()
                                && types[3] == Type::FLOAT
                                && types[4] == Type::FLOAT
                                && types[5] == Type::INT
                        }
                        K::AnisotropicVdf => {
                            types.len() == 3
                                && types[0].is_triple()
                                && types[1].is_triple()
                                && types[2] == Type::FLOAT
                        }
                        K::Diffuse => types.len() == 1 && types[0].is_triple(),
                    };
                    if !ok {
                        self.expr_err(h, format!("wrong arguments for closure `{}`", kind.name()));
                    }
                }
            }
            Expression::ClosureMul { closure, weight } => {
                if self.operand(h, *closure, false) && self.operand(h, *weight, false) {
                    let wt = self.ty(*weight);
                    if self.ty(*closure) != Type::CLOSURE
                        || ty != Type::CLOSURE
                        || !(wt.is_triple() || wt == Type::FLOAT)
                    {
                        self.expr_err(h, "closure multiply needs a closure and a color or float weight");
                    }
                }
            }
            Expression::ClosureAdd { left, right } => {
                if self.operand(h, *left, false)
                    && self.operand(h, *right, false)
                    && (self.ty(*left) != Type::CLOSURE
                        || self.ty(*right) != Type::CLOSURE
                        || ty != Type::CLOSURE)
                {
                    self.expr_err(h, "closure add needs two closures");
                }
            }
        }
    }

    fn check_binary(&mut self, h: Handle<Expression>, op: BinaryOp, l: Type, r: Type, ty: Type) {
        use BinaryOp::*;
        if l.is_array() || r.is_array() {
            self.expr_err(h, format!("{op:?} on arrays"));
            return;
        }
        let ok = match op {
            Add | Sub => same_kind(l, r) && same_kind(l, ty) && l.base.is_numeric(),
            Mul | Div => {
                (same_kind(l, r) && same_kind(l, ty) && l.base.is_numeric())
                    || (l == Type::MATRIX && r == Type::FLOAT && ty == Type::MATRIX)
                    || (l == Type::FLOAT && r == Type::MATRIX && ty == Type::MATRIX)
            }
            Mod => {
                same_kind(l, r) && same_kind(l, ty) && (l == Type::INT || l == Type::FLOAT || l.is_triple())
            }
            Eq | Ne => same_kind(l, r) && ty == Type::INT && (l.base.is_numeric() || l == Type::STRING),
            Lt | Le | Gt | Ge => l == r && ty == Type::INT && (l == Type::INT || l == Type::FLOAT),
            LogicalAnd | LogicalOr => {
                ty == Type::INT
                    && (l == Type::INT || l == Type::FLOAT)
                    && (r == Type::INT || r == Type::FLOAT)
            }
            BitAnd | BitOr | BitXor | Shl | Shr => l == Type::INT && r == Type::INT && ty == Type::INT,
        };
        if !ok {
            self.expr_err(h, format!("{op:?} of {l} and {r} cannot give {ty}"));
        }
    }

    /// A use of `h`'s value (or of pointer `h`) at the current point.
    fn use_expr(&mut self, span: Span, h: Handle<Expression>, want_pointer: bool) {
        if h.index() >= self.func.expressions.len() {
            self.error(span, format!("expression handle %{} out of range", h.index()));
            return;
        }
        let p = is_pointer_expr(self.func, h);
        if p != want_pointer {
            let what = if want_pointer { "a pointer" } else { "a value" };
            self.error(span, format!("expression %{} must be {what} here", h.index()));
            return;
        }
        self.check_available(span, h);
    }

    /// The value of `h` (and of the dynamic indices of a pointer chain) is
    /// available here.
    fn check_available(&mut self, span: Span, h: Handle<Expression>) {
        let func = self.func;
        match &func.expressions[h] {
            Expression::Literal(_)
            | Expression::Local(_)
            | Expression::Argument(_)
            | Expression::Global(_) => {}
            Expression::Access { base, index } if is_pointer_expr(func, h) => {
                self.check_available(span, *base);
                self.check_available(span, *index);
            }
            Expression::AccessIndex { base, .. } if is_pointer_expr(func, h) => {
                self.check_available(span, *base)
            }
            Expression::AccessMatrix { base, row, col } if is_pointer_expr(func, h) => {
                self.check_available(span, *base);
                self.check_available(span, *row);
                self.check_available(span, *col);
            }
            Expression::CallResult => {
                if !self.emitted[h.index()] {
                    self.error(span, format!("call result %{} used before its call", h.index()));
                }
            }
            _ => {
                if !self.emitted[h.index()] {
                    self.error(
                        span,
                        format!("expression %{} used before it is emitted (or out of its scope)", h.index()),
                    );
                }
            }
        }
    }

    fn claim_result(&mut self, span: Span, r: Handle<Expression>, expected: Type) {
        let func = self.func;
        if r.index() >= func.expressions.len() || !matches!(func.expressions[r], Expression::CallResult) {
            self.error(span, format!("call result %{} is not a CallResult expression", r.index()));
            return;
        }
        if self.call_result_owned[r.index()] {
            self.error(span, format!("call result %{} belongs to two calls", r.index()));
        }
        self.call_result_owned[r.index()] = true;
        if self.ty(r) != expected {
            self.error(
                span,
                format!("call result %{} is typed {}, the callee returns {expected}", r.index(), self.ty(r)),
            );
        }
        self.emitted[r.index()] = true;
    }

    fn check_block(&mut self, block: &Block, ctx: Ctx) {
        if block.stmts.len() != block.spans.len() {
            self.error(self.func.span, "a block has a different number of statements and spans");
        }
        for (stmt, span) in block.iter() {
            self.check_stmt(stmt, span, ctx);
        }
    }

    fn scoped(&mut self, block: &Block, ctx: Ctx) {
        let saved = self.emitted.clone();
        self.check_block(block, ctx);
        // Keep call results claimed, but values emitted inside are out of
        // scope afterwards.
        self.emitted = saved;
    }

    fn check_stmt(&mut self, stmt: &Statement, span: Span, ctx: Ctx) {
        let func = self.func;
        match stmt {
            Statement::Emit(range) => {
                if range.end as usize > func.expressions.len() || range.start > range.end {
                    self.error(span, format!("emit range {range:?} out of bounds"));
                    return;
                }
                for h in range.iter() {
                    let e = &func.expressions[h];
                    if e.needs_no_emit() || is_pointer_expr(func, h) {
                        self.error(span, format!("emit covers %{}, which needs no evaluation", h.index()));
                        continue;
                    }
                    for op in e.operands() {
                        if op < h {
                            self.check_available(span, op);
                        }
                    }
                    self.emitted[h.index()] = true;
                }
            }
            Statement::Block(b) => self.scoped(b, ctx),
            Statement::If { condition, accept, reject } => {
                self.use_expr(span, *condition, false);
                if condition.index() < func.expressions.len() && self.ty(*condition) != Type::INT {
                    self.error(span, "if condition must be an int");
                }
                self.scoped(accept, ctx);
                self.scoped(reject, ctx);
            }
            Statement::Loop { body, continuing, break_if } => {
                let saved = self.emitted.clone();
                self.check_block(body, Ctx::LoopBody);
                self.check_block(continuing, Ctx::Continuing);
                if let Some(c) = break_if {
                    self.use_expr(span, *c, false);
                    if c.index() < func.expressions.len() && self.ty(*c) != Type::INT {
                        self.error(span, "break_if condition must be an int");
                    }
                }
                self.emitted = saved;
            }
            Statement::Break | Statement::Continue => {
                if ctx != Ctx::LoopBody {
                    let what = if matches!(stmt, Statement::Break) { "break" } else { "continue" };
                    self.error(span, format!("`{what}` outside of a loop body"));
                }
            }
            Statement::Return { value } => match value {
                Some(v) => {
                    self.use_expr(span, *v, false);
                    if v.index() < func.expressions.len() && !same_kind(self.ty(*v), func.result) {
                        self.error(
                            span,
                            format!("returns a {}, the function returns {}", self.ty(*v), func.result),
                        );
                    }
                }
                None => {
                    if func.result != Type::VOID {
                        self.error(
                            span,
                            format!("return without a value in a function returning {}", func.result),
                        );
                    }
                }
            },
            Statement::Store { pointer, value } => {
                self.use_expr(span, *pointer, true);
                self.use_expr(span, *value, false);
                if pointer.index() < func.expressions.len() && value.index() < func.expressions.len() {
                    if let Some(Expression::Global(g)) = pointer_root(func, *pointer)
                        && !g.is_writable()
                    {
                        self.error(span, format!("store to read-only global `{}`", g.name()));
                    }
                    let (pt, vt) = (self.ty(*pointer), self.ty(*value));
                    if !same_kind(pt, vt) || (pt.is_array() != vt.is_array()) {
                        self.error(span, format!("store of a {vt} into a {pt}"));
                    }
                }
            }
            Statement::Call { function, arguments, result } => {
                if function.index() >= self.module.functions.len() {
                    self.error(span, "call of a function handle out of range");
                    return;
                }
                let callee = &self.module.functions[*function];
                if matches!(callee.kind, crate::ir::FunctionKind::Shader(_)) {
                    self.error(span, format!("call of shader `{}`", callee.name));
                }
                if callee.arguments.len() != arguments.len() {
                    self.error(
                        span,
                        format!(
                            "`{}` takes {} arguments, given {}",
                            callee.name,
                            callee.arguments.len(),
                            arguments.len()
                        ),
                    );
                    return;
                }
                for (a, p) in arguments.iter().zip(&callee.arguments) {
                    self.use_expr(span, *a, p.is_output);
                    if a.index() < func.expressions.len() && !same_kind(self.ty(*a), p.ty) {
                        self.error(
                            span,
                            format!("argument `{}` is a {}, given a {}", p.name, p.ty, self.ty(*a)),
                        );
                    }
                }
                match (result, callee.result == Type::VOID) {
                    (Some(r), false) => self.claim_result(span, *r, callee.result),
                    (Some(_), true) => {
                        self.error(span, format!("call of void `{}` has a result", callee.name))
                    }
                    (None, _) => {}
                }
            }
            Statement::CallBuiltin { func: b, arguments, result } => {
                for a in arguments {
                    if a.index() >= func.expressions.len() {
                        self.error(span, "builtin argument out of range");
                        continue;
                    }
                    let p = is_pointer_expr(func, *a);
                    self.use_expr(span, *a, p);
                }
                let types: Vec<(Type, bool)> = arguments
                    .iter()
                    .filter(|a| a.index() < func.expressions.len())
                    .map(|a| (self.ty(*a), is_pointer_expr(func, *a)))
                    .collect();
                let result_ty = result.filter(|r| r.index() < func.expressions.len()).map(|r| self.ty(r));
                if types.len() == arguments.len()
                    && let Err(msg) = check_signature(*b, &types, result_ty, true)
                {
                    self.error(span, msg);
                }
                if let Some(r) = result {
                    let t = self.ty(*r);
                    self.claim_result(span, *r, t);
                }
            }
        }
    }
}
