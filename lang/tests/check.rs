//! Checker and lowering: each construct is checked from source text and
//! the lowered IR's shape and types are asserted.

use nimbus_lang::ast::ShaderKind;
use nimbus_lang::check::check;
use nimbus_lang::ir::{self, BinaryOp, ClosureKind, Expression, Function, Literal, Module, Statement};
use nimbus_lang::parser::{FrontEndOptions, parse_str};
use nimbus_lang::report;
use nimbus_lang::span::SourceMap;
use nimbus_lang::types::Type;

/// Parses and checks `src`; panics with the rendered diagnostics on error.
fn lower(src: &str) -> Module {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, "test.osl", src, &FrontEndOptions::default());
    let unit = unit.unwrap_or_else(|| panic!("parse failed:\n{}", report::render(&diags, &sm, false)));
    let (m, diags) = check(&unit);
    m.unwrap_or_else(|| panic!("check failed:\n{}", report::render(&diags, &sm, false)))
}

/// The rendered errors of a unit that must fail to check.
fn errors(src: &str) -> String {
    let mut sm = SourceMap::new();
    let (unit, diags) = parse_str(&mut sm, "test.osl", src, &FrontEndOptions::default());
    let unit = unit.unwrap_or_else(|| panic!("parse failed:\n{}", report::render(&diags, &sm, false)));
    let (m, diags) = check(&unit);
    assert!(m.is_none(), "expected errors, got a module");
    report::render(&diags, &sm, false)
}

fn shader(m: &Module) -> &Function {
    &m.functions[m.shader.expect("no shader")]
}

/// Every statement of a block tree, depth first.
fn walk<'a>(b: &'a ir::Block, out: &mut Vec<&'a Statement>) {
    for s in &b.stmts {
        out.push(s);
        match s {
            Statement::Block(b) => walk(b, out),
            Statement::If { accept, reject, .. } => {
                walk(accept, out);
                walk(reject, out);
            }
            Statement::Loop { body, continuing, .. } => {
                walk(body, out);
                walk(continuing, out);
            }
            _ => {}
        }
    }
}

fn stmts(f: &Function) -> Vec<&Statement> {
    let mut v = Vec::new();
    walk(&f.body, &mut v);
    v
}

/// Checks the emitter invariant: every value expression is in exactly one
/// Emit, never-emitted expressions in none, and operands precede users.
fn assert_well_formed(f: &Function) {
    assert_eq!(f.expr_types.len(), f.expressions.len());
    let mut count = vec![0u32; f.expressions.len()];
    let mut all = stmts(f);
    let mut defaults = Vec::new();
    for a in &f.arguments {
        if let Some(b) = &a.default {
            walk(b, &mut defaults);
        }
    }
    all.extend(defaults);
    for s in all {
        if let Statement::Emit(r) = s {
            for h in r.iter() {
                count[h.index()] += 1;
            }
        }
    }
    for (h, e) in f.expressions.iter() {
        let is_ptr_chain = is_pointer(f, h);
        if e.needs_no_emit() || is_ptr_chain {
            assert_eq!(count[h.index()], 0, "{h:?} {e:?} must not be emitted");
        } else {
            assert_eq!(count[h.index()], 1, "{h:?} {e:?} must be emitted once");
        }
        for op in operands(e) {
            assert!(op < h, "{h:?} uses later {op:?}");
        }
    }
}

fn is_pointer(f: &Function, h: ir::Handle<Expression>) -> bool {
    match &f.expressions[h] {
        Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => true,
        Expression::Access { base, .. }
        | Expression::AccessIndex { base, .. }
        | Expression::AccessMatrix { base, .. } => is_pointer(f, *base),
        _ => false,
    }
}

fn operands(e: &Expression) -> Vec<ir::Handle<Expression>> {
    match e {
        Expression::Access { base, index } => vec![*base, *index],
        Expression::AccessIndex { base, .. } => vec![*base],
        Expression::AccessMatrix { base, row, col } => vec![*base, *row, *col],
        Expression::Load { pointer } => vec![*pointer],
        Expression::Unary { operand, .. } => vec![*operand],
        Expression::Binary { left, right, .. } => vec![*left, *right],
        Expression::Select { condition, accept, reject } => vec![*condition, *accept, *reject],
        Expression::Convert { operand, .. } => vec![*operand],
        Expression::Compose { components } => components.clone(),
        Expression::Builtin { args, .. } => args.clone(),
        Expression::Closure { args, .. } => args.clone(),
        Expression::ClosureMul { closure, weight } => vec![*closure, *weight],
        Expression::ClosureAdd { left, right } => vec![*left, *right],
        _ => vec![],
    }
}

fn all_well_formed(m: &Module) {
    for (_, f) in m.functions.iter() {
        assert_well_formed(f);
    }
}

#[test]
fn smoke_volume_shader() {
    let m = lower(
        r#"
volume fog(float density = 1 [[ string help = "d", float min = 0 ]], color albedo = color(0.8, 0.8, 0.9))
{
    float d = density * noise(P * 2.0);
    Ci = d * albedo * isotropic() + d * absorption();
}
"#,
    );
    all_well_formed(&m);
    let f = shader(&m);
    assert_eq!(f.kind, ir::FunctionKind::Shader(ShaderKind::Volume));
    assert_eq!(f.arguments.len(), 2);
    assert_eq!(f.arguments[0].default_value, Some(Literal::Float(1.0)));
    assert_eq!(f.arguments[0].metadata[1].value, Literal::Float(0.0));
    assert_eq!(f.arguments[1].default_value, Some(Literal::Triple([0.8, 0.8, 0.9])));
    let _ = (BinaryOp::Add, ClosureKind::Emission, Type::FLOAT, errors);
}
