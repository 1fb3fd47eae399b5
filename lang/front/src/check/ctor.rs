//! Constructors: struct values (`Medium(1, c)`), type constructors
//! (`color(r, g, b)`, `point("object", x, y, z)`, with a space name lowered
//! to `transform`/`transformc`) and matrices (`matrix(...)`,
//! `matrix(from, to)` through `getmatrix`). Methods of the per-function
//! lowering ([`Lower`]).

use super::func::{Lower, Val};
use crate::ast::{self, Expr, ExprKind};
use crate::builtins::{self, Purity};
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Expression, Literal};
use crate::span::Span;
use crate::types::{BaseType, Type};

impl Lower<'_, '_> {
    pub(super) fn struct_ctor(
        &mut self,
        id: crate::types::StructId,
        args: &[Expr],
        span: Span,
    ) -> Option<Val> {
        let def = self.ck.module.struct_def(id);
        let fields: Vec<Type> = def.fields.iter().map(|f| f.ty).collect();
        let sname = def.name.clone();
        if fields.len() != args.len() {
            self.error(
                Diagnostic::error(
                    format!(
                        "struct `{sname}` has {} fields but {} values were given",
                        fields.len(),
                        args.len()
                    ),
                    span,
                )
                .with_label_text("wrong number of fields"),
            );
            return None;
        }
        let mut hs = Vec::new();
        let mut ok = true;
        for (a, t) in args.iter().zip(fields) {
            match self.coerce_expr(a, t, "field value") {
                Some(v) => hs.push(v.h),
                None => ok = false,
            }
        }
        if !ok {
            return None;
        }
        let ty = Type::scalar(BaseType::Struct(id));
        Some(self.value(Expression::Compose { components: hs }, ty, span))
    }

    /// `float(x)`, `int(x)`, `color(...)`, `point("space", ...)`,
    /// `matrix(...)`.
    pub fn type_ctor(&mut self, ts: &ast::TypeSpec, args: &[Expr], span: Span) -> Option<Val> {
        let base = self.ck.base_type(ts)?;
        let to = Type::scalar(base);
        let bad_arity = |lw: &mut Self, forms: &str| {
            lw.error(
                Diagnostic::error(
                    format!("no `{}` constructor takes {} arguments", base.name(), args.len()),
                    span,
                )
                .with_label_text("wrong number of arguments")
                .with_note(format!("forms: {forms}")),
            );
            None
        };
        match base {
            BaseType::Int | BaseType::Float => {
                if args.len() != 1 {
                    return bad_arity(self, &format!("{0}(x)", base.name()));
                }
                let v = self.rvalue(&args[0], Some(to))?;
                self.explicit_convert(v, to, args[0].span, span)
            }
            b if b.is_triple() => {
                let forms =
                    format!("{0}(x), {0}(x, y, z), {0}(\"space\", x), {0}(\"space\", x, y, z)", b.name());
                let spaced = matches!(args.first().map(|a| &a.kind), Some(ExprKind::StringLit(_)))
                    || (args.len() == 2 || args.len() == 4);
                let (space, rest) = if spaced && !args.is_empty() {
                    let s = self.rvalue(&args[0], Some(Type::STRING))?;
                    if s.ty != Type::STRING {
                        let t = self.tname(s.ty);
                        self.error(Diagnostic::error(
                            format!("the space name must be a `string`, found `{t}`"),
                            args[0].span,
                        ));
                        return None;
                    }
                    (Some(s), &args[1..])
                } else {
                    (None, args)
                };
                let v = match rest.len() {
                    1 => {
                        let v = self.rvalue(&rest[0], Some(to))?;
                        self.explicit_convert(v, to, rest[0].span, span)?
                    }
                    3 => {
                        let mut hs = Vec::new();
                        for a in rest {
                            hs.push(self.coerce_expr(a, Type::FLOAT, "component")?.h);
                        }
                        self.value(Expression::Compose { components: hs }, to, span)
                    }
                    _ => return bad_arity(self, &forms),
                };
                let Some(space) = space else { return Some(v) };
                if b == BaseType::Color {
                    // color("hsv", ...) converts from that color space to rgb.
                    let rgb = self.literal(Literal::String("rgb".into()), Type::STRING, span);
                    let r = builtins::find_overload("transformc", &["string", "string", "color"])?;
                    return Some(self.emit_builtin(r, vec![space.h, rgb.h, v.h], to, Purity::Pure, span));
                }
                // point("world", ...) is the point given in "world", in "common".
                let common = self.literal(Literal::String("common".into()), Type::STRING, span);
                let r = builtins::find_overload("transform", &["string", "string", b.name()])?;
                Some(self.emit_builtin(r, vec![space.h, common.h, v.h], to, Purity::Impure, span))
            }
            BaseType::Matrix => self.matrix_ctor(args, span),
            _ => {
                let t = self.tname(to);
                self.error(Diagnostic::error(format!("`{t}` has no constructor"), ts.span));
                None
            }
        }
    }

