//! A small builder for hand-written IR modules, and helpers to run them
//! through the JIT at both optimisation levels.

#![allow(dead_code)]

use nimbus_jit::{CompiledShader, Jit, JitOptions, OptLevel, RunResult, ShaderGlobals};
use nimbus_lang::ast::ShaderKind;
use nimbus_lang::interp::{InterpOptions, NoFields, ShaderInputs, Value, run_shader};
use nimbus_lang::ir::*;
use nimbus_lang::span::Span;
use nimbus_lang::types::Type;

pub type H = Handle<Expression>;

/// Builds one function; statements go into the innermost open block.
pub struct FB {
    pub f: Function,
    blocks: Vec<Block>,
}

impl FB {
    pub fn shader(name: &str) -> FB {
        FB {
            f: Function::new(name, FunctionKind::Shader(ShaderKind::Volume), Type::VOID, Span::DUMMY),
            blocks: vec![Block::new()],
        }
    }

    pub fn user(name: &str, result: Type) -> FB {
        FB { f: Function::new(name, FunctionKind::User, result, Span::DUMMY), blocks: vec![Block::new()] }
    }

    fn push(&mut self, s: Statement) {
        self.blocks.last_mut().unwrap().push(s, Span::DUMMY);
    }

    /// Adds an expression, emitting it in the current block if it needs it.
    pub fn x(&mut self, e: Expression, ty: Type) -> H {
        let needs = !e.needs_no_emit()
            && !matches!(
                &e,
                Expression::Access { base, .. } | Expression::AccessIndex { base, .. } | Expression::AccessMatrix { base, .. }
                    if self.is_ptr(*base)
            );
        let h = self.f.add_expr(e, ty, Span::DUMMY);
        if needs {
            self.push(Statement::Emit(Range::new_inclusive(h, h)));
        }
        h
    }

    fn is_ptr(&self, h: H) -> bool {
        match &self.f.expressions[h] {
            Expression::Local(_) | Expression::Argument(_) | Expression::Global(_) => true,
            Expression::Access { base, .. }
            | Expression::AccessIndex { base, .. }
            | Expression::AccessMatrix { base, .. } => self.is_ptr(*base),
            _ => false,
        }
    }

    pub fn int(&mut self, i: i32) -> H {
        self.x(Expression::Literal(Literal::Int(i)), Type::INT)
    }
    pub fn float(&mut self, v: f32) -> H {
        self.x(Expression::Literal(Literal::Float(v)), Type::FLOAT)
    }
    pub fn color(&mut self, t: [f32; 3]) -> H {
        self.x(Expression::Literal(Literal::Triple(t)), Type::COLOR)
    }
    pub fn lit(&mut self, l: Literal, ty: Type) -> H {
        self.x(Expression::Literal(l), ty)
    }

    pub fn local(&mut self, name: &str, ty: Type) -> H {
        let l = self.f.locals.append(LocalVariable { name: name.into(), ty, span: Span::DUMMY }, Span::DUMMY);
        self.x(Expression::Local(l), ty)
    }

    pub fn global(&mut self, g: Global) -> H {
        self.x(Expression::Global(g), g.ty())
    }

    /// Adds an argument; `default` (if any) is stored by its default block.
    pub fn arg(&mut self, name: &str, ty: Type, is_output: bool, default: Option<Literal>) -> H {
        let i = self.f.arguments.len() as u32;
        let p = self.f.add_expr(Expression::Argument(i), ty, Span::DUMMY);
        let block = default.clone().map(|d| {
            let v = self.f.add_expr(Expression::Literal(d), ty, Span::DUMMY);
            let mut b = Block::new();
            b.push(Statement::Store { pointer: p, value: v }, Span::DUMMY);
            b
        });
        self.f.arguments.push(Argument {
            name: name.into(),
            ty,
            is_output,
            default: block,
            default_value: default,
            unsized_array: false,
            metadata: Vec::new(),
            span: Span::DUMMY,
        });
        p
    }

    /// An argument whose default block is built by `body` (may read
    /// earlier arguments).
    pub fn arg_with(&mut self, name: &str, ty: Type, is_output: bool, body: impl FnOnce(&mut FB, H)) -> H {
        let i = self.f.arguments.len() as u32;
        let p = self.f.add_expr(Expression::Argument(i), ty, Span::DUMMY);
        self.blocks.push(Block::new());
        body(self, p);
        let b = self.blocks.pop().unwrap();
        self.f.arguments.push(Argument {
            name: name.into(),
            ty,
            is_output,
            default: Some(b),
            default_value: None,
            unsized_array: false,
            metadata: Vec::new(),
            span: Span::DUMMY,
        });
        p
    }

