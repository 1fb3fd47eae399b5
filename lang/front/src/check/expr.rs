//! Expressions: typing and lowering.
//!
//! `expr_expect` returns a pointer [`Val`] for storage (variables,
//! parameters, globals and access chains on them) and a value otherwise;
//! consumers load as needed. `expected` is the type the context wants
//! (declaration, assignment target, parameter); it only chooses between
//! overloads that differ in their result (`noise`) and types `{...}` lists.
//!
//! Closure rules (OSL): a `closure color` may be multiplied by a `color`,
//! `float` or `int` (either side), added to another closure, assigned to
//! closure storage (`Ci`, locals, outputs) or returned from a closure
//! function, and chosen by `?:`. The literal `0` is the empty closure.
//! Everything else with a closure operand is an error.

use super::conv;
use super::func::{Binding, Lower, Val};
use crate::ast::{self, Expr, ExprKind};
use crate::diagnostics::{Diagnostic, edit_distance};
use crate::ir::{self, BinaryOp as IB, Expression, Literal};
use crate::span::Span;
use crate::types::{BaseType, Type};

pub fn op_str(op: ast::BinaryOp) -> &'static str {
    use ast::BinaryOp as B;
    match op {
        B::Add => "+",
        B::Sub => "-",
        B::Mul => "*",
        B::Div => "/",
        B::Mod => "%",
        B::Eq => "==",
        B::Ne => "!=",
        B::Lt => "<",
        B::Le => "<=",
        B::Gt => ">",
        B::Ge => ">=",
        B::And => "&&",
        B::Or => "||",
        B::BitAnd => "&",
        B::BitOr => "|",
        B::BitXor => "^",
        B::Shl => "<<",
        B::Shr => ">>",
    }
}

fn ir_op(op: ast::BinaryOp) -> IB {
    use ast::BinaryOp as B;
    match op {
        B::Add => IB::Add,
        B::Sub => IB::Sub,
        B::Mul => IB::Mul,
        B::Div => IB::Div,
        B::Mod => IB::Mod,
        B::Eq => IB::Eq,
        B::Ne => IB::Ne,
        B::Lt => IB::Lt,
        B::Le => IB::Le,
        B::Gt => IB::Gt,
        B::Ge => IB::Ge,
        B::And => IB::LogicalAnd,
        B::Or => IB::LogicalOr,
        B::BitAnd => IB::BitAnd,
        B::BitOr => IB::BitOr,
        B::BitXor => IB::BitXor,
        B::Shl => IB::Shl,
        B::Shr => IB::Shr,
    }
}

impl Lower<'_, '_> {
    pub fn expr(&mut self, e: &Expr) -> Option<Val> {
        self.expr_expect(e, None)
    }

    /// The value of `e` (loaded).
    pub fn rvalue(&mut self, e: &Expr, expected: Option<Type>) -> Option<Val> {
        let v = self.expr_expect(e, expected)?;
        Some(self.load(v, e.span))
    }

    /// `e` converted to `to` for storage in a slot described by `what`
    /// (the literal `0` becomes the empty closure for closure slots).
    pub fn coerce_expr(&mut self, e: &Expr, to: Type, what: &str) -> Option<Val> {
        if to == Type::CLOSURE && matches!(e.kind, ExprKind::IntLit(0)) {
            return Some(self.literal(Literal::NullClosure, Type::CLOSURE, e.span));
        }
        let v = self.rvalue(e, Some(to))?;
        if v.ty.base == BaseType::Closure && to.base != BaseType::Closure {
            let t = self.tname(to);
            self.error(
                Diagnostic::error(format!("a closure cannot be used as a `{t}`"), e.span)
                    .with_label_text("this is a `closure color`")
                    .with_help("closures can only be scaled, added, and assigned to closure variables, `Ci` or closure outputs"),
            );
            return None;
        }
        if to.base == BaseType::Closure && v.ty.base != BaseType::Closure {
            let t = self.tname(v.ty);
            self.error(
                Diagnostic::error(format!("a `{t}` cannot be used as a closure"), e.span)
                    .with_label_text(format!("a `{t}`, expected `closure color`"))
                    .with_help(
                        "build closures from closure functions such as `emission()`, or use `0` for none",
                    ),
            );
            return None;
        }
        self.coerce(v, to, e.span, what)
    }

    /// The type `e` would have, for names and constants (used to size
    /// unsized array parameters from a default that is not a `{...}` list).
    pub fn expr_probe_type(&mut self, e: &Expr) -> Option<Type> {
        if let ExprKind::Ident(n) = &e.kind {
            return match self.lookup(n)? {
                Binding::Local { ty, .. } | Binding::Arg { ty, .. } => Some(ty),
            };
        }
        super::consts::eval_typed(e).map(|(_, t)| t)
    }

