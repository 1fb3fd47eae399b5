//! Calls: user functions, builtins, closures, struct and type
//! constructors; OSL's overload resolution.
//!
//! Resolution: the arguments are typed first (without an expected type).
//! Every candidate of the right arity is scored by the sum, over its
//! arguments, of the rank of the implicit conversion needed
//! ([`conv::Rank`]: exact > int->float > triple relabel > splat); a
//! candidate needing a conversion that does not exist is out. The best
//! score wins. A tie is broken by the type the context expects for the
//! result (OSL's return-type polymorphism, e.g. `color c = noise(P)`);
//! a remaining tie between builtins takes the first listed overload (the
//! table lists the preferred forms first, `float` results before triples),
//! and between user functions it is an error that lists the candidates.
//! User functions are tried before builtins of the same name: a user
//! overload that matches hides the builtins (OSL lets shaders override
//! library functions).

use super::UserFn;
use super::conv::{self, Rank};
use super::func::{Binding, Lower, Val};
use crate::ast::{self, Expr, ExprKind};
use crate::builtins::{self, BuiltinRef, Purity, TABLE};
use crate::diagnostics::Diagnostic;
use crate::ir::{self, Expression, Literal};
use crate::span::Span;
use crate::types::{BaseType, Type};

const GENTYPES: [BaseType; 5] =
    [BaseType::Float, BaseType::Color, BaseType::Point, BaseType::Vector, BaseType::Normal];

/// One parameter slot of a concrete candidate.
#[derive(Copy, Clone, Debug, PartialEq)]
enum Slot {
    Exact(Type),
    /// `X[]`: any length.
    AnyArray(BaseType),
    /// `?`: any type as is.
    Any,
}

#[derive(Clone, Debug)]
struct Cand {
    params: Vec<(Slot, bool)>,
    variadic: Option<Slot>,
    ret: Type,
}

fn parse_slot(p: &str, t: BaseType) -> Option<Slot> {
    if p == "?" {
        return Some(Slot::Any);
    }
    if let Some(e) = p.strip_suffix("[]") {
        let b = if e == "T" { t } else { BaseType::from_name(e)? };
        return Some(Slot::AnyArray(b));
    }
    let b = if p == "T" { t } else { BaseType::from_name(p)? };
    Some(Slot::Exact(Type::scalar(b)))
}

/// The concrete candidates of one overload pattern.
fn expand(ov: &builtins::Overload) -> Vec<Cand> {
    let generic = ov.ret == "T" || ov.params.iter().any(|p| p.contains('T'));
    let ts: &[BaseType] = if generic { &GENTYPES } else { &GENTYPES[..1] };
    let mut out = Vec::new();
    for &t in ts {
        let mut params = Vec::new();
        let mut variadic = None;
        let mut ok = true;
        for p in ov.params {
            let (p, is_out) = match p.strip_prefix("out ") {
                Some(r) => (r, true),
                None => (*p, false),
            };
            if let Some(v) = p.strip_suffix("...") {
                variadic = parse_slot(v, t);
                ok &= variadic.is_some();
            } else if let Some(s) = parse_slot(p, t) {
                params.push((s, is_out));
            } else {
                ok = false;
            }
        }
        let ret =
            if ov.ret == "T" { Some(Type::scalar(t)) } else { BaseType::from_name(ov.ret).map(Type::scalar) };
        if let (true, Some(ret)) = (ok, ret) {
            out.push(Cand { params, variadic, ret });
        }
    }
    out
}

fn slot_rank(slot: Slot, arg: Type) -> Option<Rank> {
    match slot {
        Slot::Any => (arg.base != BaseType::Void).then_some(Rank::Exact),
        Slot::Exact(t) => conv::rank(arg, t),
        Slot::AnyArray(b) => {
            arg.array?;
            (arg.base == b).then_some(Rank::Exact)
        }
    }
}