    pub fn load(&mut self, p: H) -> H {
        let ty = self.f.expr_type(p);
        self.x(Expression::Load { pointer: p }, ty)
    }

    pub fn bin(&mut self, op: BinaryOp, a: H, b: H) -> H {
        use BinaryOp::*;
        let ty = match op {
            Eq | Ne | Lt | Le | Gt | Ge | LogicalAnd | LogicalOr => Type::INT,
            _ => self.f.expr_type(a),
        };
        self.x(Expression::Binary { op, left: a, right: b }, ty)
    }

    pub fn un(&mut self, op: UnaryOp, a: H) -> H {
        let ty = if op == UnaryOp::Not { Type::INT } else { self.f.expr_type(a) };
        self.x(Expression::Unary { op, operand: a }, ty)
    }

    pub fn convert(&mut self, a: H, to: Type) -> H {
        self.x(Expression::Convert { operand: a, to }, to)
    }

    pub fn compose(&mut self, parts: &[H], ty: Type) -> H {
        self.x(Expression::Compose { components: parts.to_vec() }, ty)
    }

    pub fn index(&mut self, base: H, i: H) -> H {
        let bt = self.f.expr_type(base);
        let ty = if bt.is_array() { bt.element() } else { Type::FLOAT };
        self.x(Expression::Access { base, index: i }, ty)
    }

    pub fn field(&mut self, base: H, i: u32, ty: Type) -> H {
        self.x(Expression::AccessIndex { base, index: i }, ty)
    }

    pub fn store(&mut self, p: H, v: H) {
        self.push(Statement::Store { pointer: p, value: v });
    }

    pub fn ret(&mut self, v: Option<H>) {
        self.push(Statement::Return { value: v });
    }
    pub fn brk(&mut self) {
        self.push(Statement::Break);
    }
    pub fn cont(&mut self) {
        self.push(Statement::Continue);
    }

    pub fn if_(&mut self, c: H, accept: impl FnOnce(&mut FB), reject: impl FnOnce(&mut FB)) {
        self.blocks.push(Block::new());
        accept(self);
        let a = self.blocks.pop().unwrap();
        self.blocks.push(Block::new());
        reject(self);
        let r = self.blocks.pop().unwrap();
        self.push(Statement::If { condition: c, accept: a, reject: r });
    }

    /// `body`, then `continuing` which may return a `break_if` condition.
    pub fn loop_(&mut self, body: impl FnOnce(&mut FB), continuing: impl FnOnce(&mut FB) -> Option<H>) {
        self.blocks.push(Block::new());
        body(self);
        let b = self.blocks.pop().unwrap();
        self.blocks.push(Block::new());
        let break_if = continuing(self);
        let c = self.blocks.pop().unwrap();
        self.push(Statement::Loop { body: b, continuing: c, break_if });
    }

    pub fn call(&mut self, f: Handle<Function>, args: &[H], result_ty: Option<Type>) -> Option<H> {
        let result = result_ty.map(|t| self.f.add_expr(Expression::CallResult, t, Span::DUMMY));
        self.push(Statement::Call { function: f, arguments: args.to_vec(), result });
        result
    }

    /// `for (i = from; i < to; i += 1) body(i_value)` over a fresh local.
    pub fn for_range(&mut self, from: i32, to: i32, body: impl FnOnce(&mut FB, H)) {
        let i = self.local("i", Type::INT);
        let f = self.int(from);
        self.store(i, f);
        self.loop_(
            |b| {
                let iv = b.load(i);
                let t = b.int(to);
                let c = b.bin(BinaryOp::Lt, iv, t);
                let nc = b.un(UnaryOp::Not, c);
                b.if_(nc, |b| b.brk(), |_| {});
                let iv = b.load(i);
                body(b, iv);
            },
            |b| {
                let iv = b.load(i);
                let one = b.int(1);
                let n = b.bin(BinaryOp::Add, iv, one);
                b.store(i, n);
                None
            },
        );
    }

    pub fn finish(mut self) -> Function {
        self.f.body = self.blocks.pop().unwrap();
        self.f
    }
}

/// A module whose shader is `shader`, plus user functions.
pub fn module(shader: FB, users: Vec<Function>) -> Module {
    let mut m = Module::default();
    for u in users {
        m.functions.append(u, Span::DUMMY);
    }
    let s = m.functions.append(shader.finish(), Span::DUMMY);
    m.shader = Some(s);
    m
}

pub const LEVELS: [OptLevel; 2] = [OptLevel::None, OptLevel::Speed];

