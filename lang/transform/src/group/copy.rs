//! Copying IR into the group module: struct definitions merged, user
//! functions copied with their struct ids and callees remapped, and each
//! layer's shader copied into its block of the group function
//! ([`LayerCopy`]: handles shifted, parameters read from their planned
//! [`Storage`](super::plan::Storage), `isconnected` folded, `return` made a
//! break out of the layer).

use std::collections::HashMap;

use super::plan::{LayerInfo, Source, Storage, zero_literal};
use crate::opt::walk::map_operands;
use nimbus_lang_front::diagnostics::Diagnostic;
use nimbus_lang_front::ir::{
    self, Block, Expression, Function, Handle, Literal, LocalVariable, Module, Statement,
};
use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::{BaseType, StructId, Type};

pub(super) fn remap_type(ty: Type, smap: &[StructId]) -> Type {
    match ty.base {
        BaseType::Struct(id) => {
            Type { base: BaseType::Struct(smap.get(id.0 as usize).copied().unwrap_or(id)), array: ty.array }
        }
        _ => ty,
    }
}

/// Appends `m`'s structs to `out` (sharing equal definitions) and returns
/// the id map. Struct fields only name earlier structs, so one pass works.
pub(super) fn merge_structs(out: &mut Module, m: &Module) -> Vec<StructId> {
    let mut map: Vec<StructId> = Vec::new();
    for s in &m.structs {
        let fields: Vec<ir::StructFieldDef> = s
            .fields
            .iter()
            .map(|f| ir::StructFieldDef { name: f.name.clone(), ty: remap_type(f.ty, &map) })
            .collect();
        let found = out.structs.iter().position(|o| o.name == s.name && o.fields == fields);
        let id = match found {
            Some(i) => StructId(i as u32),
            None => {
                out.structs.push(ir::StructDef { name: s.name.clone(), fields, span: s.span });
                StructId(out.structs.len() as u32 - 1)
            }
        };
        map.push(id);
    }
    map
}

/// A user function with struct ids and callees remapped.
pub(super) fn copy_user_function(
    f: &Function,
    smap: &[StructId],
    fmap: &[Option<Handle<Function>>],
) -> Function {
    let mut c = f.clone();
    for a in &mut c.arguments {
        a.ty = remap_type(a.ty, smap);
    }
    c.result = remap_type(c.result, smap);
    let mut locals = ir::Arena::new();
    for (h, l) in f.locals.iter() {
        locals.append(
            LocalVariable { name: l.name.clone(), ty: remap_type(l.ty, smap), span: l.span },
            f.locals.get_span(h),
        );
    }
    c.locals = locals;
    for t in &mut c.expr_types {
        *t = remap_type(*t, smap);
    }
    let mut exprs = ir::Arena::new();
    for (h, e) in f.expressions.iter() {
        let e = match e {
            Expression::Convert { operand, to } => {
                Expression::Convert { operand: *operand, to: remap_type(*to, smap) }
            }
            other => other.clone(),
        };
        exprs.append(e, f.expressions.get_span(h));
    }
    c.expressions = exprs;
    c.body = remap_calls(&f.body, fmap);
    c
}

pub(super) fn remap_calls(b: &Block, fmap: &[Option<Handle<Function>>]) -> Block {
    let mut out = Block::new();
    for (s, span) in b.iter() {
        let s = match s {
            Statement::Block(inner) => Statement::Block(remap_calls(inner, fmap)),
            Statement::If { condition, accept, reject } => Statement::If {
                condition: *condition,
                accept: remap_calls(accept, fmap),
                reject: remap_calls(reject, fmap),
            },
            Statement::Loop { body, continuing, break_if } => Statement::Loop {
                body: remap_calls(body, fmap),
                continuing: remap_calls(continuing, fmap),
                break_if: *break_if,
            },
            Statement::Call { function, arguments, result } => Statement::Call {
                function: fmap.get(function.index()).copied().flatten().unwrap_or(*function),
                arguments: arguments.clone(),
                result: *result,
            },
            other => other.clone(),
        };
        out.push(s, span);
    }
    out
}

pub(super) fn has_return(b: &Block) -> bool {
    b.stmts.iter().any(|s| match s {
        Statement::Return { .. } => true,
        Statement::Block(inner) => has_return(inner),
        Statement::If { accept, reject, .. } => has_return(accept) || has_return(reject),
        Statement::Loop { body, continuing, .. } => has_return(body) || has_return(continuing),
        _ => false,
    })
}

pub(super) fn has_nested_return(b: &Block) -> bool {
    b.stmts.iter().any(|s| match s {
        Statement::Block(inner) => has_nested_return(inner),
        Statement::If { accept, reject, .. } => has_nested_return(accept) || has_nested_return(reject),
        Statement::Loop { body, continuing, .. } => has_return(body) || has_return(continuing),
        _ => false,
    })
}