/// `zeros[i]`: argument `i` is the literal `0`, which may stand for the
/// empty closure.
fn score(c: &Cand, args: &[Val], zeros: &[bool]) -> Option<u32> {
    if args.len() < c.params.len() || (c.variadic.is_none() && args.len() != c.params.len()) {
        return None;
    }
    let mut s = 0;
    for (i, a) in args.iter().enumerate() {
        let (slot, is_out) = match c.params.get(i) {
            Some(p) => *p,
            None => (c.variadic?, false),
        };
        if a.ty.base == BaseType::Void || (a.ty.base == BaseType::Closure && slot == Slot::Any) {
            return None;
        }
        if zeros[i] && slot == Slot::Exact(Type::CLOSURE) && !is_out {
            s += Rank::Splat as u32;
            continue;
        }
        let r = slot_rank(slot, a.ty)?;
        if is_out && r < Rank::Relabel {
            return None;
        }
        s += r as u32;
    }
    Some(s)
}

fn arity_ok(c: &Cand, n: usize) -> bool {
    if c.variadic.is_some() { n >= c.params.len() } else { n == c.params.len() }
}

fn arg_list(lw: &Lower<'_, '_>, args: &[Val]) -> String {
    let ts: Vec<String> = args.iter().map(|a| lw.tname(a.ty)).collect();
    format!("({})", ts.join(", "))
}

fn pattern_sig(name: &str, ov: &builtins::Overload) -> String {
    format!("{} {name}({})", ov.ret, ov.params.join(", "))
}

/// How a prototype of a builtin relates to Nimbus's builtin of that name.
pub(crate) enum DeclMatch {
    /// An overload has these parameters and this result.
    Binds,
    /// An overload has these parameters but another result (the found
    /// result, and the signatures of the builtin).
    WrongResult(Type, Vec<String>),
    /// No builtin or closure of that name has these parameters.
    Missing,
}

/// Matches a prototype (`params`, `ret`) against the builtin or closure
/// `name`: each declared parameter must be exactly the overload's slot
/// (an array for `X[]` of any length, anything for `?`), with the same
/// `output`-ness.
pub(crate) fn builtin_declaration(name: &str, params: &[super::ParamSig], ret: Type) -> DeclMatch {
    if let Some((_, _, ps)) = builtins::CLOSURES.iter().find(|(n, _, _)| *n == name) {
        let same = ps.len() == params.len()
            && ps
                .iter()
                .zip(params)
                .all(|(p, d)| !d.is_output && BaseType::from_name(p).map(Type::scalar) == Some(d.ty));
        return match (same, ret == Type::CLOSURE) {
            (true, true) => DeclMatch::Binds,
            (true, false) => DeclMatch::WrongResult(
                Type::CLOSURE,
                vec![format!("closure color {name}({})", ps.join(", "))],
            ),
            (false, _) => DeclMatch::Missing,
        };
    }
    if let Some(q) = builtins::renderer_query(name) {
        let same = q.params.len() == params.len()
            && q.params
                .iter()
                .zip(params)
                .all(|(p, d)| !d.is_output && BaseType::from_name(p).map(Type::scalar) == Some(d.ty));
        let r = BaseType::from_name(q.ret).map(Type::scalar).unwrap_or(Type::INT);
        return match (same, r == ret) {
            (true, true) => DeclMatch::Binds,
            (true, false) => {
                DeclMatch::WrongResult(r, vec![format!("{} {name}({})", q.ret, q.params.join(", "))])
            }
            (false, _) => DeclMatch::Missing,
        };
    }
    let Some(b) = builtins::lookup(name) else { return DeclMatch::Missing };
    let entry = &TABLE[b as usize];
    let slot_ok = |(slot, out): &(Slot, bool), d: &super::ParamSig| {
        *out == d.is_output
            && match slot {
                Slot::Any => true,
                Slot::Exact(t) => !d.ty.is_array() && d.ty == *t,
                Slot::AnyArray(b) => d.ty.is_array() && d.ty.base == *b,
            }
    };
    // The results of the overloads with these parameters.
    let mut others: Vec<Type> = Vec::new();
    for ov in entry.overloads {
        for c in expand(ov) {
            if c.variadic.is_some()
                || c.params.len() != params.len()
                || !c.params.iter().zip(params).all(|(s, d)| slot_ok(s, d))
            {
                continue;
            }
            if c.ret == ret {
                return DeclMatch::Binds;
            }
            if !others.contains(&c.ret) {
                others.push(c.ret);
            }
        }
    }
    let Some(&first) = others.first() else { return DeclMatch::Missing };
    let ps: Vec<String> = params
        .iter()
        .map(|p| {
            let t = if p.unsized_array { format!("{}[]", p.ty.element()) } else { p.ty.to_string() };
            if p.is_output { format!("output {t}") } else { t }
        })
        .collect();
    DeclMatch::WrongResult(first, others.iter().map(|r| format!("{r} {name}({})", ps.join(", "))).collect())
}

