//! Parse tests: every construct (asserting the AST shape), precedence and
//! associativity, dangling else, casts, and the preprocessor (includes with
//! their spans, macros, conditionals, pragma once, cycles).

use std::path::PathBuf;

use nimbus_lang_front::ast::*;
use nimbus_lang_front::diagnostics::Diagnostic;
use nimbus_lang_front::span::SourceMap;
use nimbus_lang_front::{FrontEndOptions, parse_file, parse_str, report};

fn parse_with(src: &str, opts: &FrontEndOptions) -> (SourceMap, Option<TranslationUnit>, Vec<Diagnostic>) {
    let mut sm = SourceMap::new();
    let (tu, diags) = parse_str(&mut sm, "test.osl", src, opts);
    (sm, tu, diags)
}

/// Parses and asserts there is no diagnostic at all.
fn parse_ok(src: &str) -> (SourceMap, TranslationUnit) {
    let (sm, tu, diags) = parse_with(src, &FrontEndOptions::default());
    assert!(diags.is_empty(), "unexpected diagnostics:\n{}", report::render(&diags, &sm, false));
    (sm, tu.expect("no diagnostics but no unit"))
}

fn parse_err(src: &str) -> (SourceMap, Vec<Diagnostic>) {
    let (sm, tu, diags) = parse_with(src, &FrontEndOptions::default());
    assert!(tu.is_none(), "expected an error");
    assert!(diags.iter().any(|d| d.is_error()));
    (sm, diags)
}

fn shader_body(tu: &TranslationUnit) -> &[Stmt] {
    match tu.items.last() {
        Some(Item::Shader(s)) => &s.body.stmts,
        other => panic!("expected a shader, got {other:?}"),
    }
}

/// The statements of `shader s() { <src> }`.
fn stmts(src: &str) -> Vec<Stmt> {
    let (_, tu) = parse_ok(&format!("shader s() {{\n{src}\n}}"));
    shader_body(&tu).to_vec()
}

fn ty(t: &TypeSpec) -> String {
    match &t.name {
        TypeName::Void => "void".into(),
        TypeName::Int => "int".into(),
        TypeName::Float => "float".into(),
        TypeName::Color => "color".into(),
        TypeName::Point => "point".into(),
        TypeName::Vector => "vector".into(),
        TypeName::Normal => "normal".into(),
        TypeName::Matrix => "matrix".into(),
        TypeName::String => "string".into(),
        TypeName::Closure => "closure".into(),
        TypeName::Struct(n) => format!("struct:{n}"),
    }
}

fn bop(op: BinaryOp) -> &'static str {
    use BinaryOp::*;
    match op {
        Add => "+",
        Sub => "-",
        Mul => "*",
        Div => "/",
        Mod => "%",
        Eq => "==",
        Ne => "!=",
        Lt => "<",
        Le => "<=",
        Gt => ">",
        Ge => ">=",
        And => "&&",
        Or => "||",
        BitAnd => "&",
        BitOr => "|",
        BitXor => "^",
        Shl => "<<",
        Shr => ">>",
    }
}

fn list(es: &[Expr]) -> String {
    es.iter().map(sexp).collect::<Vec<_>>().join(" ")
}

/// An S-expression of an expression tree, to assert shapes compactly.
fn sexp(e: &Expr) -> String {
    match &e.kind {
        ExprKind::IntLit(v) => v.to_string(),
        ExprKind::FloatLit(v) => format!("{v:?}"),
        ExprKind::StringLit(s) => format!("{s:?}"),
        ExprKind::Ident(n) => n.clone(),
        ExprKind::Unary { op, operand } => {
            let o = match op {
                UnaryOp::Neg => "neg",
                UnaryOp::Plus => "pos",
                UnaryOp::Not => "!",
                UnaryOp::BitNot => "~",
            };
            format!("({o} {})", sexp(operand))
        }
        ExprKind::Binary { op, lhs, rhs } => format!("({} {} {})", bop(*op), sexp(lhs), sexp(rhs)),
        ExprKind::Assign { op, target, value } => {
            format!("({}= {} {})", op.map_or("", bop), sexp(target), sexp(value))
        }
        ExprKind::IncDec { prefix, increment, target } => format!(
            "({}{} {})",
            if *prefix { "pre" } else { "post" },
            if *increment { "++" } else { "--" },
            sexp(target)
        ),
        ExprKind::Ternary { cond, then_expr, else_expr } => {
            format!("(? {} {} {})", sexp(cond), sexp(then_expr), sexp(else_expr))
        }
        ExprKind::Call { callee, args } => format!("(call {} {})", callee.name, list(args)),
        ExprKind::TypeCtor { ty: t, args } => format!("({} {})", ty(t), list(args)),
        ExprKind::Cast { ty: t, operand } => format!("(cast {} {})", ty(t), sexp(operand)),
        ExprKind::Index { base, index } => format!("([] {} {})", sexp(base), sexp(index)),
        ExprKind::Field { base, field } => format!("(. {} {})", sexp(base), field.name),
        ExprKind::InitList(items) => format!("{{{}}}", list(items)),
        ExprKind::Comma(items) => format!("(, {})", list(items)),
    }
}

/// The S-expression of the expression statement `src;`.
fn ex(src: &str) -> String {
    let s = stmts(&format!("{src};"));
    assert_eq!(s.len(), 1, "one statement expected from {src:?}");
    match &s[0].kind {
        StmtKind::Expr(e) => sexp(e),
        other => panic!("expected an expression statement, got {other:?}"),
    }
}

