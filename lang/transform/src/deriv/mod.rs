//! Derivatives: OSL's `Dx`, `Dy`, `Dz`, `filterwidth`, `area` and
//! `calculatenormal`, computed for real by an IR-to-IR expansion that
//! carries dual numbers (a value and its derivative along each image
//! direction) through the shader.
//!
//! # What a derivative means
//!
//! The renderer seeds the derivatives of `P` from the ray's differentials
//! (`ShaderGlobals::dPdx`, `dPdy`, `dPdz`): the change of `P` per pixel
//! step right (x) and up (y) on the image, and per footprint step along
//! the ray (z). `Dx(e)` is then the change of `e` per pixel step right,
//! by the chain rule through every operation between `P` and `e`, as
//! OSL computes it. OSL carries x and y; Nimbus carries z too when a
//! shader asks for `Dz` (OSL's `Dz` is 0 except in renderers that carry
//! it). `filterwidth(x) = sqrt(Dx(x)^2 + Dy(x)^2)` (per component for
//! triples), `area(p) = length(cross(Dx(p), Dy(p)))`,
//! `calculatenormal(p) = cross(Dx(p), Dy(p))`, as OSL.
//!
//! # The pass ([`expand`])
//!
//! It runs right after the checker ([`crate::checked`]), so every consumer (the optimizer,
//! the group linker, the interpreter and the JIT) sees only ordinary IR.
//! A module without any derivative call is returned untouched: its IR,
//! and so its code, is exactly what it was without the pass.
//!
//! 1. The shader's calls of user functions are inlined (the inliner of
//!    `opt`), so derivatives flow through them. A function the inliner
//!    cannot take (too large, or a return inside a loop's `continuing`)
//!    stays a call: its result has zero derivatives, and its own
//!    derivative calls see its arguments as constants.
//! 2. Analysis per function: an expression or local is *varying* if it
//!    depends on `P` (forward, through stores and loads, to a fixed
//!    point) and *needed* if a derivative call depends on it (backward,
//!    through loads and stores). Only expressions and locals that are
//!    both get companions; every other derivative is the constant 0.
//! 3. Expansion: the expression arena is rebuilt in order; after each
//!    active expression come its companions, one per direction, built
//!    from the operands' companions by the operation's derivative rule
//!    (`rules`); each active local gets one companion local per
//!    direction, stored wherever the local is stored and read wherever it
//!    is read. A derivative call becomes its argument's companion. `Emit`
//!    ranges are recomputed to cover the companions.
//!
//! # Choices (where OSL has no single answer or Nimbus differs)
//!
//! - `I`, `time` and every global but `P` have zero derivatives. A shader
//!   parameter has the derivatives of its default when the default runs
//!   (`point position = P` differentiates as `P`); given a value (an
//!   instance value, a bound field's sample, or a connection, whose
//!   derivatives do not cross layers) its derivatives are zero. So does a field lookup (`texture3d`) and any `CallBuiltin`
//!   result (`transform` included; in Nimbus every space a volume shader
//!   names is world space, so a transformed `P` is `P` itself: use `P`).
//! - Builtins without a rule below have zero derivatives: the rounding
//!   family (`floor`, `step`, ...) is piecewise constant, and the rest
//!   (`spline`, colour conversions, matrices) is not differentiated yet.
//! - Noise: Perlin noise is differentiated analytically
//!   (`library::noise::deriv`), cell and hash noise are 0, simplex noise
//!   takes a central difference.
//! - Second derivatives (`Dx(Dx(x))`) are 0, as in OSL.
//! - Arrays and structs carry no derivatives (their elements' are 0).

mod rules;

use std::collections::HashMap;

use crate::opt::walk::{H, map_operands, map_stmt_uses, pointer_root};
use nimbus_lang_front::ir::{
    Block, Expression, Function, Global, Handle, LocalVariable, Module, Range, Statement,
};
use nimbus_lang_front::types::Type;

/// The derivative calls the pass rewrites.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Op {
    D(usize),
    FilterWidth,
    Area,
    CalculateNormal,
}

fn op_of(e: &Expression) -> Option<(Op, H)> {
    let Expression::Builtin { func, args } = e else { return None };
    let op = match func.name() {
        "Dx" => Op::D(0),
        "Dy" => Op::D(1),
        "Dz" => Op::D(2),
        "filterwidth" => Op::FilterWidth,
        "area" => Op::Area,
        "calculatenormal" => Op::CalculateNormal,
        _ => return None,
    };
    Some((op, *args.first()?))
}