    fn getmatrix(&mut self, from: Val, to: Val, span: Span) -> Option<Val> {
        let m = self.temp("getmatrix", Type::MATRIX, span);
        let r = builtins::find_overload("getmatrix", &["string", "string", "out matrix"])?;
        self.emit_builtin(r, vec![from.h, to.h, m.h], Type::INT, Purity::Impure, span);
        Some(self.load(m, span))
    }

    fn matrix_ctor(&mut self, args: &[Expr], span: Span) -> Option<Val> {
        let forms = "matrix(x), matrix(m00, ..., m33), matrix(\"from\", \"to\"), matrix(\"space\", x), matrix(\"space\", m00, ..., m33)";
        let first_is_string = match args.first() {
            Some(a) => {
                let v = self.expr_probe_type(a);
                v == Some(Type::STRING) || matches!(a.kind, ExprKind::StringLit(_))
            }
            None => false,
        };
        let (space, rest) = if first_is_string {
            (Some(self.rvalue(&args[0], Some(Type::STRING))?), &args[1..])
        } else {
            (None, args)
        };
        if let (Some(from), [to_e]) = (space, rest) {
            let to = self.rvalue(to_e, None)?;
            if to.ty == Type::STRING {
                return self.getmatrix(from, to, span);
            }
            let m = self.explicit_convert(to, Type::MATRIX, to_e.span, span)?;
            return self.in_space(m, from, span);
        }
        let m = match rest.len() {
            1 => {
                let v = self.rvalue(&rest[0], Some(Type::MATRIX))?;
                self.explicit_convert(v, Type::MATRIX, rest[0].span, span)?
            }
            16 => {
                let mut hs = Vec::new();
                for a in rest {
                    hs.push(self.coerce_expr(a, Type::FLOAT, "element")?.h);
                }
                self.value(Expression::Compose { components: hs }, Type::MATRIX, span)
            }
            _ => {
                self.error(
                    Diagnostic::error(
                        format!("no `matrix` constructor takes {} arguments", args.len()),
                        span,
                    )
                    .with_label_text("wrong number of arguments")
                    .with_note(format!("forms: {forms}")),
                );
                return None;
            }
        };
        match space {
            Some(s) => self.in_space(m, s, span),
            None => Some(m),
        }
    }

    /// A matrix given in a named space, expressed in "common":
    /// `m * getmatrix(space, "common")` (row-vector convention).
    fn in_space(&mut self, m: Val, space: Val, span: Span) -> Option<Val> {
        let common = self.literal(Literal::String("common".into()), Type::STRING, span);
        let to_common = self.getmatrix(space, common, span)?;
        Some(self.value(
            Expression::Binary { op: ir::BinaryOp::Mul, left: m.h, right: to_common.h },
            Type::MATRIX,
            span,
        ))
    }
}