/// A readable summary of a statement tree.
fn stmt_sexp(s: &Stmt) -> String {
    match &s.kind {
        StmtKind::Decl(d) => {
            let vars: Vec<String> = d
                .vars
                .iter()
                .map(|v| {
                    let mut s = v.name.name.clone();
                    match &v.array {
                        Some(ArraySuffix::Sized(n)) => s.push_str(&format!("[{}]", sexp(n))),
                        Some(ArraySuffix::Unsized(_)) => s.push_str("[]"),
                        None => {}
                    }
                    if let Some(i) = &v.init {
                        s.push_str(&format!("={}", sexp(i)));
                    }
                    s
                })
                .collect();
            format!("(decl {} {})", ty(&d.ty), vars.join(" "))
        }
        StmtKind::Expr(e) => sexp(e),
        StmtKind::If { cond, then_branch, else_branch } => match else_branch {
            Some(e) => format!("(if {} {} {})", sexp(cond), stmt_sexp(then_branch), stmt_sexp(e)),
            None => format!("(if {} {})", sexp(cond), stmt_sexp(then_branch)),
        },
        StmtKind::While { cond, body } => format!("(while {} {})", sexp(cond), stmt_sexp(body)),
        StmtKind::DoWhile { body, cond } => format!("(do {} {})", stmt_sexp(body), sexp(cond)),
        StmtKind::For { init, cond, step, body } => format!(
            "(for {} {} {} {})",
            init.as_ref().map_or("_".into(), |s| stmt_sexp(s)),
            cond.as_ref().map_or("_".into(), sexp),
            step.as_ref().map_or("_".into(), sexp),
            stmt_sexp(body)
        ),
        StmtKind::Break => "break".into(),
        StmtKind::Continue => "continue".into(),
        StmtKind::Return(e) => match e {
            Some(e) => format!("(return {})", sexp(e)),
            None => "(return)".into(),
        },
        StmtKind::Block(b) => format!("{{{}}}", b.stmts.iter().map(stmt_sexp).collect::<Vec<_>>().join(" ")),
        StmtKind::Function(f) => match &f.body {
            Some(b) => format!(
                "(fn {} {{{}}})",
                f.name.name,
                b.stmts.iter().map(stmt_sexp).collect::<Vec<_>>().join(" ")
            ),
            None => format!("(proto {})", f.name.name),
        },
        StmtKind::Empty => "empty".into(),
    }
}

fn st(src: &str) -> String {
    stmts(src).iter().map(stmt_sexp).collect::<Vec<_>>().join(" ")
}

// ------------------------------------------------------------ expressions

#[test]
fn binary_precedence_follows_c() {
    assert_eq!(ex("a + b * c"), "(+ a (* b c))");
    assert_eq!(ex("a * b + c"), "(+ (* a b) c)");
    assert_eq!(ex("a - b - c"), "(- (- a b) c)");
    assert_eq!(ex("a / b % c * d"), "(* (% (/ a b) c) d)");
    assert_eq!(ex("a << 1 + 2"), "(<< a (+ 1 2))");
    assert_eq!(ex("a < b << c"), "(< a (<< b c))");
    assert_eq!(ex("a == b < c"), "(== a (< b c))");
    assert_eq!(ex("a & b == c"), "(& a (== b c))");
    assert_eq!(ex("a ^ b & c"), "(^ a (& b c))");
    assert_eq!(ex("a | b ^ c"), "(| a (^ b c))");
    assert_eq!(ex("a && b | c"), "(&& a (| b c))");
    assert_eq!(ex("a || b && c"), "(|| a (&& b c))");
    assert_eq!(ex("a || b || c"), "(|| (|| a b) c)");
    assert_eq!(ex("a != b >= c > d <= e"), "(!= a (<= (> (>= b c) d) e))");
    assert_eq!(ex("a >> b >> c"), "(>> (>> a b) c)");
    assert_eq!(ex("(a + b) * c"), "(* (+ a b) c)");
}

#[test]
fn assignment_and_ternary_are_right_associative() {
    assert_eq!(ex("a = b = c"), "(= a (= b c))");
    assert_eq!(ex("a += b -= c"), "(+= a (-= b c))");
    assert_eq!(ex("a ? b : c ? d : e"), "(? a b (? c d e))");
    assert_eq!(ex("a = b ? c : d"), "(= a (? b c d))");
    assert_eq!(ex("a || b ? c = 1 : d"), "(? (|| a b) (= c 1) d)");
    let ops = ["*=", "/=", "%=", "&=", "|=", "^=", "<<=", ">>="];
    let names = ["*", "/", "%", "&", "|", "^", "<<", ">>"];
    for (o, n) in ops.iter().zip(names) {
        assert_eq!(ex(&format!("x {o} 2")), format!("({n}= x 2)"));
    }
}

#[test]
fn unary_postfix_and_member_access() {
    assert_eq!(ex("-a * b"), "(* (neg a) b)");
    assert_eq!(ex("-a.x"), "(neg (. a x))");
    assert_eq!(ex("!~+a"), "(! (~ (pos a)))");
    assert_eq!(ex("- -a"), "(neg (neg a))");
    assert_eq!(ex("++a"), "(pre++ a)");
    assert_eq!(ex("--a[i]"), "(pre-- ([] a i))");
    assert_eq!(ex("a++ + b"), "(+ (post++ a) b)");
    assert_eq!(ex("a-- - --b"), "(- (post-- a) (pre-- b))");
    assert_eq!(ex("m[i][j]"), "([] ([] m i) j)");
    assert_eq!(ex("s.c[1].r"), "(. ([] (. s c) 1) r)");
    assert_eq!(ex("f(a, b + 1).x"), "(. (call f a (+ b 1)) x)");
    assert_eq!(ex("f()"), "(call f )");
    assert_eq!(ex("a[b[0]]"), "([] a ([] b 0))");
}