pub fn compile(m: &Module, level: OptLevel) -> CompiledShader {
    Jit::compile(m, &JitOptions { opt_level: level, verify: true, ..JitOptions::default() })
        .unwrap_or_else(|e| panic!("compile at {level:?}: {e}"))
}

/// Runs `m` at both levels with the given params; asserts both agree
/// bit for bit and returns the result.
pub fn run_both(m: &Module, globals: &ShaderGlobals, params: &[Option<Literal>], budget: u64) -> RunResult {
    let mut results = Vec::new();
    for level in LEVELS {
        let s = compile(m, level);
        results.push(s.run(globals, params, budget).unwrap());
    }
    assert_eq!(bits(&results[0]), bits(&results[1]), "opt levels disagree");
    let r = results.pop().unwrap();
    differential(m, globals, params, budget, &r);
    r
}

/// A module compiled once at both levels, for running many points.
pub struct Both<'m> {
    pub m: &'m Module,
    pub shaders: Vec<CompiledShader>,
}

impl<'m> Both<'m> {
    pub fn new(m: &'m Module) -> Both<'m> {
        let shaders: Vec<CompiledShader> = LEVELS.iter().map(|l| compile(m, *l)).collect();
        // Every builtin has a typed shim or inline code now: nothing may
        // go through the generic, allocating path.
        for s in &shaders {
            assert_eq!(s.generic_builtins(), Vec::<&str>::new(), "builtins left on the generic shim");
        }
        Both { m, shaders }
    }

    /// As [`run_both`] without recompiling.
    pub fn check(&self, globals: &ShaderGlobals, params: &[Option<Literal>], budget: u64) -> RunResult {
        let mut results: Vec<RunResult> =
            self.shaders.iter().map(|s| s.run(globals, params, budget).unwrap()).collect();
        assert_eq!(bits(&results[0]), bits(&results[1]), "opt levels disagree");
        let r = results.pop().unwrap();
        differential(self.m, globals, params, budget, &r);
        r
    }
}

pub fn to_value(l: &Literal) -> Value {
    match l {
        Literal::Int(i) => Value::Int(*i),
        Literal::Float(x) => Value::Float(*x),
        Literal::Triple(t) => Value::Triple(*t),
        Literal::Matrix(m) => Value::Matrix(*m),
        Literal::String(s) => Value::String(s.clone()),
        Literal::Aggregate(a) => Value::Aggregate(a.iter().map(to_value).collect()),
        Literal::NullClosure => Value::Closure(nimbus_lang::closure::ClosureValue::NULL),
    }
}

/// The reference interpreter on the same module must agree with the JIT
/// bit for bit (every operation in these tests is the same IEEE operation
/// in both), including the safety counters.
fn differential(
    m: &Module,
    globals: &ShaderGlobals,
    params: &[Option<Literal>],
    budget: u64,
    jit: &RunResult,
) {
    let inputs = ShaderInputs { params: params.iter().map(|p| p.as_ref().map(to_value)).collect() };
    let opts = InterpOptions { loop_budget: budget, lookup: &NoFields };
    let r = run_shader(m, &inputs, globals, &opts).unwrap_or_else(|e| panic!("interpreter: {e}"));
    let want: Vec<(String, Value)> = jit.outputs.iter().map(|(n, l)| (n.clone(), to_value(l))).collect();
    let fmt = |o: &[(String, Value)]| format!("{o:?}").replace("NaN", "nan");
    assert_eq!(fmt(&r.outputs), fmt(&want), "interpreter and JIT outputs differ");
    for ((_, a), (_, b)) in r.outputs.iter().zip(&want) {
        assert_eq!(value_bits(a), value_bits(b), "bit patterns differ");
    }
    // Debug text, so NaN equals NaN.
    assert_eq!(format!("{:?}", r.ci), format!("{:?}", jit.ci), "Ci differs");
    assert_eq!(r.stats.index_clamps, jit.stats.index_clamps, "index clamp counts differ");
    assert_eq!(r.stats.budget_stopped, jit.stats.budget_stops > 0, "budget stops differ");
    assert_eq!(r.stats.nan_results, jit.stats.nonfinite_results, "non-finite counts differ");
}

/// Bits of a float, with every NaN made the canonical quiet NaN: which NaN
/// payload and sign an operation returns depends on operand order at the
/// machine level and carries no meaning, so it is the one difference the
/// differential tests allow.
pub fn fbits(x: f32) -> u32 {
    if x.is_nan() { 0x7fc0_0000 } else { x.to_bits() }
}

fn value_bits(v: &Value) -> Vec<u32> {
    match v {
        Value::Int(i) => vec![*i as u32],
        Value::Float(x) => vec![fbits(*x)],
        Value::Triple(t) => t.iter().map(|x| fbits(*x)).collect(),
        Value::Matrix(m) => m.iter().map(|x| fbits(*x)).collect(),
        Value::Aggregate(a) => a.iter().flat_map(value_bits).collect(),
        _ => vec![],
    }
}

/// A bit-exact rendering of a result (-0 included; NaNs canonical, see
/// [`fbits`]).
pub fn bits(r: &RunResult) -> String {
    fn lit(l: &Literal) -> String {
        match l {
            Literal::Float(x) => format!("{:08x}", x.to_bits()),
            Literal::Triple(t) => {
                t.iter().map(|x| format!("{:08x}", x.to_bits())).collect::<Vec<_>>().join(",")
            }
            Literal::Matrix(m) => {
                m.iter().map(|x| format!("{:08x}", x.to_bits())).collect::<Vec<_>>().join(",")
            }
            Literal::Aggregate(a) => a.iter().map(lit).collect::<Vec<_>>().join(";"),
            other => format!("{other:?}"),
        }
    }
    let outs: Vec<String> = r.outputs.iter().map(|(n, l)| format!("{n}={}", lit(l))).collect();
    format!("{} ci={:?} stats={:?}", outs.join(" "), r.ci, r.stats)
}

pub fn out<'a>(r: &'a RunResult, name: &str) -> &'a Literal {
    &r.outputs.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no output {name}")).1
}

