//! A small builder for writing IR by hand in tests (until, and alongside,
//! source-level tests through the checker).
//!
//! Every value expression the builder creates is covered by an `Emit` in
//! the block being built, at the point of creation, so built functions are
//! valid by construction unless a test breaks them on purpose.

#![allow(dead_code)]

use nimbus_lang_front::ast::ShaderKind;
use nimbus_lang_front::ir::{
    Argument, BinaryOp, Block, ClosureKind, Expression, Function, FunctionKind, Global, Handle, Literal,
    LocalVariable, Module, Range, Statement, UnaryOp,
};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::Type;

pub type H = Handle<Expression>;

pub struct FnBuilder {
    pub f: Function,
    stack: Vec<Block>,
}

impl FnBuilder {
    pub fn shader(name: &str) -> FnBuilder {
        FnBuilder::new(name, FunctionKind::Shader(ShaderKind::Volume), Type::VOID)
    }

    pub fn user(name: &str, result: Type) -> FnBuilder {
        FnBuilder::new(name, FunctionKind::User, result)
    }

    pub fn new(name: &str, kind: FunctionKind, result: Type) -> FnBuilder {
        FnBuilder { f: Function::new(name, kind, result, Span::DUMMY), stack: vec![Block::new()] }
    }

    fn cur(&mut self) -> &mut Block {
        self.stack.last_mut().expect("block stack")
    }

    pub fn push(&mut self, s: Statement) {
        self.cur().push(s, Span::DUMMY);
    }

    /// Adds an argument; returns its index.
    pub fn arg(&mut self, name: &str, ty: Type, is_output: bool) -> u32 {
        self.f.arguments.push(Argument {
            name: name.into(),
            ty,
            is_output,
            default: None,
            default_value: None,
            unsized_array: false,
            metadata: Vec::new(),
            span: Span::DUMMY,
        });
        (self.f.arguments.len() - 1) as u32
    }

    /// Builds the default block of argument `i` with `body`.
    pub fn default_of(&mut self, i: u32, body: impl FnOnce(&mut FnBuilder)) {
        let b = self.block(body);
        self.f.arguments[i as usize].default = Some(b);
    }

    pub fn local(&mut self, name: &str, ty: Type) -> Handle<LocalVariable> {
        self.f.locals.append(LocalVariable { name: name.into(), ty, span: Span::DUMMY }, Span::DUMMY)
    }

    /// An expression that needs no Emit.
    pub fn raw(&mut self, e: Expression, ty: Type) -> H {
        self.f.add_expr(e, ty, Span::DUMMY)
    }

    /// An expression evaluated here (extends a directly preceding Emit).
    pub fn emit(&mut self, e: Expression, ty: Type) -> H {
        let h = self.f.add_expr(e, ty, Span::DUMMY);
        let idx = h.index();
        let block = self.cur();
        if let Some(Statement::Emit(r)) = block.stmts.last_mut()
            && r.end as usize == idx
        {
            r.end += 1;
            return h;
        }
        block.push(Statement::Emit(Range::new_inclusive(h, h)), Span::DUMMY);
        h
    }

    pub fn float(&mut self, x: f32) -> H {
        self.raw(Expression::Literal(Literal::Float(x)), Type::FLOAT)
    }
    pub fn int(&mut self, x: i32) -> H {
        self.raw(Expression::Literal(Literal::Int(x)), Type::INT)
    }
    pub fn triple(&mut self, x: [f32; 3], ty: Type) -> H {
        self.raw(Expression::Literal(Literal::Triple(x)), ty)
    }
    pub fn string(&mut self, s: &str) -> H {
        self.raw(Expression::Literal(Literal::String(s.into())), Type::STRING)
    }

    pub fn local_ptr(&mut self, l: Handle<LocalVariable>) -> H {
        let ty = self.f.locals[l].ty;
        self.raw(Expression::Local(l), ty)
    }
    pub fn arg_ptr(&mut self, i: u32) -> H {
        let ty = self.f.arguments[i as usize].ty;
        self.raw(Expression::Argument(i), ty)
    }
    pub fn global(&mut self, g: Global) -> H {
        self.raw(Expression::Global(g), g.ty())
    }

    pub fn ty(&self, h: H) -> Type {
        self.f.expr_type(h)
    }