#[test]
fn casts_constructors_and_parentheses() {
    assert_eq!(ex("(float) a + b"), "(+ (cast float a) b)");
    assert_eq!(ex("(int)(a + b)"), "(cast int (+ a b))");
    assert_eq!(ex("(a) - b"), "(- a b)");
    assert_eq!(ex("(color) -x"), "(cast color (neg x))");
    assert_eq!(ex("float(x)"), "(float x)");
    assert_eq!(ex("color(1, 0.5, 0)"), "(color 1 0.5 0)");
    assert_eq!(ex("point(\"world\", 1, 2, 3)"), "(point \"world\" 1 2 3)");
    assert_eq!(ex("matrix(1)"), "(matrix 1)");
    assert_eq!(ex("(float(a))"), "(float a)");
    assert_eq!(ex("vector(0) * (normal) n"), "(* (vector 0) (cast normal n))");
}

#[test]
fn parenthesized_call_target_is_rejected() {
    // OSL calls only names; `(a)(b)` is not a call.
    parse_err("shader s() { (a)(b); }");
}

#[test]
fn comma_expressions_where_c_allows_them() {
    assert_eq!(ex("a = 1, b = 2"), "(, (= a 1) (= b 2))");
    assert_eq!(ex("f(a, (b, c))"), "(call f a (, b c))");
    assert_eq!(
        st("for (i = 0, j = 1; i < n; i++, j--) ;"),
        "(for (, (= i 0) (= j 1)) (< i n) (, (post++ i) (post-- j)) empty)"
    );
}

#[test]
fn literals_and_string_concatenation() {
    assert_eq!(ex("0x1F + 10"), "(+ 31 10)");
    assert_eq!(ex("1.5e2 + .25f"), "(+ 150.0 0.25)");
    assert_eq!(ex("\"ab\" \"cd\"  \"\\n\""), "\"abcd\\n\"");
    assert_eq!(ex("0xFFFFFFFF"), "-1");
}

#[test]
fn init_lists() {
    assert_eq!(st("float a[3] = {1, 2, 3};"), "(decl float a[3]={1 2 3})");
    assert_eq!(st("float a[] = {1, 2,};"), "(decl float a[]={1 2})");
    assert_eq!(st("S s = {1, {2, 3}};"), "(decl struct:S s={1 {2 3}})");
    assert_eq!(st("a = {1, 2};"), "(= a {1 2})");
}

// ------------------------------------------------------------ statements

#[test]
fn dangling_else_binds_to_nearest_if() {
    assert_eq!(st("if (a) if (b) x = 1; else x = 2;"), "(if a (if b (= x 1) (= x 2)))");
    assert_eq!(st("if (a) { if (b) x = 1; } else x = 2;"), "(if a {(if b (= x 1))} (= x 2))");
    assert_eq!(st("if (a) x; else if (b) y; else z;"), "(if a x (if b y z))");
    assert_eq!(st("while (a) if (b) x; else y;"), "(while a (if b x y))");
    assert_eq!(st("if (a) while (b) if (c) x; else y;"), "(if a (while b (if c x y)))");
    assert_eq!(st("if (a) for (;;) if (c) x; else y; else z;"), "(if a (for _ _ _ (if c x y)) z)");
}

#[test]
fn every_statement_kind() {
    assert_eq!(
        st("int i = 0, j, k[2]; for (int n = 0; n < 3; ++n) { continue; } while (i < 3) i++; \
            do { break; } while (0); ; return; return a + 1;"),
        "(decl int i=0 j k[2]) (for (decl int n=0) (< n 3) (pre++ n) {continue}) \
         (while (< i 3) (post++ i)) (do {break} 0) empty (return) (return (+ a 1))"
    );
    assert_eq!(st("for (;;) {}"), "(for _ _ _ {})");
    assert_eq!(st("{ { x; } }"), "{{x}}");
    assert_eq!(st("closure color c = 0;"), "(decl closure c=0)");
    assert_eq!(st("MyStruct s; struct MyStruct t;"), "(decl struct:MyStruct s) (decl struct:MyStruct t)");
    assert_eq!(st("color c = color(1); c.r = 2;"), "(decl color c=(color 1)) (= (. c r) 2)");
    assert_eq!(st("matrix m = 1; string s = \"a\";"), "(decl matrix m=1) (decl string s=\"a\")");
}

// ------------------------------------------------------------ items