pub fn out_f(r: &RunResult, name: &str) -> f32 {
    match out(r, name) {
        Literal::Float(x) => *x,
        l => panic!("{name} is {l:?}"),
    }
}

pub fn out_i(r: &RunResult, name: &str) -> i32 {
    match out(r, name) {
        Literal::Int(x) => *x,
        l => panic!("{name} is {l:?}"),
    }
}

pub fn out_t(r: &RunResult, name: &str) -> [f32; 3] {
    match out(r, name) {
        Literal::Triple(x) => *x,
        l => panic!("{name} is {l:?}"),
    }
}

/// The shader library's folder (`shaders/lib`), on the include path of
/// [`front_end`].
pub fn lib_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shaders/lib")
}

/// Every shader of the library, checked, by file name in name order. At
/// least 10, so a wrong folder cannot make a library test pass over nothing.
pub fn library_modules() -> Vec<(String, Module)> {
    let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(lib_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "osl"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 10, "expected the shipped library, found {paths:?}");
    paths
        .iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let m = front_end(&name, &std::fs::read_to_string(p).unwrap());
            (name, m)
        })
        .collect()
}

/// Parses and checks `text` (named `name`) with the library on the
/// include path; panics with the diagnostics on error.
pub fn front_end(name: &str, text: &str) -> Module {
    use nimbus_lang::parser::{FrontEndOptions, parse_str};
    let mut sm = nimbus_lang::span::SourceMap::default();
    let opts = FrontEndOptions { include_paths: vec![lib_dir()], ..FrontEndOptions::default() };
    let (unit, diags) = parse_str(&mut sm, name, text, &opts);
    let unit = unit.unwrap_or_else(|| panic!("{name}: parse failed: {diags:?}"));
    let (module, diags) = nimbus_lang::check::check(&unit);
    module.unwrap_or_else(|| panic!("{name}: check failed: {diags:?}"))
}

/// Every group of the library (`shaders/groups/*.group`), linked and
/// optimized with no fields offered (every layer on its instance values and
/// defaults, as `nimbus bench jit` compiles them), named `group:NAME`.
pub fn library_groups() -> Vec<(String, Module)> {
    use nimbus_lang::group::{self, LibraryResolver, LinkOptions};
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shaders/groups");
    let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "group"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 3, "expected the shipped groups, found {paths:?}");
    paths
        .iter()
        .map(|p| {
            let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
            let mut sm = nimbus_lang::span::SourceMap::default();
            let text = std::fs::read_to_string(p).unwrap();
            let id = sm.add(p.display().to_string(), text).unwrap();
            let (g, diags) = group::parse(&sm, id);
            let g = g.unwrap_or_else(|| panic!("{stem}: {diags:?}"));
            let mut r = LibraryResolver::new(&mut sm, &dir);
            let linked = group::link(&g, &LinkOptions { fields: Vec::new(), optimize: true }, &mut |req| {
                r.resolve(req)
            });
            (format!("group:{stem}"), linked.unwrap_or_else(|d| panic!("{stem}: {d:?}")).module)
        })
        .collect()
}
