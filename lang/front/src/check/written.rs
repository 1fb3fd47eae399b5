//! Which names a body may write: the roots of assignment and `++`/`--`
//! targets, and of arguments passed to an `output` parameter of any
//! overload of the callee (user function or builtin). Used to give the
//! shader's written input parameters a local copy (OSL lets a shader
//! assign to its inputs). Over-approximating is harmless (a copy of a
//! value that is never changed); nested function bodies are skipped, as
//! they cannot see the shader's parameters.

use std::collections::HashSet;

use super::Checker;
use crate::ast::{Expr, ExprKind, Stmt, StmtKind};
use crate::builtins::{self, TABLE};

pub fn names_in_block(ck: &Checker<'_>, stmts: &[Stmt], out: &mut HashSet<String>) {
    for s in stmts {
        stmt(ck, s, out);
    }
}

fn stmt(ck: &Checker<'_>, s: &Stmt, out: &mut HashSet<String>) {
    match &s.kind {
        StmtKind::Decl(d) => {
            for v in &d.vars {
                if let Some(e) = &v.init {
                    expr(ck, e, out);
                }
            }
        }
        StmtKind::Expr(e) => expr(ck, e, out),
        StmtKind::If { cond, then_branch, else_branch } => {
            expr(ck, cond, out);
            stmt(ck, then_branch, out);
            if let Some(e) = else_branch {
                stmt(ck, e, out);
            }
        }
        StmtKind::While { cond, body } | StmtKind::DoWhile { body, cond } => {
            expr(ck, cond, out);
            stmt(ck, body, out);
        }
        StmtKind::For { init, cond, step, body } => {
            if let Some(i) = init {
                stmt(ck, i, out);
            }
            for e in cond.iter().chain(step) {
                expr(ck, e, out);
            }
            stmt(ck, body, out);
        }
        StmtKind::Return(Some(e)) => expr(ck, e, out),
        StmtKind::Block(b) => names_in_block(ck, &b.stmts, out),
        StmtKind::Return(None)
        | StmtKind::Break
        | StmtKind::Continue
        | StmtKind::Function(_)
        | StmtKind::Empty => {}
    }
}

/// The variable at the root of an access chain (`a`, `a[i].x`).
fn root(e: &Expr) -> Option<&str> {
    let mut r = e;
    while let ExprKind::Index { base, .. } | ExprKind::Field { base, .. } = &r.kind {
        r = base;
    }
    match &r.kind {
        ExprKind::Ident(n) => Some(n),
        _ => None,
    }
}

/// Whether argument `i` of a call to `name` may be an output.
fn output_slot(ck: &Checker<'_>, name: &str, i: usize) -> bool {
    let user =
        ck.funcs.get(name).is_some_and(|os| os.iter().any(|o| o.params.get(i).is_some_and(|p| p.is_output)));
    let builtin = builtins::lookup(name).is_some_and(|b| {
        TABLE[b as usize].overloads.iter().any(|o| o.params.get(i).is_some_and(|p| p.starts_with("out ")))
    });
    user || builtin
}

fn expr(ck: &Checker<'_>, e: &Expr, out: &mut HashSet<String>) {
    let mark = |t: &Expr, out: &mut HashSet<String>| {
        if let Some(n) = root(t) {
            out.insert(n.to_string());
        }
    };
    match &e.kind {
        ExprKind::Assign { target, value, .. } => {
            mark(target, out);
            expr(ck, target, out);
            expr(ck, value, out);
        }
        ExprKind::IncDec { target, .. } => {
            mark(target, out);
            expr(ck, target, out);
        }
        ExprKind::Call { callee, args } => {
            for (i, a) in args.iter().enumerate() {
                if output_slot(ck, &callee.name, i) {
                    mark(a, out);
                }
                expr(ck, a, out);
            }
        }
        ExprKind::Unary { operand, .. } | ExprKind::Cast { operand, .. } => expr(ck, operand, out),
        ExprKind::Binary { lhs, rhs, .. } => {
            expr(ck, lhs, out);
            expr(ck, rhs, out);
        }
        ExprKind::Ternary { cond, then_expr, else_expr } => {
            expr(ck, cond, out);
            expr(ck, then_expr, out);
            expr(ck, else_expr, out);
        }
        ExprKind::TypeCtor { args, .. } | ExprKind::InitList(args) | ExprKind::Comma(args) => {
            for a in args {
                expr(ck, a, out);
            }
        }
        ExprKind::Index { base, index } => {
            expr(ck, base, out);
            expr(ck, index, out);
        }
        ExprKind::Field { base, .. } => expr(ck, base, out),
        ExprKind::IntLit(_) | ExprKind::FloatLit(_) | ExprKind::StringLit(_) | ExprKind::Ident(_) => {}
    }
}