#[test]
fn shader_with_params_metadata_and_outputs() {
    let (sm, tu) = parse_ok(
        "volume smoke [[ string help = \"a smoke\", int version = 2 ]] (\n\
           float density = 1 [[ string help = \"d\", float min = 0, float max = 10 ]],\n\
           output color Cout = color(0),\n\
           float knots[] = {0, 1, 2},\n\
           point pos = P,\n\
           string names[2] = {\"a\", \"b\"} [[ string help = \"n\" ]],\n\
         ) { Cout = density; }",
    );
    assert_eq!(tu.items.len(), 1);
    let Item::Shader(s) = &tu.items[0] else { panic!() };
    assert_eq!(s.kind, ShaderKind::Volume);
    assert_eq!(sm.snippet(s.kind_span), "volume");
    assert_eq!(s.name.name, "smoke");
    assert_eq!(sm.snippet(s.name.span), "smoke");
    assert_eq!(s.metadata.len(), 2);
    assert_eq!((ty(&s.metadata[0].ty), s.metadata[0].name.name.as_str()), ("string".into(), "help"));
    assert_eq!(sexp(&s.metadata[0].value), "\"a smoke\"");
    assert_eq!(sexp(&s.metadata[1].value), "2");
    assert_eq!(s.params.len(), 5);
    let p = &s.params[0];
    assert!(!p.is_output);
    assert_eq!((ty(&p.ty), p.name.name.as_str()), ("float".into(), "density"));
    assert_eq!(p.default.as_ref().map(sexp).as_deref(), Some("1"));
    let meta: Vec<_> = p.metadata.iter().map(|m| (m.name.name.clone(), sexp(&m.value))).collect();
    assert_eq!(
        meta,
        vec![("help".into(), "\"d\"".into()), ("min".into(), "0".into()), ("max".into(), "10".into())]
    );
    assert_eq!(
        sm.snippet(p.span),
        "float density = 1 [[ string help = \"d\", float min = 0, float max = 10 ]]"
    );
    assert!(s.params[1].is_output);
    assert_eq!(ty(&s.params[1].ty), "color");
    assert!(matches!(s.params[2].array, Some(ArraySuffix::Unsized(_))));
    assert_eq!(s.params[2].default.as_ref().map(sexp).as_deref(), Some("{0 1 2}"));
    assert_eq!(s.params[3].default.as_ref().map(sexp).as_deref(), Some("P"));
    assert!(matches!(&s.params[4].array, Some(ArraySuffix::Sized(n)) if sexp(n) == "2"));
    assert_eq!(s.params[4].metadata.len(), 1);
    assert_eq!(shader_body(&tu).len(), 1);
    assert!(sm.snippet(s.span).starts_with("volume smoke") && sm.snippet(s.span).ends_with("}"));
}

#[test]
fn all_shader_kinds_parse() {
    for (kw, kind) in [
        ("shader", ShaderKind::Shader),
        ("volume", ShaderKind::Volume),
        ("surface", ShaderKind::Surface),
        ("displacement", ShaderKind::Displacement),
        ("light", ShaderKind::Light),
    ] {
        let (_, tu) = parse_ok(&format!("{kw} k() {{}}"));
        let Item::Shader(s) = &tu.items[0] else { panic!() };
        assert_eq!(s.kind, kind);
        assert!(s.params.is_empty() && s.metadata.is_empty() && s.body.stmts.is_empty());
    }
}

#[test]
fn functions_and_structs() {
    let (sm, tu) = parse_ok(
        "struct Pair { float a, b; color c[2]; };\n\
         Pair make(float x, output float y, float k[]) { Pair p; y = x; return p; }\n\
         struct Pair twice(Pair p) { return p; }\n\
         void nothing() { }\n\
         closure color lobe(float g) { return henyey_greenstein(g); }\n\
         shader s() {}",
    );
    assert_eq!(tu.items.len(), 6);
    let Item::Struct(st) = &tu.items[0] else { panic!() };
    assert_eq!(st.name.name, "Pair");
    let fields: Vec<String> = st
        .fields
        .iter()
        .map(|f| format!("{} {}{}", ty(&f.ty), f.name.name, if f.array.is_some() { "[]" } else { "" }))
        .collect();
    assert_eq!(fields, vec!["float a", "float b", "color c[]"]);
    assert_eq!(sm.snippet(st.span), "struct Pair { float a, b; color c[2]; };");
    let Item::Function(f) = &tu.items[1] else { panic!() };
    assert_eq!((ty(&f.ret), f.name.name.as_str()), ("struct:Pair".into(), "make"));
    let params: Vec<(bool, String, String, bool)> =
        f.params.iter().map(|p| (p.is_output, ty(&p.ty), p.name.name.clone(), p.array.is_some())).collect();
    assert_eq!(
        params,
        vec![
            (false, "float".into(), "x".into(), false),
            (true, "float".into(), "y".into(), false),
            (false, "float".into(), "k".into(), true),
        ]
    );
    assert_eq!(
        f.body.as_ref().unwrap().stmts.iter().map(stmt_sexp).collect::<Vec<_>>(),
        vec!["(decl struct:Pair p)", "(= y x)", "(return p)"]
    );
    let Item::Function(f) = &tu.items[2] else { panic!() };
    assert_eq!(ty(&f.ret), "struct:Pair");
    let Item::Function(f) = &tu.items[3] else { panic!() };
    assert_eq!(ty(&f.ret), "void");
    let Item::Function(f) = &tu.items[4] else { panic!() };
    assert_eq!(ty(&f.ret), "closure");
}

#[test]
fn spans_cover_their_text() {
    let (sm, tu) = parse_ok("shader s() {\n  float x = a + b * 2;\n  x += 1;\n}");
    let body = shader_body(&tu);
    assert_eq!(sm.snippet(body[0].span), "float x = a + b * 2;");
    let StmtKind::Decl(d) = &body[0].kind else { panic!() };
    let init = d.vars[0].init.as_ref().unwrap();
    assert_eq!(sm.snippet(init.span), "a + b * 2");
    let ExprKind::Binary { rhs, .. } = &init.kind else { panic!() };
    assert_eq!(sm.snippet(rhs.span), "b * 2");
    assert_eq!(sm.snippet(d.vars[0].span), "x = a + b * 2");
    assert_eq!(sm.snippet(body[1].span), "x += 1;");
    let (_, line, col) = sm.location(body[1].span.lo).unwrap();
    assert_eq!((line, col), (3, 3));
}