    pub fn expr_expect(&mut self, e: &Expr, expected: Option<Type>) -> Option<Val> {
        let span = e.span;
        match &e.kind {
            ExprKind::IntLit(i) => Some(self.literal(Literal::Int(*i), Type::INT, span)),
            ExprKind::FloatLit(f) => Some(self.literal(Literal::Float(*f), Type::FLOAT, span)),
            ExprKind::StringLit(s) => Some(self.literal(Literal::String(s.clone()), Type::STRING, span)),
            ExprKind::Ident(n) => self.ident(n, span),
            ExprKind::Unary { op, operand } => self.unary(*op, operand, span),
            ExprKind::Binary { op, lhs, rhs } => match op {
                ast::BinaryOp::And | ast::BinaryOp::Or => self.logical(*op, lhs, rhs, span),
                _ => {
                    let a = self.rvalue(lhs, None)?;
                    let b = self.rvalue(rhs, None);
                    let b = b?;
                    self.binary(*op, a, b, lhs.span, rhs.span, span)
                }
            },
            ExprKind::Assign { op, target, value } => self.assign(*op, target, value, span),
            ExprKind::IncDec { prefix, increment, target } => self.incdec(*prefix, *increment, target, span),
            ExprKind::Ternary { cond, then_expr, else_expr } => {
                self.ternary(cond, then_expr, else_expr, expected, span)
            }
            ExprKind::Call { callee, args } => self.call(callee, args, expected, span),
            ExprKind::TypeCtor { ty, args } => self.type_ctor(ty, args, span),
            ExprKind::Cast { ty, operand } => self.cast(ty, operand, span),
            ExprKind::Index { base, index } => self.index(base, index, span),
            ExprKind::Field { base, field } => self.field(base, field, span),
            ExprKind::InitList(items) => self.init_list(items, expected, span),
            ExprKind::Comma(items) => {
                let mut last = None;
                for it in items {
                    last = Some(self.rvalue(it, None)?);
                }
                last
            }
        }
    }

    fn ident(&mut self, n: &str, span: Span) -> Option<Val> {
        match self.lookup(n) {
            Some(Binding::Local { h, ty, .. }) => {
                let p = self.add(Expression::Local(h), ty, span, true);
                Some(Val { h: p, ty, ptr: true })
            }
            Some(Binding::Arg { index, ty, .. }) => {
                let p = self.add(Expression::Argument(index), ty, span, true);
                Some(Val { h: p, ty, ptr: true })
            }
            None => {
                if let Some(g) = ir::Global::from_name(n) {
                    let ty = g.ty();
                    let p = self.add(Expression::Global(g), ty, span, true);
                    return Some(Val { h: p, ty, ptr: true });
                }
                if let Some(help) = crate::builtins::unsupported(n) {
                    self.error(
                        Diagnostic::error(format!("`{n}` is not supported in Nimbus volume shaders"), span)
                            .with_label_text("unsupported OSL feature")
                            .with_help(help),
                    );
                    return None;
                }
                let is_fn = crate::builtins::lookup(n).is_some() || self.ck.funcs.contains_key(n);
                let mut d = Diagnostic::error(format!("cannot find `{n}` in this scope"), span)
                    .with_label_text(if is_fn { "a function, not a variable" } else { "not declared" });
                if is_fn {
                    d = d.with_help(format!("call it: `{n}(...)`"));
                } else if self.ck.enclosing_vars.iter().any(|v| v == n) {
                    d = d.with_help(format!(
                        "`{n}` belongs to the body around this function; a function sees only its parameters and globals, so pass `{n}` as a parameter"
                    ));
                } else if let Some(close) = self.similar_name(n) {
                    d = d.with_help(format!("a name that exists: `{close}`"));
                }
                self.error(d);
                None
            }
        }
    }

