//! Statements: declarations, control flow, `return`.
//!
//! Loops lower as `ir.rs` documents: `while (c) s` and `for (i; c; st) s`
//! to `Loop { body: [emit c; if c {} else break; s], continuing: [st] }`,
//! and `do s while (c)` to `Loop { body: [s], continuing: [emit c],
//! break_if: !c }`. A `for` init declares into a scope around the loop.
//! Locals declared without an initializer are zero (the interpreter and
//! JIT zero-initialize locals), which OSL leaves undefined.

use super::func::{Ctx, Lower};
use crate::ast::{self, Stmt, StmtKind};
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Expression};
use crate::span::Span;
use crate::types::{BaseType, Type};

impl Lower<'_, '_> {
    pub fn stmt(&mut self, s: &Stmt) {
        let span = s.span;
        match &s.kind {
            StmtKind::Decl(d) => self.decl(d),
            StmtKind::Expr(e) => {
                let _ = self.expr(e);
            }
            StmtKind::If { cond, then_branch, else_branch } => {
                let c = self.rvalue(cond, None).and_then(|c| self.truth(c, cond.span));
                let accept = self.scoped_block(then_branch);
                let reject = match else_branch {
                    Some(e) => self.scoped_block(e),
                    None => ir::Block::new(),
                };
                if let Some(c) = c {
                    self.push(ir::Statement::If { condition: c.h, accept, reject }, span);
                }
            }
            StmtKind::While { cond, body } => self.loop_(None, Some(cond), None, body, span),
            StmtKind::For { init, cond, step, body } => {
                self.push_scope();
                self.loop_(init.as_deref(), cond.as_ref(), step.as_ref(), body, span);
                self.pop_scope();
            }
            StmtKind::DoWhile { body, cond } => {
                self.loop_depth += 1;
                let body_b = self.scoped_block(body);
                self.loop_depth -= 1;
                self.begin_block();
                let c = self.rvalue(cond, None).and_then(|c| self.truth(c, cond.span));
                let not_c = c.map(|c| {
                    self.value(Expression::Unary { op: ir::UnaryOp::Not, operand: c.h }, Type::INT, cond.span)
                });
                let continuing = self.end_block();
                if let Some(nc) = not_c {
                    self.push(ir::Statement::Loop { body: body_b, continuing, break_if: Some(nc.h) }, span);
                }
            }
            StmtKind::Break | StmtKind::Continue => {
                let brk = matches!(s.kind, StmtKind::Break);
                if self.loop_depth == 0 {
                    let w = if brk { "break" } else { "continue" };
                    self.error(
                        Diagnostic::error(format!("`{w}` outside of a loop"), span)
                            .with_label_text(format!("cannot `{w}` here")),
                    );
                    return;
                }
                self.push(if brk { ir::Statement::Break } else { ir::Statement::Continue }, span);
            }
            StmtKind::Return(v) => self.return_(v.as_ref(), span),
            StmtKind::Block(b) => {
                self.push_scope();
                self.begin_block();
                for st in &b.stmts {
                    self.stmt(st);
                }
                let blk = self.end_block();
                self.pop_scope();
                self.push(ir::Statement::Block(blk), span);
            }
            StmtKind::Function(f) => self.nested_function(f),
            StmtKind::Empty => {}
        }
    }

    /// A statement as a block with its own scope.
    fn scoped_block(&mut self, s: &Stmt) -> ir::Block {
        self.push_scope();
        self.begin_block();
        match &s.kind {
            StmtKind::Block(b) => {
                for st in &b.stmts {
                    self.stmt(st);
                }
            }
            _ => self.stmt(s),
        }
        let b = self.end_block();
        self.pop_scope();
        b
    }

    fn loop_(
        &mut self,
        init: Option<&Stmt>,
        cond: Option<&ast::Expr>,
        step: Option<&ast::Expr>,
        body: &Stmt,
        span: Span,
    ) {
        if let Some(i) = init {
            self.stmt(i);
        }
        self.begin_block();
        let mut ok = true;
        if let Some(c) = cond {
            match self.rvalue(c, None).and_then(|v| self.truth(v, c.span)) {
                Some(v) => {
                    let mut brk = ir::Block::new();
                    brk.push(ir::Statement::Break, c.span);
                    self.push(
                        ir::Statement::If { condition: v.h, accept: ir::Block::new(), reject: brk },
                        c.span,
                    );
                }
                None => ok = false,
            }
        }
        self.loop_depth += 1;
        let b = self.scoped_block(body);
        self.loop_depth -= 1;
        self.splice(b);
        let body_b = self.end_block();
        self.begin_block();
        if let Some(st) = step {
            let _ = self.expr(st);
        }
        let continuing = self.end_block();
        if ok {
            self.push(ir::Statement::Loop { body: body_b, continuing, break_if: None }, span);
        }
    }

    fn return_(&mut self, v: Option<&ast::Expr>, span: Span) {
        self.returns += 1;
        match (self.ctx, v) {
            (Ctx::Shader, Some(e)) => {
                self.error(
                    Diagnostic::error("a shader cannot return a value", e.span)
                        .with_label_text("returned value")
                        .with_help("write results to `output` parameters or `Ci`; `return;` ends the shader"),
                );
            }
            (Ctx::Shader, None) => self.push(ir::Statement::Return { value: None }, span),
            (Ctx::User, v) => {
                let ret = self.f.result;
                match v {
                    None if ret != Type::VOID => {
                        let r = self.tname(ret);
                        self.error(
                            Diagnostic::error(
                                format!("`return` without a value in a function returning `{r}`"),
                                span,
                            )
                            .with_label_text("missing return value"),
                        );
                    }
                    None => self.push(ir::Statement::Return { value: None }, span),
                    Some(e) if ret == Type::VOID => {
                        self.error(
                            Diagnostic::error("a `void` function cannot return a value", e.span)
                                .with_label_text("returned value"),
                        );
                    }
                    Some(e) => {
                        if let Some(val) = self.coerce_expr(e, ret, "returned value") {
                            self.push(ir::Statement::Return { value: Some(val.h) }, span);
                        }
                    }
                }
            }
        }
    }

    fn decl(&mut self, d: &ast::VarDecl) {
        let Some(base) = self.ck.base_type(&d.ty) else { return };
        if base == BaseType::Void {
            self.error(Diagnostic::error("a variable cannot have type `void`", d.ty.span));
            return;
        }
        for v in &d.vars {
            let ty = match &v.array {
                None => Type::scalar(base),
                Some(ast::ArraySuffix::Unsized(sp)) => match &v.init {
                    Some(ast::Expr { kind: ast::ExprKind::InitList(items), .. })
                        if !items.is_empty() && items.len() as u64 <= super::MAX_ARRAY_LEN as u64 =>
                    {
                        Type::array_of(base, items.len() as u32)
                    }
                    _ => {
                        self.error(
                            Diagnostic::error(format!("array `{}` needs a length", v.name.name), *sp)
                                .with_help("give the length (`float a[4]`) or a `{...}` initializer"),
                        );
                        continue;
                    }
                },
                Some(sfx) => match self.ck.array_len(sfx) {
                    Ok(Some(n)) => Type::array_of(base, n),
                    _ => continue,
                },
            };
            let init =
                v.init.as_ref().and_then(|e| self.coerce_expr(e, ty, "initializer").map(|x| (x, e.span)));
            let p = self.declare_local(&v.name, ty);
            if let Some((x, sp)) = init {
                self.push(ir::Statement::Store { pointer: p.h, value: x.h }, sp.to(v.span));
            }
        }
    }
}