// ------------------------------------------------------------ preprocessor

fn opts_with(virtual_files: &[(&str, &str)]) -> FrontEndOptions {
    FrontEndOptions {
        virtual_files: virtual_files.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect(),
        ..Default::default()
    }
}

#[test]
fn object_and_function_macros_expand() {
    assert_eq!(
        st(
            "#define TWO 2\n#define SQ(x) ((x) * (x))\n#define ADD(a, b) (a + b)\ny = SQ(TWO) + ADD(SQ(1), z);"
        ),
        "(= y (+ (* 2 2) (+ (* 1 1) z)))"
    );
    // A function-like macro name without `(` is left alone.
    assert_eq!(st("#define F(x) x\nF;"), "F");
    // Zero-parameter function-like macro.
    assert_eq!(st("#define Z() 7\nx = Z();"), "(= x 7)");
    // `#define F (x)` is object-like (space before the parenthesis).
    assert_eq!(st("#define F (x)\ny = F;"), "(= y x)");
    // Arguments with nested parentheses and commas inside them.
    assert_eq!(st("#define FIRST(a, b) a\nx = FIRST(f(1, 2), 3);"), "(= x (call f 1 2))");
}

#[test]
fn recursive_macros_do_not_loop() {
    assert_eq!(st("#define A B\n#define B A\nA;"), "A");
    assert_eq!(st("#define f(x) (x + f(x))\ny = f(1);"), "(= y (+ 1 (call f 1)))");
    assert_eq!(st("#define X X + 1\ny = X;"), "(= y (+ X 1))");
}

#[test]
fn stringify_and_paste() {
    assert_eq!(st("#define S(x) #x\ns = S(a  +  b);"), "(= s \"a + b\")");
    assert_eq!(st("#define CAT(a, b) a ## b\nCAT(foo, bar) = CAT(1, 2);"), "(= foobar 12)");
    assert_eq!(st("#define CAT(a, b) a ## b\nx = CAT(, y);"), "(= x y)");
}

#[test]
fn conditionals() {
    let src = "#define A 2\n\
               #if A > 1 && defined(A) && !defined B\nx = 1;\n#else\nx = 2;\n#endif\n\
               #ifdef B\nbad;\n#elif A == 2\ny = 1;\n#elif 1\nbad;\n#endif\n\
               #ifndef A\nbad;\n#else\nz = 1;\n#endif\n\
               #if 0\n#if 1\nbad;\n#endif\n#unknown_directive_is_skipped\n#endif\n\
               #if (3 * 4 % 5) == 2 ? 1 : 0\nw = 1;\n#endif\n\
               #if 0 && 1 / 0\nbad;\n#endif\n\
               #undef A\n#ifdef A\nbad;\n#endif\n\
               #if UNDEFINED_NAME\nbad;\n#endif";
    assert_eq!(st(src), "(= x 1) (= y 1) (= z 1) (= w 1)");
}

#[test]
fn predefined_and_command_line_defines() {
    let opts = FrontEndOptions { defines: vec![("LEVEL".into(), "3".into())], ..Default::default() };
    let (_, tu, diags) =
        parse_with("shader s() {\n#if defined(__OSL__) && LEVEL == 3\nx = __LINE__;\n#endif\n}", &opts);
    assert!(diags.is_empty());
    assert_eq!(shader_body(&tu.unwrap()).iter().map(stmt_sexp).collect::<Vec<_>>(), vec!["(= x 3)"]);
}

#[test]
fn virtual_include_keeps_spans_in_the_included_file() {
    let opts = opts_with(&[("lib.h", "// header\n\nfloat helper(float x)\n{\n    return x * 2;\n}\n")]);
    let (sm, tu, diags) = parse_with("#include \"lib.h\"\nshader s() { y = helper(1); }", &opts);
    assert!(diags.is_empty(), "{}", report::render(&diags, &sm, false));
    let tu = tu.unwrap();
    assert_eq!(tu.items.len(), 2);
    let Item::Function(f) = &tu.items[0] else { panic!() };
    let (file, line, col) = sm.location(f.name.span.lo).unwrap();
    assert_eq!((sm.file(file).name.as_str(), line, col), ("lib.h", 3, 7));
    let (file, line, _) = sm.location(f.body.as_ref().unwrap().stmts[0].span.lo).unwrap();
    assert_eq!((sm.file(file).name.as_str(), line), ("lib.h", 5));
    let Item::Shader(s) = &tu.items[1] else { panic!() };
    let (file, line, _) = sm.location(s.span.lo).unwrap();
    assert_eq!((sm.file(file).name.as_str(), line), ("test.osl", 2));
}