fn has_ops(f: &Function) -> bool {
    f.expressions.iter().any(|(_, e)| op_of(e).is_some())
}

/// The seeds of the three directions.
const SEEDS: [Global; 3] = [Global::DPdx, Global::DPdy, Global::DPdz];

/// Whether values of type `t` carry derivatives.
fn carries(t: Type) -> bool {
    t == Type::FLOAT || t.is_triple()
}

/// Expands every derivative call of the module (see the module docs).
/// Returns false, leaving the module as it was, if it has none.
pub fn expand(module: &mut Module) -> bool {
    if !module.functions.iter().any(|(_, f)| has_ops(f)) {
        return false;
    }
    // The directions the module asks for (x and y for everything but Dz).
    let mut dirs = [false; 3];
    for (_, f) in module.functions.iter() {
        for (_, e) in f.expressions.iter() {
            match op_of(e) {
                Some((Op::D(d), _)) => dirs[d] = true,
                Some(_) => (dirs[0], dirs[1]) = (true, true),
                None => {}
            }
        }
    }
    if let Some(sh) = module.shader {
        inline_calls(module, sh);
    }
    for i in 0..module.functions.len() {
        let fh = Handle::from_index(i);
        if has_ops(&module.functions[fh]) {
            let f = &module.functions[fh];
            let new = Expander::run(f, dirs);
            module.functions[fh] = new;
        }
    }
    true
}

/// Inlines the shader's calls of user functions (all of them: a call's
/// result or output may feed a derivative).
fn inline_calls(module: &mut Module, sh: Handle<Function>) {
    let placeholder = Function::new(
        "",
        nimbus_lang_front::ir::FunctionKind::User,
        Type::VOID,
        nimbus_lang_front::span::Span::DUMMY,
    );
    let mut func = std::mem::replace(&mut module.functions[sh], placeholder);
    let mut stats = crate::opt::OptStats::default();
    crate::opt::inline::inline_calls(module, &mut func, &mut stats);
    module.functions[sh] = func;
}

/// The analysis of one function: which expressions and locals carry
/// derivatives.
struct Analysis {
    expr: Vec<bool>,
    local: Vec<bool>,
}

/// Every `Store` of the function (defaults and body) as (pointer, value),
/// and the pointers written by calls (output arguments).
fn stores(f: &Function) -> (Vec<(H, H)>, Vec<H>) {
    let mut st = Vec::new();
    let mut outs = Vec::new();
    crate::opt::walk::visit_function(f, &mut |s| match s {
        Statement::Store { pointer, value } => st.push((*pointer, *value)),
        Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } => {
            outs.extend(arguments.iter().copied().filter(|a| pointer_root(f, *a).is_some()));
        }
        _ => {}
    });
    (st, outs)
}

/// The storage slot a pointer names: local `l` is slot `l`, argument `i`
/// is slot `locals + i` (a parameter's default may compute it from `P`,
/// and then it carries derivatives, as in OSL).
fn root_local(f: &Function, p: H) -> Option<usize> {
    slot_of(f, pointer_root(f, p)?)
}

fn slot_of(f: &Function, root: H) -> Option<usize> {
    match &f.expressions[root] {
        Expression::Local(l) => Some(l.index()),
        Expression::Argument(i) => Some(f.locals.len() + *i as usize),
        _ => None,
    }
}

/// The type of storage slot `s`.
fn slot_type(f: &Function, s: usize) -> Type {
    if s < f.locals.len() { f.locals[Handle::from_index(s)].ty } else { f.arguments[s - f.locals.len()].ty }
}

fn slot_count(f: &Function) -> usize {
    f.locals.len() + f.arguments.len()
}

