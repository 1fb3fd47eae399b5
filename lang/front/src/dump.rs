//! IR as text: a readable, stable form for `nimbus check --dump-ir`, for
//! golden tests, and for debugging the optimizer and JIT.
//!
//! The form (in the spirit of naga's and CLIF's dumps):
//! - structs first, then functions in arena order, each `fn @i`;
//! - a function lists its arguments (`a0`, with `output`, type, metadata,
//!   constant default value and default block), its locals (`l0`), the
//!   expressions no `Emit` evaluates (literals, pointers, call results),
//!   then the statement tree;
//! - an `Emit` prints as `emit %i..%j` followed by one line per expression
//!   it evaluates: `%12 = add %10, %11 : float`. Pointer expressions print
//!   their pointee type after `&` (`: &color`).
//!
//! Stability: the text depends only on the module (no addresses, no hash
//! order); floats print in Rust's shortest round-trip form.

use std::fmt::Write;

use crate::builtins::{BuiltinRef, TABLE};
use crate::ir::{
    Argument, BinaryOp, Block, Expression, Function, FunctionKind, Handle, Literal, Metadata, Module,
    Statement, UnaryOp,
};
use crate::types::{BaseType, Type};
use crate::validate::is_pointer_expr;

/// The text form of a module (see the module docs).
pub fn dump_module(module: &Module) -> String {
    let mut d = Dumper { module, out: String::new() };
    d.module();
    d.out
}

struct Dumper<'a> {
    module: &'a Module,
    out: String,
}

fn type_name(module: &Module, ty: Type) -> String {
    let base = match ty.base {
        BaseType::Struct(id) => match module.structs.get(id.0 as usize) {
            Some(def) => format!("struct {}", def.name),
            None => format!("struct #{}", id.0),
        },
        b => b.name().to_string(),
    };
    match ty.array {
        Some(n) => format!("{base}[{n}]"),
        None => base,
    }
}

fn literal_text(lit: &Literal) -> String {
    match lit {
        Literal::Int(i) => i.to_string(),
        Literal::Float(f) => format!("{f:?}"),
        Literal::Triple(t) => format!("({:?}, {:?}, {:?})", t[0], t[1], t[2]),
        Literal::Matrix(m) => {
            let items: Vec<String> = m.iter().map(|x| format!("{x:?}")).collect();
            format!("matrix({})", items.join(", "))
        }
        Literal::String(s) => format!("{s:?}"),
        Literal::Aggregate(items) => {
            let items: Vec<String> = items.iter().map(literal_text).collect();
            format!("{{{}}}", items.join(", "))
        }
        Literal::NullClosure => "null_closure".to_string(),
    }
}

fn builtin_text(b: BuiltinRef) -> String {
    match TABLE.get(b.builtin as usize) {
        Some(entry) => format!("{}#{}", entry.name, b.overload),
        None => format!("#{}.{}", b.builtin, b.overload),
    }
}

fn binary_name(op: BinaryOp) -> &'static str {
    match op {
        BinaryOp::Add => "add",
        BinaryOp::Sub => "sub",
        BinaryOp::Mul => "mul",
        BinaryOp::Div => "div",
        BinaryOp::Mod => "mod",
        BinaryOp::Eq => "eq",
        BinaryOp::Ne => "ne",
        BinaryOp::Lt => "lt",
        BinaryOp::Le => "le",
        BinaryOp::Gt => "gt",
        BinaryOp::Ge => "ge",
        BinaryOp::LogicalAnd => "and",
        BinaryOp::LogicalOr => "or",
        BinaryOp::BitAnd => "bitand",
        BinaryOp::BitOr => "bitor",
        BinaryOp::BitXor => "bitxor",
        BinaryOp::Shl => "shl",
        BinaryOp::Shr => "shr",
    }
}

fn h(x: Handle<Expression>) -> String {
    format!("%{}", x.index())
}

fn list(xs: &[Handle<Expression>]) -> String {
    xs.iter().map(|x| h(*x)).collect::<Vec<_>>().join(", ")
}

fn meta_text(module: &Module, m: &Metadata) -> String {
    format!("{} {} = {}", type_name(module, m.ty), m.name, literal_text(&m.value))
}