#[test]
fn errors_after_includes_and_expansion_point_at_the_right_place() {
    // A syntax error inside an included file names that file and line.
    let opts = opts_with(&[("bad.h", "float f()\n{\n    return 1 +;\n}\n")]);
    let (sm, _, diags) = parse_with("#include \"bad.h\"\nshader s() {}", &opts);
    assert_eq!(diags.len(), 1);
    let (file, line, col) = sm.location(diags[0].primary_span().lo).unwrap();
    assert_eq!((sm.file(file).name.as_str(), line, col), ("bad.h", 3, 15));
    // A bad token produced by a macro points into the macro body, with the
    // invocation as a secondary label.
    let (sm, diags) = parse_err("#define BAD ) \nshader s() {\n  x = BAD;\n}");
    let d = &diags[0];
    let (_, line, col) = sm.location(d.primary_span().lo).unwrap();
    assert_eq!((line, col), (1, 13));
    let site = d.labels.iter().find(|l| !l.primary).expect("a secondary label");
    assert_eq!(sm.snippet(site.span), "BAD");
    assert_eq!(sm.location(site.span.lo).unwrap().1, 3);
}

#[test]
fn expression_spans_through_macros_stay_in_one_file() {
    let opts = opts_with(&[("k.h", "#define K 2.0\n")]);
    let (sm, tu, diags) = parse_with("#include \"k.h\"\nshader s() {\n  x = K * y;\n}", &opts);
    assert!(diags.is_empty());
    let tu = tu.unwrap();
    let StmtKind::Expr(e) = &shader_body(&tu)[0].kind else { panic!() };
    let ExprKind::Assign { value, .. } = &e.kind else { panic!() };
    // The whole product spans its invocation site in test.osl...
    assert_eq!(sm.snippet(value.span), "K * y");
    // ...while the literal itself points into the macro body in k.h.
    let ExprKind::Binary { lhs, .. } = &value.kind else { panic!() };
    let (file, line, col) = sm.location(lhs.span.lo).unwrap();
    assert_eq!((sm.file(file).name.as_str(), line, col), ("k.h", 1, 11));
}

#[test]
fn pragma_once_and_include_guards() {
    let opts = opts_with(&[
        ("once.h", "#pragma once\nstruct A { float x; };\n"),
        ("guard.h", "#ifndef GUARD_H\n#define GUARD_H\nstruct B { float y; };\n#endif\n"),
    ]);
    let src =
        "#include \"once.h\"\n#include \"once.h\"\n#include \"guard.h\"\n#include \"guard.h\"\nshader s() {}";
    let (_, tu, diags) = parse_with(src, &opts);
    assert!(diags.is_empty());
    assert_eq!(tu.unwrap().items.len(), 3);
}

#[test]
fn include_cycles_are_errors() {
    let opts = opts_with(&[("a.h", "#include \"b.h\"\n"), ("b.h", "#include \"a.h\"\n")]);
    let (sm, tu, diags) = parse_with("#include \"a.h\"\nshader s() {}", &opts);
    assert!(tu.is_none());
    assert_eq!(diags.len(), 1);
    assert_eq!(diags[0].message, "`#include` cycle: a.h -> b.h -> a.h");
    let (file, line, _) = sm.location(diags[0].primary_span().lo).unwrap();
    assert_eq!((sm.file(file).name.as_str(), line), ("b.h", 1));
}

#[test]
fn includes_search_own_folder_then_paths_then_virtual() {
    let root = std::env::temp_dir().join(format!("nimbus-syntax-test-{}", std::process::id()));
    let main_dir = root.join("main");
    let inc_dir = root.join("inc");
    std::fs::create_dir_all(&main_dir).unwrap();
    std::fs::create_dir_all(&inc_dir).unwrap();
    std::fs::write(main_dir.join("local.h"), "struct Local { float a; };\n").unwrap();
    std::fs::write(inc_dir.join("local.h"), "struct Wrong { float a; };\n").unwrap();
    std::fs::write(inc_dir.join("shared.h"), "struct Shared { float b; };\n").unwrap();
    std::fs::write(
        main_dir.join("main.osl"),
        "#include \"local.h\"\n#include \"shared.h\"\n#include \"virt.h\"\nshader s() {}\n",
    )
    .unwrap();
    let opts = FrontEndOptions {
        include_paths: vec![inc_dir.clone()],
        virtual_files: vec![("virt.h".into(), "struct Virt { float c; };\n".into())],
        defines: vec![],
        implicit_includes: vec![],
    };
    let mut sm = SourceMap::new();
    let (tu, diags) = parse_file(&mut sm, &main_dir.join("main.osl"), &opts);
    std::fs::remove_dir_all(&root).ok();
    assert!(diags.is_empty(), "{}", report::render(&diags, &sm, false));
    let names: Vec<String> = tu
        .unwrap()
        .items
        .iter()
        .filter_map(|i| if let Item::Struct(s) = i { Some(s.name.name.clone()) } else { None })
        .collect();
    assert_eq!(names, vec!["Local", "Shared", "Virt"]);
}

#[test]
fn missing_main_file_is_a_diagnostic() {
    let mut sm = SourceMap::new();
    let (tu, diags) =
        parse_file(&mut sm, std::path::Path::new("no/such/file.osl"), &FrontEndOptions::default());
    assert!(tu.is_none());
    assert_eq!(diags.len(), 1);
    assert!(diags[0].message.starts_with("cannot read `no/such/file.osl`"), "{}", diags[0].message);
    let text = report::render(&diags, &sm, false);
    assert!(text.starts_with("error: cannot read `no/such/file.osl`"), "{text}");
}

#[test]
fn several_syntax_errors_are_reported() {
    let (_, diags) = parse_err("shader s() {\n  x = 1 +;\n  y = (2;\n  z = 3;\n  w = ];\n}\n");
    assert_eq!(diags.len(), 3, "{diags:#?}");
}

