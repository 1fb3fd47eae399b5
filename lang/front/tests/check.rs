//! Checker and lowering: each construct is checked from source text and
//! the lowered IR's shape and types are asserted.

use nimbus_lang_front::ast::ShaderKind;
use nimbus_lang_front::check::check;
use nimbus_lang_front::ir::{self, BinaryOp, ClosureKind, Expression, Function, Literal, Module, Statement};
use nimbus_lang_front::parser::{FrontEndOptions, parse_str};
use nimbus_lang_front::report;
use nimbus_lang_front::span::SourceMap;
use nimbus_lang_front::types::Type;

/// Parses and checks `src`; panics with the rendered diagnostics on error.
fn lower(src: &str) -> Module {
    let mut sm = SourceMap::new();
    let lib = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib");
    let opts = FrontEndOptions { include_paths: vec![lib], ..Default::default() };
    let (unit, diags) = parse_str(&mut sm, "test.osl", src, &opts);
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
        let is_ptr_chain = nimbus_lang_front::validate::is_pointer_expr(f, h);
        if e.needs_no_emit() || is_ptr_chain {
            assert_eq!(count[h.index()], 0, "{h:?} {e:?} must not be emitted");
        } else {
            assert_eq!(count[h.index()], 1, "{h:?} {e:?} must be emitted once");
        }
        for op in e.operands() {
            assert!(op < h, "{h:?} uses later {op:?}");
        }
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

/// The first expression matching `pred`, with its handle.
fn find(f: &Function, pred: impl Fn(&Expression) -> bool) -> Option<(ir::Handle<Expression>, &Expression)> {
    f.expressions.iter().find(|(_, e)| pred(e))
}

fn count(f: &Function, pred: impl Fn(&Expression) -> bool) -> usize {
    f.expressions.iter().filter(|(_, e)| pred(e)).count()
}

/// The value stored into local `name` by its declaration (first store).
fn stored_into<'a>(f: &'a Function, name: &str) -> &'a Expression {
    let local = f.locals.iter().find(|(_, l)| l.name == name).map(|(h, _)| h).expect("no such local");
    for s in stmts(f) {
        if let Statement::Store { pointer, value } = s
            && f.expressions[*pointer] == Expression::Local(local)
        {
            return &f.expressions[*value];
        }
    }
    panic!("no store into {name}");
}

#[test]
fn shader_library_checks_clean() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("shaders/lib exists") {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("osl") {
            continue;
        }
        let mut sm = SourceMap::new();
        let opts = FrontEndOptions { include_paths: vec![dir.clone()], ..Default::default() };
        let (unit, diags) = nimbus_lang_front::parser::parse_file(&mut sm, &path, &opts);
        let unit = unit.unwrap_or_else(|| panic!("{}", report::render(&diags, &sm, false)));
        let (m, diags) = check(&unit);
        let m = m.unwrap_or_else(|| panic!("{}:\n{}", path.display(), report::render(&diags, &sm, false)));
        all_well_formed(&m);
        assert!(m.shader.is_some(), "{} has no shader", path.display());
        n += 1;
    }
    assert!(n >= 10, "expected the ten library shaders, found {n}");
}