impl Dumper<'_> {
    fn line(&mut self, indent: usize, text: &str) {
        for _ in 0..indent {
            self.out.push_str("    ");
        }
        self.out.push_str(text);
        self.out.push('\n');
    }

    fn module(&mut self) {
        let module = self.module;
        for def in &module.structs {
            self.line(0, &format!("struct {} {{", def.name));
            for f in &def.fields {
                self.line(1, &format!("{}: {}", f.name, type_name(module, f.ty)));
            }
            self.line(0, "}");
            self.out.push('\n');
        }
        for (fh, func) in module.functions.iter() {
            self.function(fh.index(), func, module.shader == Some(fh));
            self.out.push('\n');
        }
    }

    fn function(&mut self, index: usize, func: &Function, is_entry: bool) {
        let module = self.module;
        let kind = match func.kind {
            FunctionKind::Shader(k) => format!("{k:?}").to_lowercase(),
            FunctionKind::User => "function".to_string(),
        };
        let entry = if is_entry { " (entry)" } else { "" };
        self.line(
            0,
            &format!("fn @{index} {kind} {}{entry} -> {} {{", func.name, type_name(module, func.result)),
        );
        for m in &func.metadata {
            self.line(1, &format!("meta {}", meta_text(module, m)));
        }
        for (i, arg) in func.arguments.iter().enumerate() {
            self.argument(i, arg, func);
        }
        for (lh, local) in func.locals.iter() {
            self.line(1, &format!("local l{} {}: {}", lh.index(), local.name, type_name(module, local.ty)));
        }
        // Expressions no Emit covers: print them once, up front.
        let mut covered = vec![false; func.expressions.len()];
        mark_emitted(&func.body, &mut covered);
        for arg in &func.arguments {
            if let Some(d) = &arg.default {
                mark_emitted(d, &mut covered);
            }
        }
        let mut header = Vec::new();
        for (eh, _) in func.expressions.iter() {
            if !covered[eh.index()] {
                header.push(eh);
            }
        }
        if !header.is_empty() {
            self.line(1, "exprs {");
            for eh in header {
                let text = self.expr_line(func, eh);
                self.line(2, &text);
            }
            self.line(1, "}");
        }
        self.line(1, "body {");
        self.block(func, &func.body, 2);
        self.line(1, "}");
        self.line(0, "}");
    }

    fn argument(&mut self, i: usize, arg: &Argument, func: &Function) {
        let module = self.module;
        let output = if arg.is_output { "output " } else { "" };
        let unsized_note = if arg.unsized_array { " (unsized)" } else { "" };
        let mut text = format!("arg a{i} {}: {output}{}{unsized_note}", arg.name, type_name(module, arg.ty));
        if let Some(v) = &arg.default_value {
            let _ = write!(text, " = {}", literal_text(v));
        }
        if arg.default.is_some() || !arg.metadata.is_empty() {
            text.push_str(" {");
            self.line(1, &text);
            for m in &arg.metadata {
                self.line(2, &format!("meta {}", meta_text(module, m)));
            }
            if let Some(d) = &arg.default {
                self.line(2, "default {");
                self.block(func, d, 3);
                self.line(2, "}");
            }
            self.line(1, "}");
        } else {
            self.line(1, &text);
        }
    }

    fn expr_line(&self, func: &Function, eh: Handle<Expression>) -> String {
        let module = self.module;
        let e = &func.expressions[eh];
        let body = match e {
            Expression::Literal(lit) => format!("literal {}", literal_text(lit)),
            Expression::Local(l) => format!("local l{}", l.index()),
            Expression::Argument(i) => format!("arg a{i}"),
            Expression::Global(g) => format!("global {}", g.name()),
            Expression::Access { base, index } => format!("access {}[{}]", h(*base), h(*index)),
            Expression::AccessIndex { base, index } => format!("access {}.{index}", h(*base)),
            Expression::AccessMatrix { base, row, col } => {
                format!("access {}[{}][{}]", h(*base), h(*row), h(*col))
            }
            Expression::Load { pointer } => format!("load {}", h(*pointer)),
            Expression::Unary { op, operand } => {
                let name = match op {
                    UnaryOp::Negate => "neg",
                    UnaryOp::Not => "not",
                    UnaryOp::BitNot => "bitnot",
                };
                format!("{name} {}", h(*operand))
            }
            Expression::Binary { op, left, right } => {
                format!("{} {}, {}", binary_name(*op), h(*left), h(*right))
            }
            Expression::Select { condition, accept, reject } => {
                format!("select {}, {}, {}", h(*condition), h(*accept), h(*reject))
            }
            Expression::Convert { operand, to } => {
                format!("convert {} to {}", h(*operand), type_name(module, *to))
            }
            Expression::Compose { components } => format!("compose {}", list(components)),
            Expression::Builtin { func: b, args } => format!("builtin {}({})", builtin_text(*b), list(args)),
            Expression::CallResult => "call_result".to_string(),
            Expression::Closure { kind, args } => format!("closure {}({})", kind.name(), list(args)),
            Expression::ClosureMul { closure, weight } => {
                format!("closure_mul {}, {}", h(*closure), h(*weight))
            }
            Expression::ClosureAdd { left, right } => format!("closure_add {}, {}", h(*left), h(*right)),
        };
        let ty = func.expr_types.get(eh.index()).map(|t| type_name(module, *t)).unwrap_or_else(|| "?".into());
        let amp = if is_pointer_expr(func, eh) { "&" } else { "" };
        format!("{} = {body} : {amp}{ty}", h(eh))
    }

    fn block(&mut self, func: &Function, block: &Block, indent: usize) {
        for stmt in &block.stmts {
            self.statement(func, stmt, indent);
        }
    }

    fn statement(&mut self, func: &Function, stmt: &Statement, indent: usize) {
        match stmt {
            Statement::Emit(range) => {
                if range.is_empty() {
                    self.line(indent, "emit (empty)");
                    return;
                }
                self.line(indent, &format!("emit %{}..%{}", range.start, range.end.saturating_sub(1)));
                for eh in range.iter() {
                    let text = if eh.index() < func.expressions.len() {
                        self.expr_line(func, eh)
                    } else {
                        format!("{} = <out of range>", h(eh))
                    };
                    self.line(indent + 1, &text);
                }
            }
            Statement::Block(b) => {
                self.line(indent, "block {");
                self.block(func, b, indent + 1);
                self.line(indent, "}");
            }
            Statement::If { condition, accept, reject } => {
                self.line(indent, &format!("if {} {{", h(*condition)));
                self.block(func, accept, indent + 1);
                if !reject.is_empty() {
                    self.line(indent, "} else {");
                    self.block(func, reject, indent + 1);
                }
                self.line(indent, "}");
            }
            Statement::Loop { body, continuing, break_if } => {
                self.line(indent, "loop {");
                self.block(func, body, indent + 1);
                if !continuing.is_empty() || break_if.is_some() {
                    self.line(indent, "} continuing {");
                    self.block(func, continuing, indent + 1);
                    if let Some(c) = break_if {
                        self.line(indent + 1, &format!("break_if {}", h(*c)));
                    }
                }
                self.line(indent, "}");
            }
            Statement::Break => self.line(indent, "break"),
            Statement::Continue => self.line(indent, "continue"),
            Statement::Return { value } => match value {
                Some(v) => self.line(indent, &format!("return {}", h(*v))),
                None => self.line(indent, "return"),
            },
            Statement::Store { pointer, value } => {
                self.line(indent, &format!("store {}, {}", h(*pointer), h(*value)))
            }
            Statement::Call { function, arguments, result } => {
                let name = if function.index() < self.module.functions.len() {
                    self.module.functions[*function].name.clone()
                } else {
                    "?".to_string()
                };
                let lhs = result.map(|r| format!("{} = ", h(r))).unwrap_or_default();
                self.line(indent, &format!("{lhs}call @{} {name}({})", function.index(), list(arguments)));
            }
            Statement::CallBuiltin { func: b, arguments, result } => {
                let lhs = result.map(|r| format!("{} = ", h(r))).unwrap_or_default();
                self.line(indent, &format!("{lhs}call_builtin {}({})", builtin_text(*b), list(arguments)));
            }
        }
    }
}

fn mark_emitted(block: &Block, covered: &mut [bool]) {
    for stmt in &block.stmts {
        match stmt {
            Statement::Emit(range) => {
                for eh in range.iter() {
                    if let Some(c) = covered.get_mut(eh.index()) {
                        *c = true;
                    }
                }
            }
            Statement::Block(b) => mark_emitted(b, covered),
            Statement::If { accept, reject, .. } => {
                mark_emitted(accept, covered);
                mark_emitted(reject, covered);
            }
            Statement::Loop { body, continuing, .. } => {
                mark_emitted(body, covered);
                mark_emitted(continuing, covered);
            }
            _ => {}
        }
    }
}