#[test]
fn over_deep_nesting_is_an_error_not_a_crash() {
    let deep = format!("shader s() {{ x = {}1{}; }}", "(".repeat(5000), ")".repeat(5000));
    let (_, diags) = parse_err(&deep);
    assert!(diags[0].message.contains("nested too deeply"));
    let long = format!("shader s() {{ x = {}1; }}", "-".repeat(10000));
    let (_, diags) = parse_err(&long);
    assert!(diags[0].message.contains("too complex"));
}

#[test]
fn library_shaders_parse_cleanly() {
    let lib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib");
    let mut n = 0;
    let mut entries: Vec<_> =
        std::fs::read_dir(&lib).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).collect();
    entries.sort();
    for path in entries {
        if path.extension().is_none_or(|e| e != "osl") {
            continue;
        }
        let mut sm = SourceMap::new();
        let opts = FrontEndOptions { include_paths: vec![lib.clone()], ..Default::default() };
        let (tu, diags) = parse_file(&mut sm, &path, &opts);
        assert!(diags.is_empty(), "{}:\n{}", path.display(), report::render(&diags, &sm, false));
        let tu = tu.unwrap();
        let shaders = tu.items.iter().filter(|i| matches!(i, Item::Shader(_))).count();
        assert_eq!(shaders, 1, "{}: one shader per file", path.display());
        for item in &tu.items {
            if let Item::Shader(s) = item {
                assert!(s.metadata.iter().any(|m| m.name.name == "help"), "{}: shader help", path.display());
                for p in &s.params {
                    assert!(p.default.is_some(), "{}: `{}` has a default", path.display(), p.name.name);
                    assert!(
                        p.metadata.iter().any(|m| m.name.name == "help"),
                        "{}: `{}` has help",
                        path.display(),
                        p.name.name
                    );
                }
            }
        }
        n += 1;
    }
    assert!(n >= 10, "at least 10 library shaders, found {n}");
}

#[test]
fn root_volume_has_the_multiple_scattering_controls() {
    let lib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shaders/lib");
    let mut sm = SourceMap::new();
    let opts = FrontEndOptions { include_paths: vec![lib.clone()], ..Default::default() };
    let (tu, _) = parse_file(&mut sm, &lib.join("root_volume.osl"), &opts);
    let tu = tu.unwrap();
    let Some(Item::Shader(s)) = tu.items.iter().find(|i| matches!(i, Item::Shader(_))) else { panic!() };
    assert_eq!(s.kind, ShaderKind::Volume);
    let defaults: Vec<(String, String)> = s
        .params
        .iter()
        .filter(|p| p.name.name.starts_with("ms_"))
        .map(|p| (p.name.name.clone(), sexp(p.default.as_ref().unwrap())))
        .collect();
    assert_eq!(
        defaults,
        vec![
            ("ms_octaves".into(), "8".into()),
            ("ms_attenuation".into(), "0.5".into()),
            ("ms_contribution".into(), "0.5".into()),
            ("ms_eccentricity".into(), "0.5".into()),
        ]
    );
}

#[test]
fn functions_generated_by_multi_line_macros() {
    // The pattern of production OSL libraries: one macro body, continued
    // over lines, instantiated per type (a struct, and a type renamed by a
    // macro).
    let src = "struct vector2 { float x; float y; };\n\
               #define vector3 point\n\
               #define SCALE_FN(T) \\\n\
                 T scale_by(T v, float k) \\\n\
                 { \\\n\
                   T r = v; /* copy */ \\\n\
               \\\n\
                   for (int i = 0; i <= (int)k; i++) { \\\n\
                     r *= 2.0; \\\n\
                   } \\\n\
                   return r; \\\n\
                 }\n\
               SCALE_FN(float)\n\
               SCALE_FN(vector2)\n\
               SCALE_FN(vector3)\n\
               #undef vector3\n\
               shader s(vector3 v = 0) { }\n";
    let (sm, tu) = parse_ok(src);
    let rets: Vec<String> = tu
        .items
        .iter()
        .filter_map(|i| {
            if let Item::Function(f) = i { Some(format!("{} {}", ty(&f.ret), f.name.name)) } else { None }
        })
        .collect();
    assert_eq!(rets, vec!["float scale_by", "struct:vector2 scale_by", "point scale_by"]);
    // After `#undef`, `vector3` is a plain name again (a struct type name).
    let Some(Item::Shader(s)) = tu.items.last() else { panic!() };
    assert_eq!(ty(&s.params[0].ty), "struct:vector3");
    // Nodes made of expanded tokens span the invocation.
    let Item::Function(f) = &tu.items[1] else { panic!() };
    assert_eq!(sm.snippet(f.span), "SCALE_FN(float)");
    let StmtKind::For { body, .. } = &f.body.as_ref().unwrap().stmts[1].kind else { panic!() };
    assert_eq!(stmt_sexp(body), "{(*= r 2.0)}");
}

#[test]
fn redefinition_warns_but_parses() {
    let (sm, tu, diags) = parse_with(
        "#define K 1\n#define K 1\n#define K 2\nshader s() { x = K; }",
        &FrontEndOptions::default(),
    );
    assert!(tu.is_some(), "warnings do not stop parsing");
    assert_eq!(diags.len(), 1, "an identical redefinition is silent");
    assert!(!diags[0].is_error());
    assert_eq!(diags[0].message, "macro `K` redefined");
    assert_eq!(sm.location(diags[0].primary_span().lo).unwrap().1, 3);
    let prev = diags[0].labels.iter().find(|l| !l.primary).unwrap();
    assert_eq!(sm.location(prev.span.lo).unwrap().1, 2);
}