#[test]
fn implicit_conversions_fold_literals_and_convert_values() {
    let m = lower(
        "shader s(float k = 2) { float a = 1; color c = k; int i = 7 / 2; float f = i; vector v = P; }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    assert_eq!(stored_into(f, "a"), &Expression::Literal(Literal::Float(1.0)));
    assert!(matches!(stored_into(f, "c"), Expression::Convert { to, .. } if *to == Type::COLOR));
    // int / int stays an int division (OSL truncates).
    let Expression::Binary { op: BinaryOp::Div, left, .. } = stored_into(f, "i") else { panic!("not a div") };
    assert_eq!(f.expr_type(*left), Type::INT);
    assert!(matches!(stored_into(f, "f"), Expression::Convert { to, .. } if *to == Type::FLOAT));
    // point -> vector relabels.
    assert!(matches!(stored_into(f, "v"), Expression::Convert { to, .. } if *to == Type::VECTOR));
}

#[test]
fn arithmetic_promotes_to_the_wider_operand() {
    let m = lower("shader s(color c = 1) { color d = 2 * c; float x = 1 + 2.5; matrix m = matrix(1) * 2; }");
    let f = shader(&m);
    let Expression::Binary { op: BinaryOp::Mul, left, right } = stored_into(f, "d") else { panic!() };
    assert_eq!((f.expr_type(*left), f.expr_type(*right)), (Type::COLOR, Type::COLOR));
    assert_eq!(f.expressions[*left], Expression::Literal(Literal::Triple([2.0; 3])));
    let Expression::Binary { left, .. } = stored_into(f, "x") else { panic!() };
    assert_eq!(f.expressions[*left], Expression::Literal(Literal::Float(1.0)));
    let Expression::Binary { right, .. } = stored_into(f, "m") else { panic!() };
    assert_eq!(f.expr_type(*right), Type::MATRIX);
}

#[test]
fn component_and_element_writes_store_through_access_pointers() {
    let m = lower(
        "shader s(int k = 1) { color c = 0; c.g = 1; c[2] += 0.5; float a[3] = {1, 2, 3}; a[k]++; --a[0]; \
         matrix m = 1; m[1][k] = 3; float x = P.x; }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let stores: Vec<(ir::Handle<Expression>, ir::Handle<Expression>)> = stmts(f)
        .into_iter()
        .filter_map(
            |s| if let Statement::Store { pointer, value } = s { Some((*pointer, *value)) } else { None },
        )
        .collect();
    let ptr = |i: usize| &f.expressions[stores[i].0];
    // c = 0, c.g = 1, c[2] += .5, a = {...}, a[k]++, --a[0], m = 1, m[1][k] = 3, x = P.x
    assert_eq!(stores.len(), 9);
    assert!(matches!(ptr(1), Expression::AccessIndex { index: 1, .. }));
    assert!(matches!(ptr(2), Expression::AccessIndex { index: 2, .. }));
    assert!(matches!(f.expressions[stores[3].1], Expression::Compose { .. }));
    assert!(matches!(ptr(4), Expression::Access { .. }));
    assert!(matches!(ptr(5), Expression::AccessIndex { index: 0, .. }));
    assert!(matches!(ptr(7), Expression::AccessMatrix { .. }));
    // P.x reads a component of a global through a pointer.
    let Expression::Load { pointer } = f.expressions[stores[8].1] else { panic!() };
    let Expression::AccessIndex { base, index: 0 } = f.expressions[pointer] else { panic!() };
    assert_eq!(f.expressions[base], Expression::Global(ir::Global::P));
    // a[k]++ stores old + 1 as a float.
    let Expression::Binary { op: BinaryOp::Add, right, .. } = f.expressions[stores[4].1] else { panic!() };
    assert_eq!(f.expressions[right], Expression::Literal(Literal::Float(1.0)));
}

#[test]
fn structs_construct_and_access_fields() {
    let m = lower(
        "struct Lobe { color w; float g; }; \
         shader s() { Lobe l = Lobe(color(1), 0.3); float g = l.g; l.w.r = 2; Lobe k = { 1, 2 }; }",
    );
    all_well_formed(&m);
    assert_eq!(m.structs[0].fields[1].name, "g");
    let f = shader(&m);
    let Expression::Compose { components } = stored_into(f, "l") else { panic!() };
    assert_eq!(components.len(), 2);
    assert!(matches!(stored_into(f, "k"), Expression::Compose { .. }));
    let (_, e) = find(f, |e| matches!(e, Expression::AccessIndex { index: 1, .. })).unwrap();
    let Expression::AccessIndex { base, .. } = e else { unreachable!() };
    assert!(matches!(f.expressions[*base], Expression::Local(_)));
}

#[test]
fn constructors_with_space_names_transform_to_common() {
    let m = lower(
        r#"shader s() { point p = point("world", 1, 2, 3); matrix m = matrix("object", "world");
           color h = color("hsv", 0.5, 1, 1); vector v = vector(1); }"#,
    );
    all_well_formed(&m);
    let f = shader(&m);
    let calls: Vec<(&str, usize)> = stmts(f)
        .into_iter()
        .filter_map(|s| match s {
            Statement::CallBuiltin { func, arguments, .. } => Some((func.name(), arguments.len())),
            _ => None,
        })
        .collect();
    assert_eq!(calls, vec![("transform", 3), ("getmatrix", 3)]);
    let Statement::CallBuiltin { arguments, .. } =
        stmts(f).into_iter().find(|s| matches!(s, Statement::CallBuiltin { .. })).unwrap()
    else {
        unreachable!()
    };
    assert_eq!(f.expressions[arguments[1]], Expression::Literal(Literal::String("common".into())));
    let Expression::Builtin { func, args } = stored_into(f, "h") else { panic!() };
    assert_eq!(func.name(), "transformc");
    assert_eq!(f.expressions[args[0]], Expression::Literal(Literal::String("hsv".into())));
    assert_eq!(stored_into(f, "v"), &Expression::Literal(Literal::Triple([1.0; 3])));
}

#[test]
fn short_circuit_uses_if_only_when_the_right_side_has_effects() {
    let m = lower(
        "float f(float x) { return x * 2; } \
         shader s(float a = 1) { int p = a > 0 && a < 2; int q = a > 0 || f(a) > 1; }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    assert!(matches!(stored_into(f, "p"), Expression::Binary { op: BinaryOp::LogicalAnd, .. }));
    assert!(matches!(stored_into(f, "q"), Expression::Load { .. }));
    // The call runs only in the reject branch of the `||`.
    let ifs: Vec<&Statement> = stmts(f).into_iter().filter(|s| matches!(s, Statement::If { .. })).collect();
    assert_eq!(ifs.len(), 1);
    let Statement::If { accept, reject, .. } = ifs[0] else { unreachable!() };
    assert!(accept.is_empty());
    assert!(reject.stmts.iter().any(|s| matches!(s, Statement::Call { .. })));
}

#[test]
fn ternary_selects_when_pure_and_branches_otherwise() {
    let m = lower(
        "float f(float x) { return x; } \
         shader s(float a = 1) { float x = a > 0 ? 1 : a; float y = a > 0 ? f(a) : 0; closure color c = a > 0 ? emission() : 0; }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let Expression::Select { accept, .. } = stored_into(f, "x") else { panic!() };
    assert_eq!(f.expressions[*accept], Expression::Literal(Literal::Float(1.0)));
    assert!(matches!(stored_into(f, "y"), Expression::Load { .. }));
    let Expression::Select { reject, .. } = stored_into(f, "c") else { panic!() };
    assert_eq!(f.expressions[*reject], Expression::Literal(Literal::NullClosure));
}

#[test]
fn loops_lower_to_loop_with_break_tests() {
    let m = lower(
        "shader s() { float t = 0; for (int i = 0; i < 4; i += 1) { if (i == 2) continue; t += i; } \
         while (t > 1) { t -= 1; if (t < 0) break; } do { t += 1; } while (t < 3); }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let loops: Vec<&Statement> =
        f.body.stmts.iter().filter(|s| matches!(s, Statement::Loop { .. })).collect();
    assert_eq!(loops.len(), 3);
    let Statement::Loop { body, continuing, break_if } = loops[0] else { unreachable!() };
    assert!(break_if.is_none());
    let first_if = body.stmts.iter().find(|s| matches!(s, Statement::If { .. })).unwrap();
    assert!(matches!(first_if, Statement::If { reject, .. } if matches!(reject.stmts[0], Statement::Break)));
    assert!(
        body.stmts
            .iter()
            .take_while(|s| !matches!(s, Statement::If { .. }))
            .all(|s| matches!(s, Statement::Emit(_)))
    );
    assert!(continuing.stmts.iter().any(|s| matches!(s, Statement::Store { .. })));
    let Statement::Loop { break_if: Some(c), continuing, .. } = loops[2] else { panic!("do-while") };
    assert!(matches!(f.expressions[*c], Expression::Unary { op: ir::UnaryOp::Not, .. }));
    assert!(!continuing.is_empty());
    let all = stmts(f);
    assert!(all.iter().any(|s| matches!(s, Statement::Continue)));
    assert!(all.iter().any(|s| matches!(s, Statement::Break)));
}

#[test]
fn user_overloads_resolve_by_argument_type() {
    let m = lower(
        "float g(float x) { return x; } color g(color c) { return c * 2; } \
         shader s() { float a = g(1); color b = g(color(1)); color d = g(P); }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let calls: Vec<Type> = stmts(f)
        .into_iter()
        .filter_map(|s| match s {
            Statement::Call { function, .. } => Some(m.functions[*function].result),
            _ => None,
        })
        .collect();
    // g(1): int->float beats int->color; g(P): point->color relabel.
    assert_eq!(calls, vec![Type::FLOAT, Type::COLOR, Type::COLOR]);
}

#[test]
fn output_arguments_are_pointers_and_unsized_arrays_monomorphize() {
    let m = lower(
        "void split(float x, output float lo, output float hi) { lo = x - 1; hi = x + 1; } \
         float sum(float a[]) { float t = 0; for (int i = 0; i < arraylength(a); i++) t += a[i]; return t; } \
         shader s() { float l, h; split(2, l, h); float two[2] = {1, 2}; float three[3] = {1, 2, 3}; \
         float x = sum(two) + sum(three) + sum(two); float c[2]; sincos(0.5, c[0], c[1]); }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let Some(Statement::Call { arguments, result: None, .. }) =
        stmts(f).into_iter().find(|s| matches!(s, Statement::Call { .. }))
    else {
        panic!()
    };
    assert!(matches!(f.expressions[arguments[1]], Expression::Local(_)));
    let sums: Vec<&Function> = m.functions.iter().map(|(_, f)| f).filter(|f| f.name == "sum").collect();
    let mut lens: Vec<Option<u32>> = sums.iter().map(|f| f.arguments[0].ty.array).collect();
    lens.sort();
    assert_eq!(lens, vec![Some(2), Some(3)]);
    // arraylength folds to the instance's length.
    let s3 = sums.iter().find(|f| f.arguments[0].ty.array == Some(3)).unwrap();
    assert!(find(s3, |e| *e == Expression::Literal(Literal::Int(3))).is_some());
    let Some(Statement::CallBuiltin { func, arguments, result: None }) =
        stmts(f).into_iter().find(|s| matches!(s, Statement::CallBuiltin { .. }))
    else {
        panic!()
    };
    assert_eq!(func.name(), "sincos");
    assert!(matches!(f.expressions[arguments[2]], Expression::AccessIndex { index: 1, .. }));
}

#[test]
fn result_polymorphic_builtins_follow_the_expected_type() {
    let m = lower(
        r#"shader s() { float a = noise(P); color b = noise(P); vector c = snoise(P, 1.0);
           color d = noise("perlin", P); float e = mix(1, 2, 0.5); color g = mix(color(0), color(1), 0.5);
           color k = clamp(color(2), 0, 1); float sp = spline("linear", 0.5, 0, 1, 2); }"#,
    );
    all_well_formed(&m);
    let f = shader(&m);
    let ty_of = |name: &str| {
        let e = stored_into(f, name);
        let (h, _) = find(f, |x| x == e).unwrap();
        f.expr_type(h)
    };
    assert_eq!(ty_of("a"), Type::FLOAT);
    assert_eq!(ty_of("b"), Type::COLOR);
    assert_eq!(ty_of("c"), Type::VECTOR);
    assert_eq!(ty_of("d"), Type::COLOR);
    let Expression::Builtin { func, .. } = stored_into(f, "g") else { panic!() };
    assert_eq!(func.signature().params, &["T", "T", "float"]);
    let Expression::Builtin { func, args } = stored_into(f, "k") else { panic!() };
    assert_eq!(func.name(), "clamp");
    assert_eq!(f.expr_type(args[1]), Type::COLOR);
    let Expression::Builtin { func, args } = stored_into(f, "sp") else { panic!() };
    assert_eq!((func.name(), args.len()), ("spline", 5));
    assert_eq!(f.expr_type(args[4]), Type::FLOAT);
}

#[test]
fn closures_scale_add_and_default_to_null() {
    let m = lower(
        "volume v(float d = 1, color e = 1, output closure color extra = 0) { \
         Ci = d * henyey_greenstein(0.3) + absorption() * color(0.5) + emission() * e; Ci += isotropic(); \
         closure color c = 0; Ci *= 0.5; extra = c; }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    assert_eq!(f.arguments[2].default_value, Some(Literal::NullClosure));
    assert_eq!(count(f, |e| matches!(e, Expression::ClosureMul { .. })), 4);
    assert_eq!(count(f, |e| matches!(e, Expression::ClosureAdd { .. })), 3);
    let (_, hg) =
        find(f, |e| matches!(e, Expression::Closure { kind: ClosureKind::HenyeyGreenstein, .. })).unwrap();
    let Expression::Closure { args, .. } = hg else { unreachable!() };
    assert_eq!(f.expr_type(args[0]), Type::FLOAT);
    // ClosureMul weights are colors.
    for (_, e) in f.expressions.iter() {
        if let Expression::ClosureMul { weight, .. } = e {
            assert_eq!(f.expr_type(*weight), Type::COLOR);
        }
    }
}

#[test]
fn params_defaults_metadata_and_unsized_params() {
    let m = lower(
        r#"shader s [[ string help = "node" ]] (float a = 2 [[ float min = -1 + 0.5, int slider = 1 ]],
           float b = a * 3, float k[] = { 0, 0.5, 1 }, float w[2] = { 1, 2 } [[ float range[] = { 0, 10 } ]], string f = "density", output color o = 0) { o = b; }"#,
    );
    all_well_formed(&m);
    let f = shader(&m);
    assert_eq!(
        f.metadata,
        vec![ir::Metadata { name: "help".into(), ty: Type::STRING, value: Literal::String("node".into()) }]
    );
    let a = &f.arguments[0];
    assert_eq!(a.metadata[0].value, Literal::Float(-0.5));
    assert_eq!(a.metadata[1].value, Literal::Int(1));
    let b = &f.arguments[1];
    assert_eq!(b.default_value, None);
    // b's default reads a.
    let block = b.default.as_ref().unwrap();
    let mut v = Vec::new();
    walk(block, &mut v);
    assert!(matches!(v.last(), Some(Statement::Store { .. })));
    assert!(find(f, |e| *e == Expression::Argument(0)).is_some());
    let k = &f.arguments[2];
    assert!(k.unsized_array);
    assert_eq!(k.ty, Type::array_of(nimbus_lang_front::types::BaseType::Float, 3));
    assert_eq!(
        k.default_value,
        Some(Literal::Aggregate(vec![Literal::Float(0.0), Literal::Float(0.5), Literal::Float(1.0)]))
    );
    let w = &f.arguments[3];
    assert_eq!(w.default_value, Some(Literal::Aggregate(vec![Literal::Float(1.0), Literal::Float(2.0)])));
    assert_eq!(w.metadata[0].value, Literal::Aggregate(vec![Literal::Float(0.0), Literal::Float(10.0)]));
    assert_eq!(w.metadata[0].ty, Type::array_of(nimbus_lang_front::types::BaseType::Float, 2));
    assert!(f.arguments[5].is_output);
}

#[test]
fn impure_builtins_are_statements() {
    let m = lower(
        r#"shader s(float d = 1) { printf("d = %g\n", d); float v; int ok = getattribute("ray:depth", v);
           int c = isconnected(d); float t = texture3d("density", P); color tc = texture3d("temp", P, color(1)); }"#,
    );
    all_well_formed(&m);
    let f = shader(&m);
    let names: Vec<&str> = stmts(f)
        .into_iter()
        .filter_map(|s| if let Statement::CallBuiltin { func, .. } = s { Some(func.name()) } else { None })
        .collect();
    assert_eq!(names, vec!["printf", "getattribute", "isconnected", "texture3d", "texture3d"]);
    assert!(matches!(stored_into(f, "ok"), Expression::CallResult));
    let Some(Statement::CallBuiltin { arguments, .. }) = stmts(f)
        .into_iter()
        .find(|s| matches!(s, Statement::CallBuiltin { func, .. } if func.name() == "isconnected"))
    else {
        panic!()
    };
    assert_eq!(f.expressions[arguments[0]], Expression::Argument(0));
}

#[test]
fn shadowing_inner_scopes_is_allowed() {
    let m = lower(
        "shader s() { float x = 1; { int x = 2; x += 1; } x = 3; for (int i = 0; i < 2; i++) { float i2 = i; } }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let xs: Vec<Type> = f.locals.iter().filter(|(_, l)| l.name == "x").map(|(_, l)| l.ty).collect();
    assert_eq!(xs, vec![Type::FLOAT, Type::INT]);
}

#[test]
fn return_and_exit_end_the_shader() {
    let m = lower("shader s(float a = 1) { if (a > 0) return; if (a < 0) exit(); Ci = emission(); }");
    all_well_formed(&m);
    let n = stmts(shader(&m)).into_iter().filter(|s| matches!(s, Statement::Return { value: None })).count();
    assert_eq!(n, 2);
}

/// Random token-level mutations of real shaders and of the error cases:
/// checking never panics, and every module it accepts satisfies the IR
/// invariants (emits, operand order, complete types). 4000 cases,
/// deterministic (fixed seed).
#[test]
fn mutated_programs_never_panic_and_accepted_ones_are_well_formed() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut corpus = Vec::new();
    for dir in
        [root.join("../../shaders/lib"), root.join("tests/errors/check"), root.join("tests/check_corpus")]
    {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().and_then(|e| e.to_str()) == Some("osl") {
                corpus.push(std::fs::read_to_string(&p).unwrap());
            }
        }
    }
    corpus.sort();
    const VOCAB: &[&str] = &[
        "float",
        "int",
        "color",
        "point",
        "vector",
        "normal",
        "matrix",
        "string",
        "closure color",
        "output",
        "if",
        "else",
        "for",
        "while",
        "do",
        "break",
        "continue",
        "return",
        "Ci",
        "P",
        "u",
        "emission()",
        "isotropic()",
        "0",
        "1",
        "2.5",
        "-",
        "+",
        "*",
        "/",
        "%",
        "=",
        "+=",
        "==",
        "&&",
        "||",
        "?",
        ":",
        "(",
        ")",
        "{",
        "}",
        "[",
        "]",
        ";",
        ",",
        ".",
        "x",
        "noise",
        "mix",
        "\"world\"",
        "struct",
        "shader",
        "volume",
        "++",
        "!",
        "<",
        ">>",
    ];
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut rnd = move |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    let (mut accepted, mut parsed) = (0, 0);
    for case in 0..4000 {
        let src = &corpus[case % corpus.len()];
        let mut words: Vec<String> =
            src.split_inclusive(|c: char| !c.is_alphanumeric() && c != '_').map(String::from).collect();
        for _ in 0..1 + rnd(3) {
            if words.is_empty() {
                break;
            }
            let i = rnd(words.len());
            match rnd(4) {
                0 => {
                    words.remove(i);
                }
                1 => {
                    let w = words[i].clone();
                    words.insert(i, w);
                }
                2 => {
                    let j = rnd(words.len());
                    words.swap(i, j);
                }
                _ => words[i] = format!(" {} ", VOCAB[rnd(VOCAB.len())]),
            }
        }
        let text: String = words.concat();
        let mut sm = SourceMap::new();
        let dir = root.join("../../shaders/lib");
        let opts = FrontEndOptions { include_paths: vec![dir], ..Default::default() };
        let (unit, _) = parse_str(&mut sm, "fuzz.osl", &text, &opts);
        let Some(unit) = unit else { continue };
        parsed += 1;
        let (m, diags) = check(&unit);
        match m {
            Some(m) => {
                accepted += 1;
                assert!(!diags.iter().any(|d| d.is_error()));
                all_well_formed(&m);
            }
            None => assert!(diags.iter().any(|d| d.is_error()), "rejected without an error:\n{text}"),
        }
    }
    // The mutations must exercise both paths, or the test proves nothing.
    assert!(parsed > 500 && accepted > 100, "parsed {parsed}, accepted {accepted}");
}

/// Shaders in the style TDs write (OSL idioms the subset must accept).
#[test]
fn realistic_td_shaders_check() {
    let smoke = r#"
#include "stdosl.h"
float fbm(point p, int octaves, float lacunarity, float gain) {
    float sum = 0, amp = 1;
    point pp = p;
    for (int i = 0; i < octaves; i++) {
        sum += amp * snoise(pp);
        amp *= gain;
        pp *= lacunarity;
    }
    return sum;
}
volume smoke(float density = 1 [[ float min = 0, float max = 10, string help = "scale" ]],
             color scatter = color(0.8), float anisotropy = 0.0,
             string field = "density", float knots[] = { 0, 0, 0.5, 1, 1 },
             output float out_density = 0)
{
    point Pobj = transform("object", P);
    float d = density * max(0, fbm(Pobj, 5, 2.0, 0.5));
    d *= texture3d(field, P);
    out_density = d;
    float k = spline("catmull-rom", clamp(d, 0, 1), knots);
    color ramp = spline("linear", k, color(0), color(1, 0.5, 0), color(1));
    color fire = blackbody(1500 + 2000 * k) * 0.001;
    if (d > 0.001 && !isnan(d)) {
        Ci = d * scatter * henyey_greenstein(anisotropy) + d * (1 - scatter) * absorption()
           + (ramp + fire) * emission();
    } else {
        Ci = 0;
    }
}
"#;
    let m = lower(smoke);
    all_well_formed(&m);
    assert_eq!(shader(&m).arguments[4].ty.array, Some(5));
    let surf = r#"
#include "stdosl.h"
surface plastic(color Kd = 0.8, float angle = M_PI / 4, output color out_c = 0) {
    normal n = normalize(N);
    vector i = -normalize(I);
    float c = abs(dot(n, i));
    matrix r = matrix("object", "world");
    point q = transform(r, P);
    float s, co;
    sincos(angle, s, co);
    int cell = int(floor(cellnoise(q * 4) * 8));
    string label = format("cell %d", cell);
    if (label == "cell 3" || startswith(label, "cell 1"))
        out_c = color(1, 0, 0);
    else
        out_c = Kd * c * luminance(Kd) + vector(s, co, 0);
    Ci = Kd * diffuse(n) + 0.1 * emission();
}
"#;
    let m = lower(surf);
    all_well_formed(&m);
}

#[test]
fn closures_pass_through_user_functions() {
    let m = lower(
        "closure color tint(closure color c, color w) { return c * w; } \
         void add_glow(output closure color c, float k) { c += k * emission(); } \
         volume v() { closure color c = tint(isotropic(), color(0.5)); add_glow(c, 2); Ci = c + tint(0, 1); }",
    );
    all_well_formed(&m);
    let f = shader(&m);
    let calls = stmts(f).into_iter().filter(|s| matches!(s, Statement::Call { .. })).count();
    assert_eq!(calls, 3);
    assert!(find(f, |e| *e == Expression::Literal(Literal::NullClosure)).is_some());
    let tint = m.functions.iter().map(|(_, f)| f).find(|f| f.name == "tint").unwrap();
    assert_eq!(tint.result, Type::CLOSURE);
    assert!(find(tint, |e| matches!(e, Expression::ClosureMul { .. })).is_some());
}

/// Every entry of the builtin table resolves from OSL-style calls, with
/// the result type OSL gives.
#[test]
fn every_builtin_resolves_with_osl_signatures() {
    let calls: &[(&str, &str)] = &[
        ("float", "sin(f)"),
        ("color", "cos(c)"),
        ("float", "tan(f)"),
        ("float", "asin(f)"),
        ("float", "acos(f)"),
        ("vector", "atan(v)"),
        ("float", "atan2(f, 1)"),
        ("float", "sinh(f)"),
        ("float", "cosh(f)"),
        ("float", "tanh(f)"),
        ("color", "pow(c, 2.2)"),
        ("float", "exp(f)"),
        ("float", "exp2(f)"),
        ("float", "expm1(f)"),
        ("float", "log(f)"),
        ("float", "log(f, 10)"),
        ("float", "log2(f)"),
        ("float", "log10(f)"),
        ("float", "logb(f)"),
        ("float", "sqrt(f)"),
        ("float", "inversesqrt(f)"),
        ("float", "cbrt(f)"),
        ("float", "radians(90)"),
        ("float", "degrees(f)"),
        ("float", "hypot(f, f)"),
        ("float", "hypot(f, f, f)"),
        ("float", "erf(f)"),
        ("float", "erfc(f)"),
        ("int", "abs(i)"),
        ("float", "fabs(f)"),
        ("float", "sign(f)"),
        ("color", "floor(c)"),
        ("float", "ceil(f)"),
        ("float", "round(f)"),
        ("float", "trunc(f)"),
        ("float", "fmod(f, 2)"),
        ("int", "mod(i, 3)"),
        ("float", "min(f, 1)"),
        ("int", "max(i, 3)"),
        ("float", "clamp(f, 0, 1)"),
        ("color", "mix(c, c, f)"),
        ("color", "select(c, c, i)"),
        ("float", "step(0.5, f)"),
        ("float", "smoothstep(0, 1, f)"),
        ("float", "linearstep(0, 1, f)"),
        ("float", "smooth_linearstep(0, 1, f, 0.1)"),
        ("int", "isnan(f)"),
        ("int", "isinf(f)"),
        ("int", "isfinite(f)"),
        ("float", "dot(v, n)"),
        ("vector", "cross(v, v)"),
        ("float", "length(v)"),
        ("float", "distance(p, P)"),
        ("float", "distance(p, P, p)"),
        ("vector", "normalize(v)"),
        ("normal", "faceforward(n, I)"),
        ("vector", "reflect(I, n)"),
        ("vector", "refract(I, n, 1.3)"),
        ("point", "rotate(p, f, v)"),
        ("point", "transform(\"object\", p)"),
        ("vector", "transform(\"world\", \"object\", v)"),
        ("normal", "transform(m, n)"),
        ("float", "transformu(\"cm\", f)"),
        ("float", "determinant(m)"),
        ("matrix", "transpose(m)"),
        ("matrix", "inverse(m)"),
        ("int", "getmatrix(\"object\", \"world\", m)"),
        ("float", "luminance(c)"),
        ("color", "blackbody(1500)"),
        ("color", "wavelength_color(550)"),
        ("color", "transformc(\"hsv\", c)"),
        ("float", "noise(p)"),
        ("color", "noise(\"simplex\", p, f)"),
        ("vector", "snoise(f, f)"),
        ("float", "pnoise(p, point(4))"),
        ("float", "psnoise(f, 4)"),
        ("color", "cellnoise(p)"),
        ("float", "hashnoise(p, f)"),
        ("color", "spline(\"bspline\", f, c, c, c, c)"),
        ("float", "spline(\"linear\", f, k)"),
        ("float", "spline(\"constant\", f, 3, k)"),
        ("float", "splineinverse(\"linear\", f, k)"),
        ("string", "concat(s, \"x\", s)"),
        ("int", "strlen(s)"),
        ("int", "startswith(s, \"a\")"),
        ("int", "endswith(s, \"c\")"),
        ("string", "substr(s, 1, 1)"),
        ("int", "stoi(\"12\")"),
        ("float", "stof(\"1.5\")"),
        ("int", "hash(s)"),
        ("int", "hash(p, f)"),
        ("string", "format(\"%d %g\", i, f)"),
        ("float", "texture3d(\"density\", P)"),
        ("color", "texture3d(\"temperature\", P, c)"),
        ("int", "getattribute(\"time\", f)"),
        ("int", "getattribute(\"object\", \"name\", s)"),
        ("int", "isconnected(f)"),
        ("int", "arraylength(k)"),
    ];
    let mut body = String::from(
        "float f = 0.5; color c = color(0.1, 0.2, 0.3); point p = P; vector v = vector(0, 1, 0); \
         normal n = normal(0, 0, 1); matrix m = 1; string s = \"abc\"; int i = 2; float k[4] = { 0, 1, 2, 3 };\n",
    );
    for (j, (t, e)) in calls.iter().enumerate() {
        body += &format!("{t} r{j} = {e};\n");
    }
    body += "float so, co; sincos(f, so, co); printf(\"%g\", f); warning(\"w\"); error(\"e %d\", i);\n";
    body += "float kr, kt; vector rr, tt; fresnel(I, n, 1.5, kr, kt, rr, tt);\n";
    let m =
        lower(&format!("shader s(float pf = 1) {{\n{}}}", body.replace("isconnected(f)", "isconnected(pf)")));
    all_well_formed(&m);
    let f = shader(&m);
    let mut used = std::collections::BTreeSet::new();
    for (_, e) in f.expressions.iter() {
        if let Expression::Builtin { func, .. } = e {
            used.insert(func.name());
        }
    }
    for s in stmts(f) {
        if let Statement::CallBuiltin { func, .. } = s {
            used.insert(func.name());
        }
    }
    used.insert("arraylength"); // folded to a literal by the checker
    // Expanded by the derivative pass at the end of checking (its tests:
    // lang/tests/derivatives.rs), and the directional noise derivatives
    // it emits.
    for d in [
        "Dx",
        "Dy",
        "Dz",
        "filterwidth",
        "area",
        "calculatenormal",
        "__dnoise",
        "__dsnoise",
        "__dpnoise",
        "__dpsnoise",
    ] {
        used.insert(d);
    }
    let missing: Vec<&str> =
        nimbus_lang_front::builtins::TABLE.iter().map(|b| b.name).filter(|n| !used.contains(n)).collect();
    assert!(missing.is_empty(), "builtins never resolved: {missing:?}");
    // Result types are OSL's.
    for (j, (t, _)) in calls.iter().enumerate() {
        let (_, l) = f.locals.iter().find(|(_, l)| l.name == format!("r{j}")).unwrap();
        assert_eq!(l.ty.to_string(), *t);
    }
}

/// A shader using most constructs at once checks clean and well formed.
#[test]
fn kitchen_sink_shader_checks() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_corpus/kitchen_sink.osl");
    let m = lower(&std::fs::read_to_string(path).unwrap());
    all_well_formed(&m);
    let f = shader(&m);
    assert_eq!(f.arguments.len(), 7);
    assert_eq!(f.arguments[4].ty.array, Some(5));
    let names: Vec<&str> = m.functions.iter().map(|(_, f)| f.name.as_str()).collect();
    assert_eq!(names, vec!["fbm", "tint", "split", "total", "smoke"]);
}

/// A constant unknown spline basis is a warning (OSL means "linear"), and
/// the shader still checks; a known one gives no warning.
#[test]
fn unknown_spline_basis_warns() {
    let src = |basis: &str| {
        format!(
            "shader s(output float o = 0) {{ float k[4] = {{0, 1, 2, 3}}; o = spline(\"{basis}\", 0.5, k); }}"
        )
    };
    let diags_of = |text: &str| {
        let mut sm = SourceMap::new();
        let (unit, diags) = parse_str(&mut sm, "test.osl", text, &FrontEndOptions::default());
        assert!(diags.is_empty());
        let (m, diags) = check(&unit.expect("parses"));
        assert!(m.is_some(), "{}", report::render(&diags, &sm, false));
        report::render(&diags, &sm, false)
    };
    let warned = diags_of(&src("catmul-rom"));
    assert!(warned.contains("warning: unknown spline basis \"catmul-rom\""), "{warned}");
    assert!(warned.contains("not a spline basis"), "{warned}");
    assert_eq!(diags_of(&src("catmull-rom")), "");
}