    pub fn load(&mut self, p: H) -> H {
        let ty = self.ty(p);
        self.emit(Expression::Load { pointer: p }, ty)
    }

    /// `p.index` on a pointer (no Emit) or on a value (emitted).
    pub fn field(&mut self, base: H, index: u32, ty: Type, on_pointer: bool) -> H {
        let e = Expression::AccessIndex { base, index };
        if on_pointer { self.raw(e, ty) } else { self.emit(e, ty) }
    }

    pub fn index(&mut self, base: H, index: H, ty: Type, on_pointer: bool) -> H {
        let e = Expression::Access { base, index };
        if on_pointer { self.raw(e, ty) } else { self.emit(e, ty) }
    }

    pub fn bin(&mut self, op: BinaryOp, l: H, r: H) -> H {
        use BinaryOp::*;
        let ty = match op {
            Eq | Ne | Lt | Le | Gt | Ge | LogicalAnd | LogicalOr => Type::INT,
            _ => {
                if self.ty(r) == Type::MATRIX {
                    Type::MATRIX
                } else {
                    self.ty(l)
                }
            }
        };
        self.emit(Expression::Binary { op, left: l, right: r }, ty)
    }

    pub fn un(&mut self, op: UnaryOp, x: H) -> H {
        let ty = if op == UnaryOp::Not { Type::INT } else { self.ty(x) };
        self.emit(Expression::Unary { op, operand: x }, ty)
    }

    pub fn convert(&mut self, x: H, to: Type) -> H {
        self.emit(Expression::Convert { operand: x, to }, to)
    }

    pub fn compose(&mut self, parts: &[H], ty: Type) -> H {
        self.emit(Expression::Compose { components: parts.to_vec() }, ty)
    }

    pub fn closure(&mut self, kind: ClosureKind, args: &[H]) -> H {
        self.emit(Expression::Closure { kind, args: args.to_vec() }, Type::CLOSURE)
    }

    pub fn closure_mul(&mut self, c: H, w: H) -> H {
        self.emit(Expression::ClosureMul { closure: c, weight: w }, Type::CLOSURE)
    }

    pub fn closure_add(&mut self, a: H, b: H) -> H {
        self.emit(Expression::ClosureAdd { left: a, right: b }, Type::CLOSURE)
    }

    pub fn store(&mut self, p: H, v: H) {
        self.push(Statement::Store { pointer: p, value: v });
    }

    pub fn block(&mut self, body: impl FnOnce(&mut FnBuilder)) -> Block {
        self.stack.push(Block::new());
        body(self);
        self.stack.pop().expect("block stack")
    }

    pub fn if_(&mut self, c: H, accept: impl FnOnce(&mut FnBuilder), reject: impl FnOnce(&mut FnBuilder)) {
        let a = self.block(accept);
        let r = self.block(reject);
        self.push(Statement::If { condition: c, accept: a, reject: r });
    }

    /// `continuing` returns the break_if condition, if any.
    pub fn loop_(
        &mut self,
        body: impl FnOnce(&mut FnBuilder),
        continuing: impl FnOnce(&mut FnBuilder) -> Option<H>,
    ) {
        let b = self.block(body);
        let mut cond = None;
        let c = self.block(|fb| cond = continuing(fb));
        self.push(Statement::Loop { body: b, continuing: c, break_if: cond });
    }

    pub fn brk(&mut self) {
        self.push(Statement::Break);
    }
    pub fn cont(&mut self) {
        self.push(Statement::Continue);
    }
    pub fn ret(&mut self, v: Option<H>) {
        self.push(Statement::Return { value: v });
    }

    pub fn call(&mut self, function: Handle<Function>, args: &[H], result: Option<Type>) -> Option<H> {
        let r = result.map(|t| self.raw(Expression::CallResult, t));
        self.push(Statement::Call { function, arguments: args.to_vec(), result: r });
        r
    }

    pub fn finish(mut self) -> Function {
        assert_eq!(self.stack.len(), 1, "unbalanced blocks");
        self.f.body = self.stack.pop().expect("body");
        self.f
    }
}

/// A module whose last function is the shader.
pub fn module_of(functions: Vec<Function>) -> Module {
    let mut m = Module::default();
    let mut last = None;
    for f in functions {
        last = Some(m.functions.append(f, Span::DUMMY));
    }
    m.shader = last;
    m
}
