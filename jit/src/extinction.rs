//! The IR of the extinction-only entry ([`crate::CompiledShader::extinction_function`]).
//!
//! Tentative collisions and transmittance need only sigma_t = sigma_a + the
//! sum of the lobes' sigma_s. [`transform`] makes a copy of the module in
//! which what cannot change those is dead, and the IR optimizer
//! (`nimbus_lang::opt::optimize`) removes it:
//!
//! - `emission()`, `diffuse()` and `transparent()` become the null closure. Their sigma_a
//!   and lobes are zero, exactly as the null closure's, so every sum and
//!   product gives bit-identical sigma_a and lobes. Their weights stay
//!   live, and must: `0 * w` is NaN for an infinite or NaN weight and `-0`
//!   for a negative one, and that reaches sigma_a through the sum (the
//!   optimizer does not fold `null * w`, for that reason).
//! - With at most one phase primitive in the module, outside any loop and
//!   in the shader itself (so at most one lobe ever exists), `g` cannot
//!   change a lobe merge: `henyey_greenstein(g)` (and the other
//!   sigma_s-weighted phase closures, `rayleigh draine fournier_forand`)
//!   becomes `isotropic()` and its parameters' computation dies. With more, merges depend on `g` equality and
//!   change the rounding of the sums, so `g` is kept.
//! - Output parameters are not written: in the body they become locals
//!   (initialised from the parameter, so a read before the first write
//!   sees the same value), and what only feeds them dies. The entry
//!   compiled from this IR leaves `out` untouched.
//!
//! Guarantee (tested over the library): for any inputs, sigma_a and
//! `ClosureValue::sigma_s()` of the extinction entry's `Ci` are bit-identical
//! to the full entry's. Its emission, diffuse and lobe `g`s are
//! unspecified, and its non-finite count covers only its own `Ci`.
//!
//! A pure IR-to-IR transform: imports nothing of the crate.

use nimbus_lang::ir::{
    Block, ClosureKind, Expression, Function, Handle, Literal, LocalVariable, Module, Range, Statement,
};
use nimbus_lang::span::Span;

/// The transformed, optimized copy of `module`, or `None` when the
/// optimizer refuses it (an input that does not validate).
pub fn transform(module: &Module) -> Option<Module> {
    let mut m = module.clone();
    let shader = m.shader?;
    let lobe_primitives: usize =
        m.functions.iter().map(|(_, f)| f.expressions.iter().filter(|(_, e)| is_phase(e)).count()).sum();
    let single_lobe = lobe_primitives <= 1 && {
        let f = &m.functions[shader];
        let mut in_loops = Vec::new();
        loop_emits(&f.body, false, &mut in_loops);
        !in_loops.iter().any(|h| f.expressions.iter().any(|(x, e)| x == *h && is_phase(e)))
            && m.functions.iter().all(|(h, g)| h == shader || !g.expressions.iter().any(|(_, e)| is_phase(e)))
    };
    let handles: Vec<Handle<Function>> = m.functions.iter().map(|(h, _)| h).collect();
    for h in handles {
        let f = &mut m.functions[h];
        let exprs: Vec<Handle<Expression>> = f.expressions.iter().map(|(x, _)| x).collect();
        let mut nulled = false;
        for x in exprs {
            let e = &mut f.expressions[x];
            match e {
                Expression::Closure {
                    kind: ClosureKind::Emission | ClosureKind::Diffuse | ClosureKind::Transparent,
                    ..
                } => {
                    *e = Expression::Literal(Literal::NullClosure);
                    nulled = true;
                }
                Expression::Closure {
                    kind:
                        ClosureKind::HenyeyGreenstein
                        | ClosureKind::Rayleigh
                        | ClosureKind::Draine
                        | ClosureKind::FournierForand,
                    ..
                } if single_lobe => {
                    *e = Expression::Closure { kind: ClosureKind::Isotropic, args: Vec::new() };
                }
                _ => {}
            }
        }
        if nulled {
            let ex = std::mem::take(&mut f.body);
            f.body = split_emits(f, ex);
            for i in 0..f.arguments.len() {
                if let Some(d) = f.arguments[i].default.take() {
                    f.arguments[i].default = Some(split_emits(f, d));
                }
            }
        }
    }
    outputs_to_locals(&mut m.functions[shader]);
    let stats = nimbus_lang::opt::optimize(&mut m);
    (!stats.input_invalid).then_some(m)
}

fn is_phase(e: &Expression) -> bool {
    matches!(
        e,
        Expression::Closure {
            kind: ClosureKind::HenyeyGreenstein
                | ClosureKind::Isotropic
                | ClosureKind::AnisotropicVdf
                | ClosureKind::Rayleigh
                | ClosureKind::Draine
                | ClosureKind::FournierForand
                | ClosureKind::MediumVdf,
            ..
        }
    )
}