fn analyse(f: &Function) -> Analysis {
    let n = f.expressions.len();
    let (st, _) = stores(f);
    // Forward: depends on P.
    let mut var = vec![false; n];
    let mut var_local = vec![false; slot_count(f)];
    loop {
        let mut changed = false;
        for (h, e) in f.expressions.iter() {
            let v = match e {
                Expression::Global(Global::P) => true,
                Expression::Local(_) | Expression::Argument(_) => slot_of(f, h).is_some_and(|s| var_local[s]),
                Expression::Literal(_) | Expression::Global(_) | Expression::CallResult => false,
                other => other.operands().iter().any(|o| var[o.index()]),
            };
            if v && !var[h.index()] {
                var[h.index()] = true;
                changed = true;
            }
        }
        for &(p, v) in &st {
            if var[v.index()]
                && let Some(l) = root_local(f, p)
                && !var_local[l]
            {
                var_local[l] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // Backward: a derivative call depends on it.
    let mut need = vec![false; n];
    let mut need_local = vec![false; slot_count(f)];
    for (_, e) in f.expressions.iter() {
        if let Some((_, a)) = op_of(e) {
            need[a.index()] = true;
        }
    }
    loop {
        let mut changed = false;
        for i in (0..n).rev() {
            if !need[i] || !var[i] {
                continue;
            }
            let e = &f.expressions[Handle::from_index(i)];
            if op_of(e).is_some() {
                continue;
            }
            if let Some(s) = slot_of(f, Handle::from_index(i))
                && !need_local[s]
            {
                need_local[s] = true;
                changed = true;
            }
            for o in e.operands() {
                if !need[o.index()] {
                    need[o.index()] = true;
                    changed = true;
                }
            }
        }
        for &(p, v) in &st {
            if let Some(l) = root_local(f, p)
                && need_local[l]
                && !need[v.index()]
            {
                need[v.index()] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let local: Vec<bool> =
        (0..slot_count(f)).map(|i| var_local[i] && need_local[i] && carries(slot_type(f, i))).collect();
    let expr = (0..n).map(|i| var[i] && need[i]).collect();
    Analysis { expr, local }
}

/// The expansion of one function (module docs, step 3).
pub(crate) struct Expander<'a> {
    old: &'a Function,
    pub(crate) new: Function,
    /// Per new expression: may it be inside an `Emit`?
    emitted: Vec<bool>,
    /// Old handle -> new handle.
    map: Vec<H>,
    /// Old handle -> its companion per direction (`None`: zero).
    comp: Vec<[Option<H>; 3]>,
    /// Old local -> its companion locals.
    comp_local: Vec<Option<[Handle<LocalVariable>; 3]>>,
    /// Old handle -> range of new handles it produced.
    span_of: Vec<(usize, usize)>,
    dirs: [bool; 3],
    an: Analysis,
    zeros: HashMap<Type, H>,
}

impl<'a> Expander<'a> {
    fn run(old: &'a Function, dirs: [bool; 3]) -> Function {
        let an = analyse(old);
        let mut new = old.clone();
        new.expressions = nimbus_lang_front::ir::Arena::new();
        new.expr_types = Vec::new();
        let mut comp_local = vec![None; slot_count(old)];
        for (i, slot) in comp_local.iter_mut().enumerate() {
            if an.local[i] {
                let (name, ty, span) = if i < old.locals.len() {
                    let l = &old.locals[Handle::from_index(i)];
                    (l.name.clone(), l.ty, l.span)
                } else {
                    let a = &old.arguments[i - old.locals.len()];
                    (a.name.clone(), a.ty, a.span)
                };
                let mk = |d: &str, new: &mut Function| {
                    new.locals.append(LocalVariable { name: format!("{name}.{d}"), ty, span }, span)
                };
                *slot = Some([mk("dx", &mut new), mk("dy", &mut new), mk("dz", &mut new)]);
            }
        }
        let n = old.expressions.len();
        let mut x = Expander {
            old,
            new,
            emitted: Vec::new(),
            map: Vec::with_capacity(n),
            comp: Vec::with_capacity(n),
            comp_local,
            span_of: Vec::with_capacity(n),
            dirs,
            an,
            zeros: HashMap::new(),
        };
        for i in 0..n {
            x.expr(Handle::from_index(i));
        }
        let body = x.block(&old.body);
        x.new.body = body;
        for (i, a) in old.arguments.iter().enumerate() {
            if let Some(d) = &a.default {
                let b = x.block(d);
                x.new.arguments[i].default = Some(b);
            }
        }
        x.new
    }

    /// Appends a new expression.
    pub(crate) fn push(&mut self, e: Expression, ty: Type) -> H {
        let old_span = self.cur_span();
        let emitted = !e.needs_no_emit() && !self.is_pointer_expr(&e);
        self.emitted.push(emitted);
        self.new.add_expr(e, ty, old_span)
    }

    fn cur_span(&self) -> nimbus_lang_front::span::Span {
        let i = self.map.len();
        if i < self.old.expressions.len() {
            self.old.expressions.get_span(Handle::from_index(i))
        } else {
            nimbus_lang_front::span::Span::DUMMY
        }
    }

    fn is_pointer_expr(&self, e: &Expression) -> bool {
        match e {
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => {
                !self.emitted[base.index()] && self.is_pointer_new(*base)
            }
            _ => false,
        }
    }

    fn is_pointer_new(&self, h: H) -> bool {
        match &self.new.expressions[h] {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => self.is_pointer_new(*base),
            _ => false,
        }
    }

    /// The literal zero of type `ty` (float or triple).
    pub(crate) fn zero(&mut self, ty: Type) -> H {
        if let Some(&h) = self.zeros.get(&ty) {
            return h;
        }
        let lit = if ty.is_triple() {
            nimbus_lang_front::ir::Literal::Triple([0.0; 3])
        } else {
            nimbus_lang_front::ir::Literal::Float(0.0)
        };
        let h = self.push(Expression::Literal(lit), ty);
        self.zeros.insert(ty, h);
        h
    }

    pub(crate) fn ty(&self, h: H) -> Type {
        self.new.expr_type(h)
    }

    /// Copies old expression `h` and appends its companions.
    fn expr(&mut self, h: H) {
        let start = self.new.expressions.len();
        let e = &self.old.expressions[h];
        let ty = self.old.expr_type(h);
        let mut comp = [None; 3];
        let primal = if let Some((op, a)) = op_of(e) {
            self.derivative_call(op, a, ty)
        } else {
            let mut ne = e.clone();
            let map = &self.map;
            map_operands(&mut ne, &mut |o| map[o.index()]);
            let p = self.push(ne.clone(), ty);
            let active_ptr = root_local(self.old, h).is_some_and(|l| self.an.local[l]);
            if self.an.expr[h.index()] || active_ptr || matches!(e, Expression::Global(Global::P)) {
                for (d, c) in comp.iter_mut().enumerate() {
                    if self.dirs[d] {
                        *c = self.companion(h, &ne, p, ty, d);
                    }
                }
            }
            p
        };
        self.map.push(primal);
        self.comp.push(comp);
        self.span_of.push((start, self.new.expressions.len()));
    }

    /// The companion of old expression `h` (copied as `ne`, new handle
    /// `p`) along direction `d`.
    fn companion(&mut self, h: H, ne: &Expression, p: H, ty: Type, d: usize) -> Option<H> {
        let old = &self.old.expressions[h];
        let c = |x: &Self, o: H| x.comp[o.index()][d];
        match old {
            Expression::Global(Global::P) => Some(self.push(Expression::Global(SEEDS[d]), Type::VECTOR)),
            Expression::Local(_) | Expression::Argument(_) => {
                let cl = self.comp_local[slot_of(self.old, h)?]?[d];
                Some(self.push(Expression::Local(cl), ty))
            }
            Expression::Access { base, .. } | Expression::AccessIndex { base, .. } => {
                let cb = c(self, *base)?;
                let mut e = ne.clone();
                if let Expression::Access { base, .. } | Expression::AccessIndex { base, .. } = &mut e {
                    *base = cb;
                }
                carries(ty).then(|| self.push(e, ty))
            }
            Expression::Load { pointer } => {
                let cp = c(self, *pointer)?;
                if !carries(ty) {
                    return None;
                }
                let pt = self.ty(cp);
                let v = self.push(Expression::Load { pointer: cp }, pt);
                Some(rules::relabel(self, v, ty))
            }
            _ if !carries(ty) => None,
            _ => {
                let ops: Vec<Option<H>> = old.operands().iter().map(|o| c(self, *o)).collect();
                if ops.iter().all(Option::is_none) {
                    return None;
                }
                rules::rule(self, ne, p, ty, &ops)
            }
        }
    }

    /// The value of derivative call `op` of old argument `a`.
    fn derivative_call(&mut self, op: Op, a: H, ty: Type) -> H {
        let at = self.old.expr_type(a);
        let cs = self.comp[a.index()];
        let get = |x: &mut Self, d: usize| cs[d].unwrap_or_else(|| x.zero(at));
        match op {
            Op::D(d) => {
                let v = get(self, d);
                rules::relabel(self, v, ty)
            }
            Op::FilterWidth => {
                let (dx, dy) = (get(self, 0), get(self, 1));
                let xx = rules::bin(self, nimbus_lang_front::ir::BinaryOp::Mul, dx, dx);
                let yy = rules::bin(self, nimbus_lang_front::ir::BinaryOp::Mul, dy, dy);
                let s = rules::bin(self, nimbus_lang_front::ir::BinaryOp::Add, xx, yy);
                let r = rules::call(self, "sqrt", vec![s], at);
                rules::relabel(self, r, ty)
            }
            Op::Area | Op::CalculateNormal => {
                let (dx, dy) = (get(self, 0), get(self, 1));
                let dx = rules::relabel(self, dx, Type::VECTOR);
                let dy = rules::relabel(self, dy, Type::VECTOR);
                let n = rules::call(self, "cross", vec![dx, dy], Type::VECTOR);
                if op == Op::Area {
                    rules::call(self, "length", vec![n], Type::FLOAT)
                } else {
                    rules::relabel(self, n, ty)
                }
            }
        }
    }

    fn map_h(&self, h: H) -> H {
        self.map[h.index()]
    }

    /// The new `Emit`s for old range `r`: the runs of emitted expressions
    /// among the new handles the range produced.
    fn emits(&self, r: &Range<Expression>, out: &mut Block, span: nimbus_lang_front::span::Span) {
        if r.is_empty() {
            return;
        }
        let (s, _) = self.span_of[r.start as usize];
        let (_, e) = self.span_of[r.end as usize - 1];
        let mut run: Option<usize> = None;
        for i in s..=e {
            let ok = i < e && self.emitted[i];
            match (ok, run) {
                (true, None) => run = Some(i),
                (false, Some(a)) => {
                    out.push(Statement::Emit(Range::from_indices(a, i)), span);
                    run = None;
                }
                _ => {}
            }
        }
    }

    /// The companion pointer of new pointer `p` (old `op`) along `d`.
    fn comp_ptr(&self, op: H, d: usize) -> Option<H> {
        self.comp[op.index()][d]
    }

    fn block(&mut self, b: &Block) -> Block {
        let dirs = self.dirs;
        let mut out = Block::new();
        for (s, span) in b.iter() {
            match s {
                Statement::Emit(r) => self.emits(r, &mut out, span),
                Statement::Block(inner) => {
                    let nb = self.block(inner);
                    out.push(Statement::Block(nb), span);
                }
                Statement::If { condition, accept, reject } => {
                    let (a, r) = (self.block(accept), self.block(reject));
                    out.push(Statement::If { condition: self.map_h(*condition), accept: a, reject: r }, span);
                }
                Statement::Loop { body, continuing, break_if } => {
                    let (bd, ct) = (self.block(body), self.block(continuing));
                    let bi = break_if.map(|h| self.map_h(h));
                    out.push(Statement::Loop { body: bd, continuing: ct, break_if: bi }, span);
                }
                Statement::Store { pointer, value } => {
                    out.push(
                        Statement::Store { pointer: self.map_h(*pointer), value: self.map_h(*value) },
                        span,
                    );
                    if root_local(self.old, *pointer).is_some_and(|l| self.an.local[l]) {
                        for d in (0..3).filter(|&d| dirs[d]) {
                            let Some(cp) = self.comp_ptr(*pointer, d) else { continue };
                            let ty = self.ty(cp);
                            let cv = match self.comp[value.index()][d] {
                                Some(v) => rules::relabel(self, v, ty),
                                None => self.zero(ty),
                            };
                            out.push(Statement::Store { pointer: cp, value: cv }, span);
                        }
                    }
                }
                other => {
                    let mut ns = other.clone();
                    let map = &self.map;
                    map_stmt_uses(&mut ns, &mut |h| map[h.index()]);
                    out.push(ns, span);
                    // Output arguments written by a call get zero derivatives.
                    if let Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } =
                        other
                    {
                        for a in arguments {
                            if !root_local(self.old, *a).is_some_and(|l| self.an.local[l]) {
                                continue;
                            }
                            for d in (0..3).filter(|&d| dirs[d]) {
                                let Some(cp) = self.comp_ptr(*a, d) else { continue };
                                let z = self.zero(self.ty(cp));
                                out.push(Statement::Store { pointer: cp, value: z }, span);
                            }
                        }
                    }
                }
            }
        }
        out
    }
}
