//! Builtin calls the checker answers or lowers itself rather than through
//! the overload table alone: renderer queries (`backfacing()`,
//! `raytype(name)`, ...), `isconnected(param)` and the closure primitives
//! (`emission()`, `henyey_greenstein(g)`, ...). Methods of the per-function
//! lowering ([`Lower`]); [`call`](super::call) dispatches to them.

use super::func::{Binding, Lower, Val};
use crate::ast::{Expr, ExprKind};
use crate::builtins::{self, Purity};
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Expression, Literal};
use crate::span::Span;
use crate::types::{BaseType, Type};

impl Lower<'_, '_> {
    /// A renderer query (`backfacing()`, `raytype("camera")`, ...): the
    /// arguments are checked and evaluated, the call is its answer.
    pub(super) fn renderer_query(
        &mut self,
        q: &builtins::RendererQuery,
        args: &[Expr],
        span: Span,
    ) -> Option<Val> {
        let sig = format!("{} {}({})", q.ret, q.name, q.params.join(", "));
        if args.len() != q.params.len() {
            let n = args.len();
            let s = if q.params.len() == 1 { "" } else { "s" };
            self.error(
                Diagnostic::error(
                    format!(
                        "`{}` takes {} argument{s} but {n} {} given",
                        q.name,
                        q.params.len(),
                        if n == 1 { "was" } else { "were" }
                    ),
                    span,
                )
                .with_label_text("wrong number of arguments")
                .with_note(format!("signature: {sig}")),
            );
            return None;
        }
        let mut ok = true;
        let mut vals = Vec::new();
        for (a, p) in args.iter().zip(q.params) {
            let t = BaseType::from_name(p).map(Type::scalar).unwrap_or(Type::FLOAT);
            let v = self.coerce_expr(a, t, "argument");
            ok &= v.is_some();
            vals.extend(v);
        }
        if !ok {
            return None;
        }
        if q.name == "raytype" || q.why.starts_with("as `raytype") {
            return self.ray_type_test(q, args, &vals, span);
        }
        Some(if q.ret == "int" {
            self.literal(Literal::Int(q.value as i32), Type::INT, span)
        } else {
            self.literal(Literal::Float(q.value), Type::FLOAT, span)
        })
    }

    /// `raytype(name)` / `iscameraray()` ...: `(raytype_bits & bit) != 0`,
    /// the bit from the name (a constant name folds to its bit; another
    /// string picks its bit at run time by comparing with each name).
    fn ray_type_test(
        &mut self,
        q: &builtins::RendererQuery,
        args: &[Expr],
        vals: &[Val],
        span: Span,
    ) -> Option<Val> {
        use ir::BinaryOp;
        let bit = if q.name == "raytype" {
            let a = &args[0];
            if let ExprKind::StringLit(name) = &a.kind {
                self.literal(Literal::Int(builtins::ray_type_bit(name)), Type::INT, span)
            } else {
                let s = *vals.first()?;
                let mut acc = self.literal(Literal::Int(0), Type::INT, span);
                for (name, b) in builtins::RAY_TYPES.iter().rev() {
                    let n = self.literal(Literal::String(name.to_string()), Type::STRING, span);
                    let eq = self.value(
                        Expression::Binary { op: BinaryOp::Eq, left: s.h, right: n.h },
                        Type::INT,
                        span,
                    );
                    let bv = self.literal(Literal::Int(*b), Type::INT, span);
                    acc = self.value(
                        Expression::Select { condition: eq.h, accept: bv.h, reject: acc.h },
                        Type::INT,
                        span,
                    );
                }
                acc
            }
        } else {
            let name = q.why.trim_start_matches("as `raytype(\"").split('"').next().unwrap_or("");
            self.literal(Literal::Int(builtins::ray_type_bit(name)), Type::INT, span)
        };
        let g = self.add(Expression::Global(ir::Global::RayType), Type::INT, span, true);
        let bits = self.load(Val { h: g, ty: Type::INT, ptr: true }, span);
        let and = self.value(
            Expression::Binary { op: BinaryOp::BitAnd, left: bits.h, right: bit.h },
            Type::INT,
            span,
        );
        let zero = self.literal(Literal::Int(0), Type::INT, span);
        Some(self.value(Expression::Binary { op: BinaryOp::Ne, left: and.h, right: zero.h }, Type::INT, span))
    }

    pub(super) fn isconnected(&mut self, a: &Expr, span: Span) -> Option<Val> {
        // An input parameter the body writes is a local copy; the question
        // is about the parameter itself.
        if let ExprKind::Ident(n) = &a.kind
            && let Some(&(index, h)) = self.param_copies.get(n)
            && matches!(self.lookup(n), Some(Binding::Local { h: l, .. }) if l == h)
        {
            let ty = self.f.arguments[index as usize].ty;
            let p = self.add(Expression::Argument(index), ty, a.span, true);
            let r = builtins::find_overload("isconnected", &["?"])?;
            return Some(self.emit_builtin(r, vec![p], Type::INT, Purity::Impure, span));
        }
        let is_param = matches!(&a.kind, ExprKind::Ident(n) if matches!(self.lookup(n), Some(Binding::Arg { .. })))
            && self.ctx == super::func::Ctx::Shader;
        if !is_param {
            self.error(
                Diagnostic::error("`isconnected` needs the name of a shader parameter", a.span)
                    .with_label_text("not a shader parameter"),
            );
            return None;
        }
        let v = self.expr(a)?;
        let r = builtins::find_overload("isconnected", &["?"])?;
        // The argument is the parameter's pointer, so the group linker
        // knows which parameter is meant.
        Some(self.emit_builtin(r, vec![v.h], Type::INT, Purity::Impure, span))
    }

    pub(super) fn closure_call(
        &mut self,
        name: &str,
        kind: ir::ClosureKind,
        ps: &[&str],
        args: &[Expr],
        span: Span,
    ) -> Option<Val> {
        if args.len() != ps.len() {
            let n = args.len();
            let s = if ps.len() == 1 { "" } else { "s" };
            self.error(
                Diagnostic::error(
                    format!(
                        "`{name}` takes {} argument{s} but {n} {} given",
                        ps.len(),
                        if n == 1 { "was" } else { "were" }
                    ),
                    span,
                )
                .with_label_text("wrong number of arguments")
                .with_note(format!("signature: closure color {name}({})", ps.join(", "))),
            );
            return None;
        }
        let mut hs = Vec::new();
        let mut ok = true;
        for (a, p) in args.iter().zip(ps) {
            let t = BaseType::from_name(p).map(Type::scalar).unwrap_or(Type::FLOAT);
            match self.coerce_expr(a, t, "argument") {
                Some(v) => hs.push(v.h),
                None => ok = false,
            }
        }
        if !ok {
            return None;
        }
        Some(self.value(Expression::Closure { kind, args: hs }, Type::CLOSURE, span))
    }
}