/// Handles emitted inside loops (at any depth).
fn loop_emits(b: &Block, in_loop: bool, out: &mut Vec<Handle<Expression>>) {
    for s in &b.stmts {
        match s {
            Statement::Emit(r) if in_loop => out.extend(r.iter()),
            Statement::Block(b) => loop_emits(b, in_loop, out),
            Statement::If { accept, reject, .. } => {
                loop_emits(accept, in_loop, out);
                loop_emits(reject, in_loop, out);
            }
            Statement::Loop { body, continuing, .. } => {
                loop_emits(body, true, out);
                loop_emits(continuing, true, out);
            }
            _ => {}
        }
    }
}

/// `Emit` ranges never cover literals: split them around the expressions
/// that became one.
fn split_emits(f: &Function, b: Block) -> Block {
    let mut out = Block::new();
    for (s, span) in b.stmts.into_iter().zip(b.spans) {
        let s = match s {
            Statement::Emit(r) => {
                let mut start = None;
                for h in r.iter() {
                    let lit = matches!(f.expressions[h], Expression::Literal(_));
                    match (lit, start) {
                        (false, None) => start = Some(h.index()),
                        (true, Some(s0)) => {
                            out.push(Statement::Emit(Range::from_indices(s0, h.index())), span);
                            start = None;
                        }
                        _ => {}
                    }
                }
                if let Some(s0) = start {
                    out.push(
                        Statement::Emit(Range::from_indices(
                            s0,
                            r.iter().last().map_or(s0, |h| h.index() + 1),
                        )),
                        span,
                    );
                }
                continue;
            }
            Statement::Block(b) => Statement::Block(split_emits(f, b)),
            Statement::If { condition, accept, reject } => {
                Statement::If { condition, accept: split_emits(f, accept), reject: split_emits(f, reject) }
            }
            Statement::Loop { body, continuing, break_if } => Statement::Loop {
                body: split_emits(f, body),
                continuing: split_emits(f, continuing),
                break_if,
            },
            other => other,
        };
        out.push(s, span);
    }
    out
}

/// Every expression handle a block mentions (statement operands, emitted
/// expressions and their operands), recursively.
fn mentioned(f: &Function, b: &Block, out: &mut Vec<Handle<Expression>>) {
    for s in &b.stmts {
        match s {
            Statement::Emit(r) => {
                for h in r.iter() {
                    out.push(h);
                    out.extend(f.expressions[h].operands());
                }
            }
            Statement::Store { pointer, value } => out.extend([*pointer, *value]),
            Statement::Call { arguments, .. } | Statement::CallBuiltin { arguments, .. } => {
                out.extend(arguments.iter().copied())
            }
            Statement::Return { value } => out.extend(value.iter().copied()),
            Statement::Block(b) => mentioned(f, b, out),
            Statement::If { condition, accept, reject } => {
                out.push(*condition);
                mentioned(f, accept, out);
                mentioned(f, reject, out);
            }
            Statement::Loop { body, continuing, break_if } => {
                mentioned(f, body, out);
                mentioned(f, continuing, out);
                out.extend(break_if.iter().copied());
            }
            _ => {}
        }
    }
}

/// Redirects the body's uses of each output parameter to a fresh local
/// initialised from it (see the module docs). Parameter nodes that default
/// code mentions stay, so defaults still initialise the parameter.
fn outputs_to_locals(f: &mut Function) {
    let mut keep = Vec::new();
    for a in &f.arguments {
        if let Some(d) = &a.default {
            mentioned(f, d, &mut keep);
        }
    }
    // Access chains in default code reach parameters through their bases.
    let mut i = 0;
    while i < keep.len() {
        let h = keep[i];
        if h.index() < f.expressions.len() {
            keep.extend(f.expressions[h].operands());
        }
        i += 1;
    }
    let mut prologue = Block::new();
    for (i, arg) in f.arguments.clone().iter().enumerate() {
        if !arg.is_output {
            continue;
        }
        let local = f.locals.append(
            LocalVariable { name: format!("{}.ext", arg.name), ty: arg.ty, span: Span::DUMMY },
            Span::DUMMY,
        );
        let nodes: Vec<Handle<Expression>> = f
            .expressions
            .iter()
            .filter(|(h, e)| matches!(e, Expression::Argument(k) if *k as usize == i) && !keep.contains(h))
            .map(|(h, _)| h)
            .collect();
        if nodes.is_empty() {
            continue;
        }
        for h in nodes {
            f.expressions[h] = Expression::Local(local);
        }
        let p = f.add_expr(Expression::Argument(i as u32), arg.ty, Span::DUMMY);
        let v = f.add_expr(Expression::Load { pointer: p }, arg.ty, Span::DUMMY);
        let l = f.add_expr(Expression::Local(local), arg.ty, Span::DUMMY);
        prologue.push(Statement::Emit(Range::new_inclusive(v, v)), Span::DUMMY);
        prologue.push(Statement::Store { pointer: l, value: v }, Span::DUMMY);
    }
    let body = std::mem::take(&mut f.body);
    for (s, span) in body.stmts.into_iter().zip(body.spans) {
        prologue.push(s, span);
    }
    f.body = prologue;
}