    /// The visible variable, parameter or global closest to `n` (edit
    /// distance at most 2, ties to the innermost and then alphabetical).
    fn similar_name(&self, n: &str) -> Option<String> {
        let mut names: Vec<&str> = Vec::new();
        for s in self.scopes.iter().rev() {
            let mut k: Vec<&str> = s.keys().map(|k| k.as_str()).collect();
            k.sort();
            names.extend(k);
        }
        names.extend(ir::Global::ALL.iter().map(|g| g.name()));
        let limit = if n.chars().count() <= 3 { 1 } else { 2 };
        let mut best: Option<(usize, &str)> = None;
        for c in names {
            let d = edit_distance(n, c);
            if d <= limit && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, c));
            }
        }
        best.map(|(_, c)| c.to_string())
    }

    /// A pointer to writable storage.
    pub fn lvalue(&mut self, e: &Expr, what: &str) -> Option<Val> {
        if let Some(msg) = self.read_only(e) {
            self.error(msg);
            return None;
        }
        let v = self.expr(e)?;
        if !v.ptr {
            self.error(
                Diagnostic::error(format!("{what} must be a variable, array element or component"), e.span)
                    .with_label_text("not assignable"),
            );
            return None;
        }
        Some(v)
    }

    /// Why the root of an lvalue chain is read-only, if it is.
    fn read_only(&mut self, e: &Expr) -> Option<Diagnostic> {
        let mut root = e;
        while let ExprKind::Index { base, .. } | ExprKind::Field { base, .. } = &root.kind {
            root = base;
        }
        let ExprKind::Ident(n) = &root.kind else { return None };
        match self.lookup(n) {
            Some(Binding::Arg { writable: false, span, .. }) => Some(
                Diagnostic::error(format!("cannot write to input parameter `{n}`"), root.span)
                    .with_label_text("not an `output` parameter")
                    .with_secondary(span, "declared here")
                    .with_help("declare it `output` to write it, or copy it to a local variable first"),
            ),
            Some(_) => None,
            None => match ir::Global::from_name(n) {
                Some(g) if !g.is_writable() => Some(
                    Diagnostic::error(format!("cannot assign to read-only global `{n}`"), root.span)
                        .with_label_text("read-only")
                        .with_help("only `Ci` may be written; copy the global to a local variable"),
                ),
                _ => None,
            },
        }
    }

    fn unary(&mut self, op: ast::UnaryOp, operand: &Expr, span: Span) -> Option<Val> {
        let v = self.rvalue(operand, None)?;
        let bad = |lw: &mut Self, what: &str| {
            let t = lw.tname(v.ty);
            let mut d = Diagnostic::error(format!("cannot apply unary `{what}` to `{t}`"), span)
                .with_label_text(format!("operand is `{t}`"));
            if v.ty.base == BaseType::Closure {
                d = d.with_help("closures can only be scaled by a color or float, and added to closures");
            }
            lw.error(d);
            None
        };
        if v.ty.is_array() {
            return bad(self, "-");
        }
        if is_struct(v.ty) {
            let (word, sym) = match op {
                ast::UnaryOp::Neg => ("neg", "-"),
                ast::UnaryOp::Not => ("not", "!"),
                ast::UnaryOp::BitNot => ("compl", "~"),
                ast::UnaryOp::Plus => return bad(self, "+"),
            };
            return self.operator_call(&[word], sym, vec![v], &[operand.span], span);
        }
        match op {
            ast::UnaryOp::Plus if v.ty.base.is_numeric() => Some(v),
            ast::UnaryOp::Neg if v.ty.base.is_numeric() => {
                if let Expression::Literal(l) = &self.f.expressions[v.h] {
                    let folded = match l {
                        Literal::Int(i) => Some(Literal::Int(i.wrapping_neg())),
                        Literal::Float(f) => Some(Literal::Float(-f)),
                        Literal::Triple(t) => Some(Literal::Triple([-t[0], -t[1], -t[2]])),
                        _ => None,
                    };
                    if let Some(l) = folded {
                        return Some(self.literal(l, v.ty, span));
                    }
                }
                Some(self.value(Expression::Unary { op: ir::UnaryOp::Negate, operand: v.h }, v.ty, span))
            }
            ast::UnaryOp::Not => {
                if v.ty.base == BaseType::Closure {
                    return bad(self, "!");
                }
                let t = self.truth(v, operand.span)?;
                Some(self.value(Expression::Unary { op: ir::UnaryOp::Not, operand: t.h }, Type::INT, span))
            }
            ast::UnaryOp::BitNot if v.ty == Type::INT => {
                Some(self.value(Expression::Unary { op: ir::UnaryOp::BitNot, operand: v.h }, Type::INT, span))
            }
            ast::UnaryOp::Plus => bad(self, "+"),
            ast::UnaryOp::Neg => bad(self, "-"),
            ast::UnaryOp::BitNot => bad(self, "~"),
        }
    }

    /// A binary operator on two values (also used by compound assignment).
    pub fn binary(
        &mut self,
        op: ast::BinaryOp,
        a: Val,
        b: Val,
        sa: Span,
        sb: Span,
        span: Span,
    ) -> Option<Val> {
        use ast::BinaryOp as B;
        let (ta, tb) = (a.ty, b.ty);
        if is_struct(ta) || is_struct(tb) {
            return self.struct_binary(op, a, b, sa, sb, span);
        }
        let a_cl = ta == Type::CLOSURE;
        let b_cl = tb == Type::CLOSURE;
        let weight_ok = |t: Type| t == Type::FLOAT || t == Type::INT || t == Type::COLOR;
        if a_cl || b_cl {
            match op {
                B::Mul if a_cl && weight_ok(tb) => {
                    let w = self.convert(b, Type::COLOR, sb);
                    return Some(self.value(
                        Expression::ClosureMul { closure: a.h, weight: w.h },
                        Type::CLOSURE,
                        span,
                    ));
                }
                B::Mul if b_cl && weight_ok(ta) => {
                    let w = self.convert(a, Type::COLOR, sa);
                    return Some(self.value(
                        Expression::ClosureMul { closure: b.h, weight: w.h },
                        Type::CLOSURE,
                        span,
                    ));
                }
                B::Add if a_cl && b_cl => {
                    return Some(self.value(
                        Expression::ClosureAdd { left: a.h, right: b.h },
                        Type::CLOSURE,
                        span,
                    ));
                }
                _ => {
                    let (sa_t, sb_t) = (self.tname(ta), self.tname(tb));
                    let other = if a_cl { sb } else { sa };
                    self.error(
                        Diagnostic::error(
                            format!("cannot apply `{}` to `{sa_t}` and `{sb_t}`", op_str(op)),
                            span,
                        )
                        .with_label_text("closure misuse")
                        .with_secondary(other, format!("`{}`", if a_cl { &sb_t } else { &sa_t }))
                        .with_help("closures can only be multiplied by a color or float, and added to other closures"),
                    );
                    return None;
                }
            }
        }
        let mismatch = |lw: &mut Self| {
            let (x, y) = (lw.tname(ta), lw.tname(tb));
            lw.error(
                Diagnostic::error(format!("cannot apply `{}` to `{x}` and `{y}`", op_str(op)), span)
                    .with_secondary(sa, format!("`{x}`"))
                    .with_secondary(sb, format!("`{y}`")),
            );
            None
        };
        match op {
            B::BitAnd | B::BitOr | B::BitXor | B::Shl | B::Shr => {
                if ta != Type::INT || tb != Type::INT {
                    return mismatch(self);
                }
                Some(self.value(Expression::Binary { op: ir_op(op), left: a.h, right: b.h }, Type::INT, span))
            }
            B::Eq | B::Ne => {
                let t = if ta == tb { Some(ta) } else { conv::arith_common(ta, tb) };
                let Some(t) =
                    t.filter(|t| !t.is_array() && !matches!(t.base, BaseType::Struct(_) | BaseType::Void))
                else {
                    return mismatch(self);
                };
                let a = self.convert(a, t, sa);
                let b = self.convert(b, t, sb);
                Some(self.value(Expression::Binary { op: ir_op(op), left: a.h, right: b.h }, Type::INT, span))
            }
            B::Lt | B::Le | B::Gt | B::Ge => {
                let Some(t) = conv::arith_common(ta, tb).filter(|t| *t == Type::INT || *t == Type::FLOAT)
                else {
                    return mismatch(self);
                };
                let a = self.convert(a, t, sa);
                let b = self.convert(b, t, sb);
                Some(self.value(Expression::Binary { op: ir_op(op), left: a.h, right: b.h }, Type::INT, span))
            }
            B::Add | B::Sub | B::Mul | B::Div | B::Mod => {
                let Some(t) = conv::arith_common(ta, tb) else { return mismatch(self) };
                // OSL: `%` is int only (`fmod`/`mod` are the float forms).
                if op == B::Mod && t != Type::INT {
                    let (x, y) = (self.tname(ta), self.tname(tb));
                    self.error(
                        Diagnostic::error(format!("cannot apply `%` to `{x}` and `{y}`"), span)
                            .with_label_text("`%` needs two ints")
                            .with_help("use `fmod(a, b)` (C's remainder) or `mod(a, b)` (a - b*floor(a/b)) for floats"),
                    );
                    return None;
                }
                let a = self.convert(a, t, sa);
                let b = self.convert(b, t, sb);
                Some(self.value(Expression::Binary { op: ir_op(op), left: a.h, right: b.h }, t, span))
            }
            B::And | B::Or => {
                let x = self.truth(a, sa)?;
                let y = self.truth(b, sb)?;
                Some(self.value(Expression::Binary { op: ir_op(op), left: x.h, right: y.h }, Type::INT, span))
            }
        }
    }

    /// A binary operator with a struct operand: OSL's operator overloading
    /// (`a + b` calls the user function `__operator__add__` whose
    /// parameters match the operands). `&&` and `||` have no overload.
    fn struct_binary(
        &mut self,
        op: ast::BinaryOp,
        a: Val,
        b: Val,
        sa: Span,
        sb: Span,
        span: Span,
    ) -> Option<Val> {
        use ast::BinaryOp as B;
        // OSL's names (its spec's table); `and`/`or` are also accepted for
        // `&` and `|`.
        let words: &[&str] = match op {
            B::Add => &["add"],
            B::Sub => &["sub"],
            B::Mul => &["mul"],
            B::Div => &["div"],
            B::Mod => &["mod"],
            B::Eq => &["eq"],
            B::Ne => &["ne"],
            B::Lt => &["lt"],
            B::Le => &["le"],
            B::Gt => &["gt"],
            B::Ge => &["ge"],
            B::BitAnd => &["bitand", "and"],
            B::BitOr => &["bitor", "or"],
            B::BitXor => &["xor"],
            B::Shl => &["shl"],
            B::Shr => &["shr"],
            B::And | B::Or => &[],
        };
        if words.is_empty() {
            let (x, y) = (self.tname(a.ty), self.tname(b.ty));
            self.error(
                Diagnostic::error(format!("cannot apply `{}` to `{x}` and `{y}`", op_str(op)), span)
                    .with_secondary(sa, format!("`{x}`"))
                    .with_secondary(sb, format!("`{y}`"))
                    .with_help("`&&` and `||` cannot be overloaded; compare the fields"),
            );
            return None;
        }
        self.operator_call(words, op_str(op), vec![a, b], &[sa, sb], span)
    }

    /// Calls the user operator function `__operator__<word>__` (the first
    /// of `words` that has an overload matching `vals`), or reports what
    /// to define.
    fn operator_call(
        &mut self,
        words: &[&str],
        sym: &str,
        vals: Vec<Val>,
        spans: &[Span],
        span: Span,
    ) -> Option<Val> {
        let vals: Vec<Val> = vals.into_iter().zip(spans).map(|(v, s)| self.load(v, *s)).collect();
        for w in words {
            let name = format!("__operator__{w}__");
            if let Some(uf) = self.resolve_user_values(&name, &vals, span) {
                return self.user_call_values(&uf?, vals, spans, span);
            }
        }
        let ts: Vec<String> = vals.iter().map(|v| self.tname(v.ty)).collect();
        let what = if ts.len() == 1 {
            format!("cannot apply unary `{sym}` to `{}`", ts[0])
        } else {
            format!("cannot apply `{sym}` to `{}` and `{}`", ts[0], ts[1])
        };
        let names: Vec<String> =
            ts.iter().enumerate().map(|(i, t)| format!("{t} {}", ["a", "b"][i.min(1)])).collect();
        let ret = if ts.len() == 1 {
            ts[0].clone()
        } else {
            ts.iter().find(|t| self.ck.structs.contains_key(*t)).cloned().unwrap_or_else(|| ts[0].clone())
        };
        let mut d = Diagnostic::error(what, span).with_label_text("no operator function for these operands");
        let name = format!("__operator__{}__", words[0]);
        for o in self.ck.funcs.get(&name).cloned().unwrap_or_default() {
            d = d.with_note(format!("candidate: {}", o.signature(&self.ck.module)));
        }
        self.error(d.with_help(format!(
            "OSL calls a user function for an operator on a struct; define `{ret} {name}({})`",
            names.join(", ")
        )));
        None
    }

    /// `&&` and `||` short-circuit (OSL, like C): when the right side has
    /// statements (calls, assignments) it runs under an `If`.
    fn logical(&mut self, op: ast::BinaryOp, lhs: &Expr, rhs: &Expr, span: Span) -> Option<Val> {
        let a = self.rvalue(lhs, None)?;
        let a = self.truth(a, lhs.span)?;
        self.begin_block();
        let b = self.rvalue(rhs, None).and_then(|b| self.truth(b, rhs.span));
        let mut block = self.end_block();
        let b = b?;
        if block.stmts.iter().all(|s| matches!(s, ir::Statement::Emit(_))) {
            self.splice(block);
            return Some(self.value(
                Expression::Binary { op: ir_op(op), left: a.h, right: b.h },
                Type::INT,
                span,
            ));
        }
        // tmp = a; if (a) { rhs; tmp = (b != 0) } for &&, the mirror for ||.
        let tmp = self.temp("logical", Type::INT, span);
        let a_norm = self.normalize_bool(a, span);
        self.push(ir::Statement::Store { pointer: tmp.h, value: a_norm.h }, span);
        self.blocks.push(block);
        let b_norm = self.normalize_bool(b, span);
        self.push(ir::Statement::Store { pointer: tmp.h, value: b_norm.h }, span);
        block = self.end_block();
        let (accept, reject) =
            if op == ast::BinaryOp::And { (block, ir::Block::new()) } else { (ir::Block::new(), block) };
        self.push(ir::Statement::If { condition: a.h, accept, reject }, span);
        Some(self.load(tmp, span))
    }

    /// `x != 0` as 0/1.
    fn normalize_bool(&mut self, v: Val, span: Span) -> Val {
        let zero = self.literal(Literal::Int(0), Type::INT, span);
        self.value(Expression::Binary { op: IB::Ne, left: v.h, right: zero.h }, Type::INT, span)
    }

    fn ternary(
        &mut self,
        cond: &Expr,
        a: &Expr,
        b: &Expr,
        expected: Option<Type>,
        span: Span,
    ) -> Option<Val> {
        let c = self.rvalue(cond, None)?;
        let c = self.truth(c, cond.span)?;
        self.begin_block();
        let va = self.rvalue(a, expected);
        let block_a = self.end_block();
        self.begin_block();
        let vb = self.rvalue(b, expected);
        let block_b = self.end_block();
        let (va, vb) = (va?, vb?);
        let t = if va.ty == vb.ty {
            Some(va.ty)
        } else if (va.ty == Type::CLOSURE && matches!(b.kind, ExprKind::IntLit(0)))
            || (vb.ty == Type::CLOSURE && matches!(a.kind, ExprKind::IntLit(0)))
        {
            Some(Type::CLOSURE)
        } else {
            conv::arith_common(va.ty, vb.ty)
        };
        let Some(t) = t.filter(|t| *t != Type::VOID) else {
            let (x, y) = (self.tname(va.ty), self.tname(vb.ty));
            self.error(
                Diagnostic::error(
                    format!("the branches of `?:` have incompatible types `{x}` and `{y}`"),
                    span,
                )
                .with_secondary(a.span, format!("`{x}`"))
                .with_secondary(b.span, format!("`{y}`")),
            );
            return None;
        };
        let fix = |lw: &mut Self, block: ir::Block, v: Val, e: &Expr| -> (ir::Block, Val) {
            lw.blocks.push(block);
            let v = if t == Type::CLOSURE && v.ty != Type::CLOSURE {
                lw.literal(Literal::NullClosure, Type::CLOSURE, e.span)
            } else {
                lw.convert(v, t, e.span)
            };
            (lw.end_block(), v)
        };
        let (block_a, va) = fix(self, block_a, va, a);
        let (block_b, vb) = fix(self, block_b, vb, b);
        let pure = |bl: &ir::Block| bl.stmts.iter().all(|s| matches!(s, ir::Statement::Emit(_)));
        if pure(&block_a) && pure(&block_b) {
            self.splice(block_a);
            self.splice(block_b);
            return Some(self.value(
                Expression::Select { condition: c.h, accept: va.h, reject: vb.h },
                t,
                span,
            ));
        }
        let tmp = self.temp("select", t, span);
        self.blocks.push(block_a);
        self.push(ir::Statement::Store { pointer: tmp.h, value: va.h }, a.span);
        let accept = self.end_block();
        self.blocks.push(block_b);
        self.push(ir::Statement::Store { pointer: tmp.h, value: vb.h }, b.span);
        let reject = self.end_block();
        self.push(ir::Statement::If { condition: c.h, accept, reject }, span);
        Some(self.load(tmp, span))
    }

    fn assign(&mut self, op: Option<ast::BinaryOp>, target: &Expr, value: &Expr, span: Span) -> Option<Val> {
        let ptr = self.lvalue(target, "the left side of an assignment");
        let ptr = match ptr {
            Some(p) => p,
            None => {
                // Still check the right side for more errors.
                let _ = self.rvalue(value, None);
                return None;
            }
        };
        let v = match op {
            None => self.coerce_expr(value, ptr.ty, "assigned value")?,
            Some(op) => {
                let cur = self.load(ptr, target.span);
                let rhs = self.rvalue(value, None)?;
                let r = self.binary(op, cur, rhs, target.span, value.span, span)?;
                if r.ty.base == BaseType::Closure && ptr.ty.base != BaseType::Closure {
                    return None;
                }
                self.coerce(r, ptr.ty, span, "result")?
            }
        };
        self.push(ir::Statement::Store { pointer: ptr.h, value: v.h }, span);
        Some(v)
    }

    fn incdec(&mut self, prefix: bool, increment: bool, target: &Expr, span: Span) -> Option<Val> {
        let ptr = self.lvalue(target, "the operand of `++`/`--`")?;
        if ptr.ty != Type::INT && ptr.ty != Type::FLOAT {
            let t = self.tname(ptr.ty);
            self.error(
                Diagnostic::error(format!("`++` and `--` need an int or float, found `{t}`"), target.span)
                    .with_label_text(format!("`{t}`")),
            );
            return None;
        }
        let old = self.load(ptr, target.span);
        let one = if ptr.ty == Type::INT {
            self.literal(Literal::Int(1), Type::INT, span)
        } else {
            self.literal(Literal::Float(1.0), Type::FLOAT, span)
        };
        let op = if increment { IB::Add } else { IB::Sub };
        let new = self.value(Expression::Binary { op, left: old.h, right: one.h }, ptr.ty, span);
        self.push(ir::Statement::Store { pointer: ptr.h, value: new.h }, span);
        Some(if prefix { new } else { old })
    }

    fn cast(&mut self, ty: &ast::TypeSpec, operand: &Expr, span: Span) -> Option<Val> {
        let base = self.ck.base_type(ty)?;
        let to = Type::scalar(base);
        let v = self.rvalue(operand, Some(to))?;
        self.explicit_convert(v, to, operand.span, span)
    }

    /// Casts and one-argument constructors: the implicit conversions plus
    /// float -> int (truncation toward zero).
    pub fn explicit_convert(&mut self, v: Val, to: Type, arg_span: Span, span: Span) -> Option<Val> {
        if v.ty == to {
            return Some(v);
        }
        let ok = conv::rank(v.ty, to).is_some()
            || (to == Type::INT && v.ty == Type::FLOAT)
            || (to.is_triple() && v.ty.is_triple());
        if !ok || to.base == BaseType::Closure || v.ty.base == BaseType::Closure {
            let (f, t) = (self.tname(v.ty), self.tname(to));
            self.error(
                Diagnostic::error(format!("cannot convert `{f}` to `{t}`"), span)
                    .with_secondary(arg_span, format!("`{f}`")),
            );
            return None;
        }
        Some(self.convert(v, to, span))
    }

    fn index(&mut self, base: &Expr, index: &Expr, span: Span) -> Option<Val> {
        if let ExprKind::Index { base: inner, index: row } = &base.kind {
            let m = self.expr(inner)?;
            if m.ty == Type::MATRIX {
                let r = self.index_value(row)?;
                let c = self.index_value(index)?;
                let e = Expression::AccessMatrix { base: m.h, row: r.h, col: c.h };
                let h = self.add(e, Type::FLOAT, span, m.ptr);
                return Some(Val { h, ty: Type::FLOAT, ptr: m.ptr });
            }
            let mid = self.index_on(m, row, base.span)?;
            return self.index_on(mid, index, span);
        }
        let b = self.expr(base)?;
        self.index_on(b, index, span)
    }

    fn index_value(&mut self, index: &Expr) -> Option<Val> {
        let i = self.rvalue(index, Some(Type::INT))?;
        if i.ty != Type::INT {
            let t = self.tname(i.ty);
            self.error(
                Diagnostic::error(format!("an index must be an `int`, found `{t}`"), index.span)
                    .with_label_text(format!("`{t}`")),
            );
            return None;
        }
        Some(i)
    }

    fn index_on(&mut self, b: Val, index: &Expr, span: Span) -> Option<Val> {
        let (elem, len) = if let Some(n) = b.ty.array {
            (b.ty.element(), n)
        } else if b.ty.is_triple() {
            (Type::FLOAT, 3)
        } else if b.ty == Type::MATRIX {
            self.error(
                Diagnostic::error("a matrix is indexed with two subscripts", span)
                    .with_help("write `m[row][col]`"),
            );
            return None;
        } else {
            let t = self.tname(b.ty);
            self.error(
                Diagnostic::error(format!("cannot index a value of type `{t}`"), span)
                    .with_label_text("not an array, triple or matrix"),
            );
            return None;
        };
        let i = self.index_value(index)?;
        if let Expression::Literal(Literal::Int(k)) = self.f.expressions[i.h] {
            if k >= 0 && k as u32 >= len && b.ptr && self.is_unsized_param(b.h) {
                // An unsized array parameter has its default's length
                // here, but an instance value or connection may be longer:
                // the index is judged by the value's length, at run time
                // (clamped and counted if out of range, like any index).
                let h = self.add(Expression::Access { base: b.h, index: i.h }, elem, span, true);
                return Some(Val { h, ty: elem, ptr: true });
            }
            if k < 0 || k as u32 >= len {
                let t = self.tname(b.ty);
                self.error(
                    Diagnostic::error(format!("index {k} is out of range for `{t}`"), index.span)
                        .with_label_text(format!("valid indices are 0 to {}", len - 1)),
                );
                return None;
            }
            let h = self.add(Expression::AccessIndex { base: b.h, index: k as u32 }, elem, span, b.ptr);
            return Some(Val { h, ty: elem, ptr: b.ptr });
        }
        let h = self.add(Expression::Access { base: b.h, index: i.h }, elem, span, b.ptr);
        Some(Val { h, ty: elem, ptr: b.ptr })
    }

    /// Whether pointer `h` is a shader's unsized array parameter itself
    /// (or the local copy of one the body writes).
    fn is_unsized_param(&self, h: ir::Handle<Expression>) -> bool {
        if self.ctx != super::func::Ctx::Shader {
            return false;
        }
        let index = match self.f.expressions[h] {
            Expression::Argument(i) => Some(i),
            Expression::Local(l) => self.param_copies.values().find(|(_, c)| *c == l).map(|(i, _)| *i),
            _ => None,
        };
        index.is_some_and(|i| self.f.arguments.get(i as usize).is_some_and(|a| a.unsized_array))
    }

    fn field(&mut self, base: &Expr, field: &ast::Ident, span: Span) -> Option<Val> {
        let b = self.expr(base)?;
        let name = field.name.as_str();
        if b.ty.is_triple() {
            let idx = match name {
                "x" | "r" => Some(0),
                "y" | "g" => Some(1),
                "z" | "b" => Some(2),
                _ => None,
            };
            let Some(idx) = idx else {
                let t = self.tname(b.ty);
                self.error(
                    Diagnostic::error(format!("`{name}` is not a component of `{t}`"), field.span)
                        .with_label_text("unknown component")
                        .with_help(
                            "the components of a triple are `.x .y .z` (or `.r .g .b`), or `[0]` to `[2]`",
                        ),
                );
                return None;
            };
            let h = self.add(Expression::AccessIndex { base: b.h, index: idx }, Type::FLOAT, span, b.ptr);
            return Some(Val { h, ty: Type::FLOAT, ptr: b.ptr });
        }
        if let (BaseType::Struct(id), None) = (b.ty.base, b.ty.array) {
            let def = self.ck.module.struct_def(id);
            if let Some(i) = def.fields.iter().position(|f| f.name == name) {
                let ty = def.fields[i].ty;
                let h = self.add(Expression::AccessIndex { base: b.h, index: i as u32 }, ty, span, b.ptr);
                return Some(Val { h, ty, ptr: b.ptr });
            }
            let sname = def.name.clone();
            let names: Vec<String> = def.fields.iter().map(|f| format!("`{}`", f.name)).collect();
            let def_span = def.span;
            self.error(
                Diagnostic::error(format!("struct `{sname}` has no field `{name}`"), field.span)
                    .with_label_text("unknown field")
                    .with_secondary(def_span, "struct defined here")
                    .with_help(format!("its fields are {}", names.join(", "))),
            );
            return None;
        }
        let t = self.tname(b.ty);
        self.error(
            Diagnostic::error(format!("a value of type `{t}` has no field `{name}`"), field.span)
                .with_secondary(base.span, format!("`{t}`")),
        );
        None
    }

    fn init_list(&mut self, items: &[Expr], expected: Option<Type>, span: Span) -> Option<Val> {
        let Some(t) = expected else {
            self.error(
                Diagnostic::error("a `{...}` list needs a declared array or struct type", span)
                    .with_help("use it to initialize an array or struct variable or parameter"),
            );
            return None;
        };
        let slots: Vec<Type> = if let Some(n) = t.array {
            vec![t.element(); n as usize]
        } else if let BaseType::Struct(id) = t.base {
            self.ck.module.struct_def(id).fields.iter().map(|f| f.ty).collect()
        } else {
            let tn = self.tname(t);
            self.error(
                Diagnostic::error(format!("a `{{...}}` list cannot initialize a `{tn}`"), span)
                    .with_help("use a constructor, e.g. `color(1, 0.5, 0)`"),
            );
            return None;
        };
        if slots.len() != items.len() {
            let tn = self.tname(t);
            self.error(Diagnostic::error(
                format!("`{tn}` needs {} initializers, found {}", slots.len(), items.len()),
                span,
            ));
            return None;
        }
        let mut parts = Vec::new();
        let mut ok = true;
        for (it, st) in items.iter().zip(slots) {
            match self.coerce_expr(it, st, "element") {
                Some(v) => parts.push(v.h),
                None => ok = false,
            }
        }
        if !ok {
            return None;
        }
        Some(self.value(Expression::Compose { components: parts }, t, span))
    }
}

/// A struct value (not an array of structs): operators on it are user
/// operator functions.
fn is_struct(t: Type) -> bool {
    matches!(t.base, BaseType::Struct(_)) && !t.is_array()
}