/// Copies one layer into the group function.
pub(super) struct LayerCopy<'a> {
    pub(super) g: &'a mut Function,
    pub(super) m: &'a Module,
    pub(super) f: &'a Function,
    pub(super) smap: &'a [StructId],
    pub(super) fmap: &'a [Option<Handle<Function>>],
    pub(super) consts: HashMap<usize, i32>,
    /// Offset of the layer's expressions in the group function.
    pub(super) base: usize,
    /// Offset of the layer's locals.
    pub(super) local_base: usize,
    /// Pointer expression (in `g`) of each parameter's storage.
    pub(super) arg_ptr: Vec<Handle<Expression>>,
    /// The "returned" flag: (pointer, literal 1).
    pub(super) flag: Option<(Handle<Expression>, Handle<Expression>)>,
    pub(super) layer_name: &'a str,
    pub(super) errors: Vec<Diagnostic>,
}

impl LayerCopy<'_> {
    pub(super) fn copy_layer(
        &mut self,
        info: &LayerInfo,
        layer: usize,
        storage: &[Vec<Storage>],
        field_arg: &[Option<(u32, Type)>],
        span: Span,
    ) -> Block {
        let f = self.f;
        let mine: &[Storage] = &storage[layer];
        // Prologue expressions: parameter pointers and value sources.
        let mut prologue = Block::new();
        let mut inits: Vec<Option<Block>> = Vec::new();
        for (i, a) in f.arguments.iter().enumerate() {
            let (pe, pty) = mine[i].expr();
            let ptr = self.g.add_expr(pe, pty, a.span);
            self.arg_ptr.push(ptr);
            let mut b = Block::new();
            match &info.sources[i] {
                Source::Connection(j, q) => {
                    let (se, sty) = storage[*j][*q].expr();
                    let sp = self.g.add_expr(se, sty, a.span);
                    let load = self.g.add_expr(Expression::Load { pointer: sp }, sty, a.span);
                    let val = self.convert(load, sty, pty, a.span);
                    b.push(Statement::Emit(ir::Range::new_inclusive(load, val)), a.span);
                    b.push(Statement::Store { pointer: ptr, value: val }, a.span);
                }
                Source::Field(fi) => {
                    let (ai, aty) = field_arg[*fi].expect("bound fields are group arguments");
                    let sp = self.g.add_expr(Expression::Argument(ai), aty, a.span);
                    let load = self.g.add_expr(Expression::Load { pointer: sp }, aty, a.span);
                    let val = self.convert(load, aty, pty, a.span);
                    b.push(Statement::Emit(ir::Range::new_inclusive(load, val)), a.span);
                    b.push(Statement::Store { pointer: ptr, value: val }, a.span);
                }
                Source::Instance(lit) => {
                    let l = self.g.add_expr(Expression::Literal(lit.clone()), pty, a.span);
                    b.push(Statement::Store { pointer: ptr, value: l }, a.span);
                }
                Source::Default if a.default.is_none() => {
                    let l = self.g.add_expr(Expression::Literal(zero_literal(self.m, a.ty)), pty, a.span);
                    // The zero literal uses the module's struct ids; the
                    // type is the remapped one, and zero literals do not
                    // name struct ids, so they fit either.
                    b.push(Statement::Store { pointer: ptr, value: l }, a.span);
                }
                Source::Default => {
                    inits.push(None);
                    continue;
                }
            }
            inits.push(Some(b));
        }
        // The layer's locals and expressions, contiguous.
        self.local_base = self.g.locals.len();
        for (h, l) in f.locals.iter() {
            let name = format!("{}.{}", self.layer_name, l.name);
            self.g.locals.append(
                LocalVariable { name, ty: remap_type(l.ty, self.smap), span: l.span },
                f.locals.get_span(h),
            );
        }
        self.base = self.g.expressions.len();
        for (h, e) in f.expressions.iter() {
            let ty = remap_type(f.expr_type(h), self.smap);
            let e = match e {
                Expression::Argument(i) => self.g.expressions[self.arg_ptr[*i as usize]].clone(),
                Expression::Local(l) => Expression::Local(Handle::from_index(self.local_base + l.index())),
                Expression::CallResult if self.consts.contains_key(&h.index()) => {
                    Expression::Literal(Literal::Int(self.consts[&h.index()]))
                }
                Expression::Convert { operand, to } => {
                    Expression::Convert { operand: self.h(*operand), to: remap_type(*to, self.smap) }
                }
                other => {
                    let mut e = other.clone();
                    let base = self.base;
                    map_operands(&mut e, &mut |x| Handle::from_index(x.index() + base));
                    e
                }
            };
            self.g.add_expr(e, ty, f.expressions.get_span(h));
        }
        // Return handling.
        let wrap =
            has_return(&f.body) || f.arguments.iter().any(|a| a.default.as_ref().is_some_and(has_return));
        let needs_flag = has_nested_return(&f.body)
            || f.arguments.iter().any(|a| a.default.as_ref().is_some_and(has_nested_return));
        let mut stmts = Block::new();
        if needs_flag {
            let l = self.g.locals.append(
                LocalVariable { name: format!("{}.<returned>", self.layer_name), ty: Type::INT, span },
                span,
            );
            let p = self.g.add_expr(Expression::Local(l), Type::INT, span);
            let zero = self.g.add_expr(Expression::Literal(Literal::Int(0)), Type::INT, span);
            let one = self.g.add_expr(Expression::Literal(Literal::Int(1)), Type::INT, span);
            stmts.push(Statement::Store { pointer: p, value: zero }, span);
            self.flag = Some((p, one));
        }
        for (a, init) in f.arguments.iter().zip(inits) {
            match (init, &a.default) {
                (Some(b), _) => {
                    for (s, sp) in b.stmts.into_iter().zip(b.spans) {
                        prologue.push(s, sp);
                    }
                }
                (None, Some(d)) => {
                    let b = self.block(d, 0, false);
                    prologue.push(Statement::Block(b), a.span);
                }
                (None, None) => {}
            }
        }
        stmts.push(Statement::Block(prologue), span);
        let body = self.block(&f.body, 0, false);
        stmts.push(Statement::Block(body), f.span);
        if wrap {
            let mut lb = stmts;
            lb.push(Statement::Break, span);
            let mut outer = Block::new();
            outer.push(Statement::Loop { body: lb, continuing: Block::new(), break_if: None }, span);
            outer
        } else {
            stmts
        }
    }

    fn h(&self, x: Handle<Expression>) -> Handle<Expression> {
        Handle::from_index(x.index() + self.base)
    }

    fn convert(&mut self, v: Handle<Expression>, from: Type, to: Type, span: Span) -> Handle<Expression> {
        if from == to { v } else { self.g.add_expr(Expression::Convert { operand: v, to }, to, span) }
    }

    /// Copies a block; `depth` counts loops inside the layer.
    fn block(&mut self, b: &Block, depth: u32, in_continuing: bool) -> Block {
        let mut out = Block::new();
        for (s, span) in b.iter() {
            match s {
                Statement::Emit(r) => out.push(
                    Statement::Emit(ir::Range::from_indices(
                        r.start as usize + self.base,
                        r.end as usize + self.base,
                    )),
                    span,
                ),
                Statement::Block(inner) => {
                    let nb = self.block(inner, depth, in_continuing);
                    out.push(Statement::Block(nb), span)
                }
                Statement::If { condition, accept, reject } => {
                    let (a, r) =
                        (self.block(accept, depth, in_continuing), self.block(reject, depth, in_continuing));
                    out.push(Statement::If { condition: self.h(*condition), accept: a, reject: r }, span)
                }
                Statement::Loop { body, continuing, break_if } => {
                    let nb = self.block(body, depth + 1, false);
                    let nc = self.block(continuing, depth + 1, true);
                    out.push(
                        Statement::Loop { body: nb, continuing: nc, break_if: break_if.map(|x| self.h(x)) },
                        span,
                    );
                    if (has_return(body) || has_return(continuing))
                        && let Some((p, _)) = self.flag
                    {
                        // Leave the enclosing loop (or the layer) too.
                        let load = self.g.add_expr(Expression::Load { pointer: p }, Type::INT, span);
                        out.push(Statement::Emit(ir::Range::new_inclusive(load, load)), span);
                        let mut brk = Block::new();
                        brk.push(Statement::Break, span);
                        out.push(Statement::If { condition: load, accept: brk, reject: Block::new() }, span);
                    }
                }
                Statement::Break => out.push(Statement::Break, span),
                Statement::Continue => out.push(Statement::Continue, span),
                Statement::Return { .. } => {
                    if in_continuing {
                        self.errors.push(
                            Diagnostic::error(
                                format!(
                                    "layer `{}`: `exit()` in a loop step cannot end a layer",
                                    self.layer_name
                                ),
                                span,
                            )
                            .with_help("move the `exit()` into the loop body"),
                        );
                        continue;
                    }
                    if let Some((p, one)) = self.flag
                        && depth > 0
                    {
                        out.push(Statement::Store { pointer: p, value: one }, span);
                    }
                    out.push(Statement::Break, span);
                }
                Statement::Store { pointer, value } => {
                    out.push(Statement::Store { pointer: self.h(*pointer), value: self.h(*value) }, span)
                }
                Statement::Call { function, arguments, result } => out.push(
                    Statement::Call {
                        function: self.fmap.get(function.index()).copied().flatten().unwrap_or(*function),
                        arguments: arguments.iter().map(|a| self.h(*a)).collect(),
                        result: result.map(|r| self.h(r)),
                    },
                    span,
                ),
                Statement::CallBuiltin { func, result: Some(r), .. }
                    if func.name() == "isconnected" && self.consts.contains_key(&r.index()) => {}
                Statement::CallBuiltin { func, arguments, result } => out.push(
                    Statement::CallBuiltin {
                        func: *func,
                        arguments: arguments.iter().map(|a| self.h(*a)).collect(),
                        result: result.map(|r| self.h(r)),
                    },
                    span,
                ),
            }
        }
        out
    }
}