#[test]
fn file_and_line_macros_and_warning_directive() {
    let (sm, tu, diags) = parse_with(
        "#warning careful\nshader s() {\n  f = __FILE__;\n  l = __LINE__;\n}",
        &FrontEndOptions::default(),
    );
    assert_eq!(diags.len(), 1);
    assert_eq!(diags[0].message, "#warning careful");
    assert!(!diags[0].is_error());
    let tu = tu.unwrap();
    let got: Vec<String> = shader_body(&tu).iter().map(stmt_sexp).collect();
    assert_eq!(got, vec!["(= f \"test.osl\")", "(= l 4)"]);
    drop(sm);
}

#[test]
fn deep_if_expressions_are_errors_not_crashes() {
    let src = format!("#if {}1\n#endif\nshader s() {{}}", "1 ? 1 : ".repeat(2000));
    let (_, diags) = parse_err(&src);
    assert!(diags[0].message.contains("nested too deeply"), "{}", diags[0].message);
    let src = format!("#if {}1{}\n#endif\nshader s() {{}}", "(".repeat(2000), ")".repeat(2000));
    let (_, diags) = parse_err(&src);
    assert!(diags[0].message.contains("nested too deeply"), "{}", diags[0].message);
}

#[test]
fn self_referential_macro_arguments_terminate() {
    // Exponential growth is cut off by the expansion budget, not the stack.
    let mut src = String::from("#define D0 x x\n");
    for i in 1..40 {
        src.push_str(&format!("#define D{i} D{} D{}\n", i - 1, i - 1));
    }
    src.push_str("shader s() { D39; }");
    let (_, diags) = parse_err(&src);
    assert!(diags.iter().any(|d| d.message.contains("too many tokens")), "{diags:#?}");
}

#[test]
fn shader_kinds_are_contextual_names_as_in_osl() {
    // `light`, `volume`, `surface`, ... are only special before a shader name.
    assert_eq!(
        st("float light = 1; volume = light * 2; surface(1);"),
        "(decl float light=1) (= volume (* light 2)) (call surface 1)"
    );
    // Metadata may also follow the parameter list, as OSL's grammar allows.
    let (_, tu) = parse_ok("surface plain (float k = 1) [[ string help = \"late\" ]] { }");
    let Item::Shader(s) = &tu.items[0] else { panic!() };
    assert_eq!(s.kind, ShaderKind::Surface);
    assert_eq!(s.metadata.len(), 1);
    assert_eq!(sexp(&s.metadata[0].value), "\"late\"");
}

#[test]
fn function_parameters_take_no_defaults_or_metadata() {
    let (sm, diags) =
        parse_err("float f(float x = 1, float y [[ string help = \"h\" ]]) { return x; }\nshader s() {}");
    let msgs: Vec<&str> = diags.iter().map(|d| d.message.as_str()).collect();
    assert_eq!(
        msgs,
        vec![
            "function parameter `x` cannot have a default value",
            "function parameter `y` cannot have metadata"
        ]
    );
    assert_eq!(sm.snippet(diags[0].primary_span()), "1");
    assert_eq!(sm.snippet(diags[1].primary_span()), "string help = \"h\"");
}

#[test]
fn long_but_reasonable_expressions_and_tables_parse() {
    // A 1000-term sum is deep but within the limit, and drops fine.
    let sum = vec!["a"; 1000].join(" + ");
    let (_, tu) = parse_ok(&format!("shader s() {{ x = {sum}; }}"));
    assert_eq!(shader_body(&tu).len(), 1);
    // A long table of negative numbers is flat, whatever its length.
    let table: Vec<String> = (0..5000).map(|i| format!("-{i}.5")).collect();
    let (_, tu) = parse_ok(&format!("shader s(float t[] = {{ {} }}) {{ }}", table.join(", ")));
    let Item::Shader(s) = &tu.items[0] else { panic!() };
    let Some(Expr { kind: ExprKind::InitList(items), .. }) = &s.params[0].default else { panic!() };
    assert_eq!(items.len(), 5000);
    assert_eq!(sexp(&items[4999]), "(neg 4999.5)");
}

#[test]
fn virtual_files_include_virtual_files_not_the_working_directory() {
    let opts =
        opts_with(&[("outer.h", "#include \"inner.h\"\n"), ("inner.h", "struct Inner { float a; };\n")]);
    let (_, tu, diags) = parse_with("#include \"outer.h\"\nshader s() {}", &opts);
    assert!(diags.is_empty());
    assert_eq!(tu.unwrap().items.len(), 2);
    // Cargo.toml exists in the working directory of tests, but a virtual
    // file has no folder, so it is not found from there.
    let opts = opts_with(&[("outer.h", "#include \"Cargo.toml\"\n")]);
    let (_, _, diags) = parse_with("#include \"outer.h\"\nshader s() {}", &opts);
    assert_eq!(diags.len(), 1);
    assert_eq!(diags[0].message, "cannot find include file `Cargo.toml`");
}

#[test]
fn line_directives_and_markers_are_accepted() {
    assert_eq!(st("#line 40 \"gen.osl\"\n# 12 \"other.osl\" 2\n#\nx = 1;"), "(= x 1)");
}