impl Lower<'_, '_> {
    pub fn call(
        &mut self,
        callee: &ast::Ident,
        args: &[Expr],
        expected: Option<Type>,
        span: Span,
    ) -> Option<Val> {
        let name = callee.name.as_str();
        if let Some(help) = builtins::unsupported(name) {
            self.error(
                Diagnostic::error(format!("`{name}` is not supported in Nimbus volume shaders"), callee.span)
                    .with_label_text("unsupported OSL feature")
                    .with_help(help),
            );
            return None;
        }
        if name == "exit" && args.is_empty() && self.lookup(name).is_none() {
            if self.ctx == super::func::Ctx::User {
                self.error(
                    Diagnostic::error("`exit()` is only supported in the shader body", span)
                        .with_help("return a flag from the function and `return` from the shader"),
                );
                return None;
            }
            self.push(ir::Statement::Return { value: None }, span);
            return Some(self.void_val());
        }
        if let Some((_, kind, ps)) = builtins::CLOSURES.iter().find(|(n, _, _)| *n == name)
            && !self.ck.funcs.get(name).is_some_and(|os| os.iter().any(|o| o.params.len() == args.len()))
        {
            return self.closure_call(name, *kind, ps, args, span);
        }
        // A function named like a struct is called when it has an overload
        // of this arity (OSL-style helpers such as `matrix33(float m00,
        // ...)` beside `struct matrix33`); otherwise this constructs.
        if let Some((id, _)) = self.ck.structs.get(name).copied()
            && !self.ck.funcs.get(name).is_some_and(|os| os.iter().any(|o| o.params.len() == args.len()))
        {
            return self.struct_ctor(id, args, span);
        }
        if name == "arraylength" && args.len() == 1 {
            let v = self.expr(&args[0])?;
            let Some(n) = v.ty.array else {
                let t = self.tname(v.ty);
                self.error(
                    Diagnostic::error(format!("`arraylength` needs an array, found `{t}`"), args[0].span)
                        .with_label_text(format!("`{t}`")),
                );
                return None;
            };
            return Some(self.literal(Literal::Int(n as i32), Type::INT, span));
        }
        if name == "isconnected" && args.len() == 1 {
            return self.isconnected(&args[0], span);
        }
        let user: Vec<UserFn> = self.ck.funcs.get(name).cloned().unwrap_or_default();
        let bi = builtins::lookup(name);
        if user.is_empty()
            && bi.is_none()
            && let Some(q) = builtins::renderer_query(name)
        {
            return self.renderer_query(q, args, span);
        }
        if user.is_empty()
            && bi.is_none()
            && let Some(decls) = self.ck.missing.get(name).cloned()
        {
            let mut d = Diagnostic::error(
                format!("`{name}` is declared but Nimbus does not implement it"),
                callee.span,
            )
            .with_label_text("called here");
            for (sp, sig) in decls {
                d = d
                    .with_secondary(sp, "declared here, without a body")
                    .with_note(format!("declared: {sig}"));
            }
            self.error(d.with_help(
                "a declaration without a body binds to a Nimbus builtin or to a function defined later in the file; define the function to use it",
            ));
            for a in args {
                let _ = self.expr(a);
            }
            return None;
        }
        if user.is_empty() && bi.is_none() {
            let d = Diagnostic::error(format!("cannot find function `{name}`"), callee.span)
                .with_label_text("not a builtin or a function defined before this point");
            let close = {
                let mut cands: Vec<&str> = TABLE.iter().map(|b| b.name).collect();
                cands.extend(builtins::CLOSURES.iter().map(|c| c.0));
                cands.extend(self.ck.funcs.keys().map(|k| k.as_str()));
                cands.sort();
                let limit = if name.chars().count() <= 4 { 1 } else { 2 };
                cands
                    .into_iter()
                    .map(|c| (crate::diagnostics::edit_distance(name, c), c))
                    .filter(|(d, _)| *d <= limit)
                    .min_by_key(|(d, _)| *d)
                    .map(|(_, c)| c.to_string())
            };
            let d = if self.lookup(name).is_some() {
                d.with_help(format!("`{name}` is a variable, not a function"))
            } else if let Some(c) = close {
                d.with_help(format!("a function that exists: `{c}`"))
            } else {
                d.with_help("functions must be defined before they are called")
            };
            self.error(d);
            for a in args {
                let _ = self.expr(a);
            }
            return None;
        }
        let mut vals = Vec::new();
        let mut ok = true;
        for a in args {
            match self.expr(a) {
                Some(v) => vals.push(v),
                None => ok = false,
            }
        }
        if !ok {
            return None;
        }
        let zeros: Vec<bool> = args.iter().map(|a| matches!(a.kind, ExprKind::IntLit(0))).collect();
        if !user.is_empty() {
            let cands: Vec<Cand> = user.iter().map(user_cand).collect();
            let scored: Vec<(usize, u32)> = cands
                .iter()
                .enumerate()
                .filter_map(|(i, c)| score(c, &vals, &zeros).map(|s| (i, s)))
                .collect();
            if !scored.is_empty() || bi.is_none() {
                let pick = self.pick(&cands, scored, expected, false);
                return match pick {
                    Pick::One(i) => self.user_call(&user[i], args, vals, span),
                    Pick::None => {
                        let sigs: Vec<String> = user.iter().map(|u| u.signature(&self.ck.module)).collect();
                        self.no_match(name, &cands, &sigs, args, &vals, callee.span, span);
                        None
                    }
                    Pick::Ambiguous(is) => {
                        let d = self.ambiguous_user(name, &vals, &user, &is, span, "ambiguous call");
                        self.error(d.with_help("convert the arguments explicitly to choose one"));
                        None
                    }
                };
            }
        }
        let b = bi?;
        let entry = &TABLE[b as usize];
        let mut cands = Vec::new();
        let mut owner = Vec::new();
        for (oi, ov) in entry.overloads.iter().enumerate() {
            for c in expand(ov) {
                cands.push(c);
                owner.push(oi);
            }
        }
        let scored: Vec<(usize, u32)> =
            cands.iter().enumerate().filter_map(|(i, c)| score(c, &vals, &zeros).map(|s| (i, s))).collect();
        match self.pick(&cands, scored, expected, true) {
            Pick::One(i) => {
                let r = BuiltinRef { builtin: b, overload: owner[i] as u16 };
                self.builtin_call(r, &cands[i], args, vals, entry.purity, span)
            }
            _ => {
                let sigs: Vec<String> = entry.overloads.iter().map(|o| pattern_sig(name, o)).collect();
                self.no_match(name, &cands, &sigs, args, &vals, callee.span, span);
                // Overloads a prototype declared but Nimbus lacks.
                if let Some(decls) = self.ck.missing.get(name).cloned()
                    && let Some(mut d) = self.ck.diags.pop()
                {
                    for (sp, sig) in decls {
                        d = d
                            .with_secondary(sp, "declared here, but Nimbus has no such overload")
                            .with_note(format!("declared: {sig}"));
                    }
                    self.error(d);
                }
                None
            }
        }
    }

    pub fn void_val(&self) -> Val {
        Val { h: ir::Handle::from_index(0), ty: Type::VOID, ptr: false }
    }

    fn pick(
        &mut self,
        cands: &[Cand],
        scored: Vec<(usize, u32)>,
        expected: Option<Type>,
        builtin: bool,
    ) -> Pick {
        let Some(best) = scored.iter().map(|s| s.1).max() else { return Pick::None };
        let mut tied: Vec<usize> = scored.iter().filter(|s| s.1 == best).map(|s| s.0).collect();
        if tied.len() > 1
            && let Some(e) = expected
        {
            let exact: Vec<usize> = tied.iter().copied().filter(|&i| cands[i].ret == e).collect();
            if !exact.is_empty() {
                tied = exact;
            } else {
                let conv: Vec<usize> =
                    tied.iter().copied().filter(|&i| conv::assignable(cands[i].ret, e)).collect();
                if !conv.is_empty() {
                    tied = conv;
                }
            }
        }
        if tied.len() == 1 || (builtin && !tied.is_empty()) {
            Pick::One(tied[0])
        } else {
            Pick::Ambiguous(tied)
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn no_match(
        &mut self,
        name: &str,
        cands: &[Cand],
        sigs: &[String],
        args: &[Expr],
        vals: &[Val],
        cs: Span,
        span: Span,
    ) {
        let n = vals.len();
        if !cands.iter().any(|c| arity_ok(c, n)) {
            let mut counts: Vec<usize> = cands.iter().map(|c| c.params.len()).collect();
            counts.sort();
            counts.dedup();
            let takes = counts.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(" or ");
            let s = if counts == [1] { "" } else { "s" };
            let mut d = Diagnostic::error(
                format!(
                    "`{name}` takes {takes} argument{s} but {n} {} given",
                    if n == 1 { "was" } else { "were" }
                ),
                span,
            )
            .with_label_text("wrong number of arguments");
            for s in sigs {
                d = d.with_note(format!("candidate: {s}"));
            }
            self.error(gentype_note(d, sigs));
            return;
        }
        if let Some(i) = vals.iter().position(|v| v.ty.base == BaseType::Closure) {
            self.error(
                Diagnostic::error(format!("a closure cannot be passed to `{name}`"), args[i].span)
                    .with_label_text("`closure color` argument")
                    .with_help("closures can only be scaled, added, and assigned to closure variables, `Ci` or closure outputs"),
            );
            return;
        }
        let al = arg_list(self, vals);
        let mut d =
            Diagnostic::error(format!("no overload of `{name}` matches the argument types {al}"), span)
                .with_label_text("no matching overload");
        let _ = cs;
        for s in sigs {
            d = d.with_note(format!("candidate: {s}"));
        }
        self.error(gentype_note(d, sigs));
    }

    /// Lowers the arguments of a resolved call: values converted to the
    /// slot types, pointers for outputs (checked writable).
    fn call_args(
        &mut self,
        c: &Cand,
        args: &[Expr],
        vals: Vec<Val>,
        fname: &str,
    ) -> Option<Vec<ir::Handle<Expression>>> {
        let mut out = Vec::new();
        let mut ok = true;
        for (i, (a, v)) in args.iter().zip(vals).enumerate() {
            let (slot, is_out) = match c.params.get(i) {
                Some(p) => *p,
                None => (c.variadic.unwrap_or(Slot::Any), false),
            };
            if is_out {
                if let Some(d) = self.read_only_arg(a, fname, i) {
                    self.error(d);
                    ok = false;
                    continue;
                }
                if !v.ptr {
                    self.error(
                        Diagnostic::error(
                            format!("argument {} of `{fname}` is an output and must be a variable", i + 1),
                            a.span,
                        )
                        .with_label_text("not assignable")
                        .with_help("pass a variable, array element or component to receive the result"),
                    );
                    ok = false;
                    continue;
                }
                out.push(v.h);
                continue;
            }
            let v = self.load(v, a.span);
            let v = match slot {
                Slot::Exact(t) if t == Type::CLOSURE && v.ty == Type::INT => {
                    self.literal(Literal::NullClosure, Type::CLOSURE, a.span)
                }
                Slot::Exact(t) => self.convert(v, t, a.span),
                _ => v,
            };
            out.push(v.h);
        }
        if ok { Some(out) } else { None }
    }

    fn read_only_arg(&mut self, a: &Expr, fname: &str, i: usize) -> Option<Diagnostic> {
        let mut root = a;
        while let ExprKind::Index { base, .. } | ExprKind::Field { base, .. } = &root.kind {
            root = base;
        }
        let ExprKind::Ident(n) = &root.kind else { return None };
        let ro = match self.lookup(n) {
            Some(Binding::Arg { writable, .. }) => !writable,
            Some(_) => false,
            None => ir::Global::from_name(n).is_some_and(|g| !g.is_writable()),
        };
        ro.then(|| {
            Diagnostic::error(
                format!("argument {} of `{fname}` is an output, but `{n}` is read-only", i + 1),
                a.span,
            )
            .with_label_text("cannot be written")
            .with_help("pass a local variable and copy it afterwards")
        })
    }

    fn user_call(&mut self, uf: &UserFn, args: &[Expr], vals: Vec<Val>, span: Span) -> Option<Val> {
        if self.ck.in_progress.contains(&uf.decl) {
            self.error(
                Diagnostic::error(format!("`{}` calls itself: recursion is not supported", uf.name), span)
                    .with_label_text("recursive call")
                    .with_secondary(uf.span, "in this function")
                    .with_help("Nimbus shaders (like OSL shaders on GPUs) cannot recurse; use a loop"),
            );
            return None;
        }
        let lens = instance_lens(uf, &vals);
        // Build concrete slots for this instance.
        let c = Cand {
            params: uf
                .params
                .iter()
                .zip(&vals)
                .map(|(p, v)| {
                    let t = if p.unsized_array { Type { base: p.ty.base, array: v.ty.array } } else { p.ty };
                    (Slot::Exact(t), p.is_output)
                })
                .collect(),
            variadic: None,
            ret: uf.ret,
        };
        let hargs = self.call_args(&c, args, vals, &uf.name)?;
        self.emit_user_call(uf, &lens, hargs, span)
    }

    /// Calls the instance of `uf` for array lengths `lens` with the
    /// lowered arguments `hargs`: its result value, or void.
    fn emit_user_call(
        &mut self,
        uf: &UserFn,
        lens: &[u32],
        hargs: Vec<ir::Handle<Expression>>,
        span: Span,
    ) -> Option<Val> {
        let f = self.ck.instantiate(uf, lens)?;
        self.flush();
        let result = if uf.ret != Type::VOID {
            Some(self.add(Expression::CallResult, uf.ret, span, false))
        } else {
            None
        };
        self.push(ir::Statement::Call { function: f, arguments: hargs, result }, span);
        Some(match result {
            Some(h) => Val { h, ty: uf.ret, ptr: false },
            None => self.void_val(),
        })
    }

    /// Overload resolution among the user functions `name` for already
    /// lowered argument values (operator functions). `None` when no
    /// overload matches (or there is none); `Some(None)` when the call is
    /// ambiguous (reported).
    pub fn resolve_user_values(&mut self, name: &str, vals: &[Val], span: Span) -> Option<Option<UserFn>> {
        let user: Vec<UserFn> = self.ck.funcs.get(name).cloned().unwrap_or_default();
        let user: Vec<UserFn> = user.into_iter().filter(|u| u.params.iter().all(|p| !p.is_output)).collect();
        let cands: Vec<Cand> = user.iter().map(user_cand).collect();
        let zeros = vec![false; vals.len()];
        let scored: Vec<(usize, u32)> =
            cands.iter().enumerate().filter_map(|(i, c)| score(c, vals, &zeros).map(|s| (i, s))).collect();
        match self.pick(&cands, scored, None, false) {
            Pick::One(i) => Some(Some(user[i].clone())),
            Pick::None => None,
            Pick::Ambiguous(is) => {
                let d = self.ambiguous_user(name, vals, &user, &is, span, "ambiguous operator");
                self.error(d);
                Some(None)
            }
        }
    }

    /// The error for a call of `name` on `vals` that user functions
    /// `user[is]` match equally well, naming each candidate.
    fn ambiguous_user(
        &mut self,
        name: &str,
        vals: &[Val],
        user: &[UserFn],
        is: &[usize],
        span: Span,
        label: &str,
    ) -> Diagnostic {
        let al = arg_list(self, vals);
        let mut d =
            Diagnostic::error(format!("call to `{name}` with argument types {al} is ambiguous"), span)
                .with_label_text(label);
        for &i in is {
            d = d
                .with_secondary(user[i].span, "candidate")
                .with_note(format!("candidate: {}", user[i].signature(&self.ck.module)));
        }
        d
    }

    /// A call of a resolved user function on values (no output
    /// parameters): converts each value to its parameter's type.
    pub fn user_call_values(
        &mut self,
        uf: &UserFn,
        vals: Vec<Val>,
        spans: &[Span],
        span: Span,
    ) -> Option<Val> {
        if self.ck.in_progress.contains(&uf.decl) {
            self.error(
                Diagnostic::error(format!("`{}` calls itself: recursion is not supported", uf.name), span)
                    .with_label_text("recursive call")
                    .with_secondary(uf.span, "in this function"),
            );
            return None;
        }
        let lens = instance_lens(uf, &vals);
        let mut hargs = Vec::new();
        for ((p, v), sp) in uf.params.iter().zip(vals).zip(spans) {
            let t = if p.unsized_array { Type { base: p.ty.base, array: v.ty.array } } else { p.ty };
            hargs.push(self.convert(v, t, *sp).h);
        }
        self.emit_user_call(uf, &lens, hargs, span)
    }

    fn builtin_call(
        &mut self,
        r: BuiltinRef,
        c: &Cand,
        args: &[Expr],
        vals: Vec<Val>,
        purity: Purity,
        span: Span,
    ) -> Option<Val> {
        if matches!(r.name(), "spline" | "splineinverse")
            && let Some(a) = args.first()
            && let ExprKind::StringLit(name) = &a.kind
            && !builtins::SPLINE_BASES.contains(&name.as_str())
        {
            // OSL silently treats an unknown basis as linear; a typo here
            // would go unnoticed, so say what will happen.
            self.error(
                Diagnostic::warning(format!("unknown spline basis \"{name}\": OSL uses \"linear\""), a.span)
                    .with_label_text("not a spline basis")
                    .with_help("the bases are catmull-rom, bezier, bspline, hermite, linear and constant"),
            );
        }
        let hargs = self.call_args(c, args, vals, r.name())?;
        Some(self.emit_builtin(r, hargs, c.ret, purity, span))
    }

    /// Emits a resolved builtin call: an expression if pure without
    /// outputs, else a `CallBuiltin` statement.
    pub fn emit_builtin(
        &mut self,
        r: BuiltinRef,
        args: Vec<ir::Handle<Expression>>,
        ret: Type,
        purity: Purity,
        span: Span,
    ) -> Val {
        if purity == Purity::Pure && !r.signature().has_output() {
            return self.value(Expression::Builtin { func: r, args }, ret, span);
        }
        self.flush();
        let result =
            if ret != Type::VOID { Some(self.add(Expression::CallResult, ret, span, false)) } else { None };
        self.push(ir::Statement::CallBuiltin { func: r, arguments: args, result }, span);
        match result {
            Some(h) => Val { h, ty: ret, ptr: false },
            None => self.void_val(),
        }
    }
}

/// Explains `T` when a listed builtin signature is generic.
fn gentype_note(d: Diagnostic, sigs: &[String]) -> Diagnostic {
    if sigs.iter().any(|s| s.split(|c: char| !c.is_alphanumeric()).any(|w| w == "T")) {
        d.with_note("`T` is any one of float, color, point, vector, normal")
    } else {
        d
    }
}

enum Pick {
    One(usize),
    None,
    Ambiguous(Vec<usize>),
}

fn user_cand(u: &UserFn) -> Cand {
    Cand {
        params: u
            .params
            .iter()
            .map(|p| {
                (if p.unsized_array { Slot::AnyArray(p.ty.base) } else { Slot::Exact(p.ty) }, p.is_output)
            })
            .collect(),
        variadic: None,
        ret: u.ret,
    }
}

/// The array lengths of `uf`'s unsized array parameters for arguments
/// `vals`: which instance of it a call needs.
fn instance_lens(uf: &UserFn, vals: &[Val]) -> Vec<u32> {
    uf.params
        .iter()
        .zip(vals)
        .filter(|(p, _)| p.unsized_array)
        .map(|(_, v)| v.ty.array.unwrap_or(1))
        .collect()
}
