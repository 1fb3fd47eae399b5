//! Agreement with values computed by a real OSL (1.15 in Blender's Cycles).
//!
//! `/work/shared/reference/osl/values.json` holds OSL expressions over a
//! point `p`, the result type, and OSL's printed (`%.9g`, so exact float32)
//! values. A tiny evaluator below parses each expression (calls, string and
//! number literals, `p`, `p[i]`, `point(a, b, c)`, `+ - * /`) and maps each
//! call onto `nimbus_lang_exec::library`, choosing the float or triple overload
//! by the entry's `type`, as OSL does. It is general on purpose: the
//! held-back set uses the same forms with other points and constants.
//!
//! Per family the test prints the worst absolute error and the number of
//! bit-exact matches, and asserts the tolerance stated at each test.

use nimbus_lang_exec::library::color;
use nimbus_lang_exec::library::noise::{self, NoiseKind};
use nimbus_lang_exec::library::spline::{self, Basis};
use serde_json::Value as Json;

const VALUES: &str = "/work/shared/reference/osl/values.json";

/// The reference data lives outside the repository; the path can be
/// overridden (e.g. to point at the held-back set).
fn values_path() -> String {
    std::env::var("NIMBUS_OSL_VALUES").unwrap_or_else(|_| VALUES.to_string())
}

#[derive(Clone, Debug)]
enum Val {
    F(f32),
    V([f32; 3]),
    S(String),
    Knots(Vec<f32>),
    VKnots(Vec<[f32; 3]>),
}

struct Env {
    p: [f32; 3],
    /// The knot array `k` declared by the entry's `pre` statement, if any.
    k: Option<Val>,
    /// The type the result is assigned to: "float", "color", "vector", ...
    ty: String,
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl<'a> Parser<'a> {
    fn new(s: &'a str) -> Self {
        Parser { s: s.as_bytes(), i: 0 }
    }
    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }
    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.s.get(self.i).copied()
    }
    fn eat(&mut self, c: u8) -> Result<(), String> {
        if self.peek() == Some(c) {
            self.i += 1;
            Ok(())
        } else {
            Err(format!("expected '{}' at {}", c as char, self.i))
        }
    }
    fn ident(&mut self) -> String {
        self.ws();
        let st = self.i;
        while self.i < self.s.len() && (self.s[self.i].is_ascii_alphanumeric() || self.s[self.i] == b'_') {
            self.i += 1;
        }
        String::from_utf8_lossy(&self.s[st..self.i]).into_owned()
    }
    fn number(&mut self) -> Result<f32, String> {
        self.ws();
        let st = self.i;
        while self.i < self.s.len() && (self.s[self.i].is_ascii_digit() || b".eE+-".contains(&self.s[self.i]))
        {
            // A sign only inside an exponent.
            if (self.s[self.i] == b'+' || self.s[self.i] == b'-')
                && !(self.i > st && (self.s[self.i - 1] | 0x20) == b'e')
            {
                break;
            }
            self.i += 1;
        }
        let t = std::str::from_utf8(&self.s[st..self.i]).unwrap();
        t.parse::<f32>().map_err(|e| format!("bad number {t:?}: {e}"))
    }

    fn expr(&mut self, env: &Env) -> Result<Val, String> {
        let mut v = self.term(env)?;
        while let Some(c @ (b'+' | b'-')) = self.peek() {
            self.i += 1;
            let r = self.term(env)?;
            v = arith(c, v, r)?;
        }
        Ok(v)
    }
    fn term(&mut self, env: &Env) -> Result<Val, String> {
        let mut v = self.atom(env)?;
        while let Some(c @ (b'*' | b'/')) = self.peek() {
            self.i += 1;
            let r = self.atom(env)?;
            v = arith(c, v, r)?;
        }
        Ok(v)
    }
    fn atom(&mut self, env: &Env) -> Result<Val, String> {
        match self.peek() {
            Some(b'"') => {
                self.i += 1;
                let st = self.i;
                while self.i < self.s.len() && self.s[self.i] != b'"' {
                    self.i += 1;
                }
                let t = String::from_utf8_lossy(&self.s[st..self.i]).into_owned();
                self.eat(b'"')?;
                Ok(Val::S(t))
            }
            Some(b'(') => {
                self.i += 1;
                let v = self.expr(env)?;
                self.eat(b')')?;
                Ok(v)
            }
            Some(b'-') => {
                self.i += 1;
                arith(b'-', Val::F(0.0), self.atom(env)?)
            }
            Some(c) if c.is_ascii_digit() || c == b'.' => Ok(Val::F(self.number()?)),
            Some(_) => {
                let name = self.ident();
                if name.is_empty() {
                    return Err(format!("unexpected character at {}", self.i));
                }
                if self.peek() == Some(b'(') {
                    self.i += 1;
                    let mut args = Vec::new();
                    if self.peek() != Some(b')') {
                        loop {
                            args.push(self.expr(env)?);
                            if self.peek() == Some(b',') {
                                self.i += 1;
                            } else {
                                break;
                            }
                        }
                    }
                    self.eat(b')')?;
                    call(&name, &args, env)
                } else {
                    let base = match name.as_str() {
                        "p" => Val::V(env.p),
                        "k" => env.k.clone().ok_or("no knot array declared")?,
                        _ => return Err(format!("unknown variable {name}")),
                    };
                    if self.peek() == Some(b'[') {
                        self.i += 1;
                        let idx = self.number()? as usize;
                        self.eat(b']')?;
                        match base {
                            Val::V(v) if idx < 3 => Ok(Val::F(v[idx])),
                            _ => Err("bad index".into()),
                        }
                    } else {
                        Ok(base)
                    }
                }
            }
            None => Err("unexpected end".into()),
        }
    }
}

fn arith(op: u8, a: Val, b: Val) -> Result<Val, String> {
    let f = |x: f32, y: f32| match op {
        b'+' => x + y,
        b'-' => x - y,
        b'*' => x * y,
        _ => x / y,
    };
    Ok(match (a, b) {
        (Val::F(x), Val::F(y)) => Val::F(f(x, y)),
        (Val::V(x), Val::V(y)) => Val::V([f(x[0], y[0]), f(x[1], y[1]), f(x[2], y[2])]),
        (Val::V(x), Val::F(y)) => Val::V(x.map(|c| f(c, y))),
        (Val::F(x), Val::V(y)) => Val::V(y.map(|c| f(x, c))),
        _ => return Err("bad operands".into()),
    })
}

fn triple(ty: &str) -> bool {
    matches!(ty, "color" | "vector" | "point" | "normal")
}

fn call(name: &str, args: &[Val], env: &Env) -> Result<Val, String> {
    use Val::*;
    let tri = triple(&env.ty);
    // Generic noise: noise(kind, domain...) / pnoise(kind, domain..., period...).
    let kind_of = |s: &str| NoiseKind::from_name(s).ok_or(format!("unknown noise {s:?}"));
    let (kind, rest, periodic) = match (name, args.first()) {
        ("noise", Some(S(k))) => (kind_of(k)?, &args[1..], false),
        ("pnoise", Some(S(k))) => (kind_of(k)?, &args[1..], true),
        ("noise", _) => (NoiseKind::UPerlin, args, false),
        ("snoise", _) => (NoiseKind::Perlin, args, false),
        ("cellnoise", _) => (NoiseKind::Cell, args, false),
        ("hashnoise", _) => (NoiseKind::Hash, args, false),
        ("pnoise", _) => (NoiseKind::UPerlin, args, true),
        ("psnoise", _) => (NoiseKind::Perlin, args, true),
        _ => return other_call(name, args, env),
    };
    let r = match (periodic, rest) {
        (false, [F(x)]) => {
            if tri {
                V(noise::vnoise1(kind, *x))
            } else {
                F(noise::noise1(kind, *x))
            }
        }
        (false, [F(x), F(y)]) => {
            if tri {
                V(noise::vnoise2(kind, *x, *y))
            } else {
                F(noise::noise2(kind, *x, *y))
            }
        }
        (false, [V(p)]) => {
            if tri {
                V(noise::vnoise3(kind, *p))
            } else {
                F(noise::noise3(kind, *p))
            }
        }
        (false, [V(p), F(t)]) => {
            if tri {
                V(noise::vnoise4(kind, *p, *t))
            } else {
                F(noise::noise4(kind, *p, *t))
            }
        }
        (true, [F(x), F(px)]) => {
            if tri {
                V(noise::vpnoise1(kind, *x, *px))
            } else {
                F(noise::pnoise1(kind, *x, *px))
            }
        }
        (true, [F(x), F(y), F(px), F(py)]) => {
            if tri {
                V(noise::vpnoise2(kind, *x, *y, *px, *py))
            } else {
                F(noise::pnoise2(kind, *x, *y, *px, *py))
            }
        }
        (true, [V(p), V(pp)]) => {
            if tri {
                V(noise::vpnoise3(kind, *p, *pp))
            } else {
                F(noise::pnoise3(kind, *p, *pp))
            }
        }
        (true, [V(p), F(t), V(pp), F(pt)]) => {
            if tri {
                V(noise::vpnoise4(kind, *p, *t, *pp, *pt))
            } else {
                F(noise::pnoise4(kind, *p, *t, *pp, *pt))
            }
        }
        _ => return Err(format!("no overload of {name} for {rest:?}")),
    };
    Ok(r)
}

fn other_call(name: &str, args: &[Val], _env: &Env) -> Result<Val, String> {
    use Val::*;
    match (name, args) {
        ("point" | "vector" | "color" | "normal", [F(a), F(b), F(c)]) => Ok(V([*a, *b, *c])),
        ("point" | "vector" | "color" | "normal", [F(a)]) => Ok(V([*a; 3])),
        _ => extra_call(name, args),
    }
}

fn extra_call(name: &str, args: &[Val]) -> Result<Val, String> {
    use Val::*;
    match (name, args) {
        ("spline", [S(b), F(x), Knots(k)]) => Ok(F(spline::spline(Basis::from_name(b), *x, k))),
        ("spline", [S(b), F(x), VKnots(k)]) => Ok(V(spline::spline3(Basis::from_name(b), *x, k))),
        ("splineinverse", [S(b), F(y), Knots(k)]) => Ok(F(spline::splineinverse(Basis::from_name(b), *y, k))),
        ("blackbody", [F(t)]) => Ok(V(color::blackbody(*t))),
        _ => Err(format!("unsupported call {name}({args:?})")),
    }
}

/// Parses a `pre` statement `float k[N] = {a, b, ...};` (or `color`).
fn parse_pre(pre: &str) -> Result<Val, String> {
    let open = pre.find('{').ok_or("no '{' in pre")?;
    let close = pre.rfind('}').ok_or("no '}' in pre")?;
    let env = Env { p: [0.0; 3], k: None, ty: "float".into() };
    let body = &pre[open + 1..close];
    let mut p = Parser::new(body);
    let mut items = Vec::new();
    loop {
        items.push(p.expr(&env)?);
        if p.peek() == Some(b',') {
            p.i += 1;
        } else {
            break;
        }
    }
    if pre.trim_start().starts_with("float") {
        items
            .into_iter()
            .map(|v| match v {
                Val::F(x) => Ok(x),
                _ => Err("float knot expected".to_string()),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Val::Knots)
    } else {
        items
            .into_iter()
            .map(|v| match v {
                Val::V(x) => Ok(x),
                Val::F(x) => Ok([x; 3]),
                _ => Err("triple knot expected".to_string()),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Val::VKnots)
    }
}

struct Entry {
    expr: String,
    ty: String,
    p: [f32; 3],
    value: Vec<f32>,
    pre: Option<String>,
}

fn load() -> Vec<Entry> {
    let path = values_path();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let json: Json = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let arr = json.as_array().expect("top level is an array");
    arr.iter()
        .map(|e| {
            let f = |v: &Json| v.as_f64().expect("number") as f32;
            let p = e["p"].as_array().expect("p");
            let value = match &e["value"] {
                Json::Array(a) => a.iter().map(f).collect(),
                v => vec![f(v)],
            };
            Entry {
                expr: e["expr"].as_str().expect("expr").to_string(),
                ty: e["type"].as_str().expect("type").to_string(),
                p: [f(&p[0]), f(&p[1]), f(&p[2])],
                value,
                pre: e.get("pre").and_then(|v| v.as_str()).map(str::to_string),
            }
        })
        .collect()
}

fn eval(e: &Entry) -> Result<Vec<f32>, String> {
    let env = Env { p: e.p, k: e.pre.as_deref().map(parse_pre).transpose()?, ty: e.ty.clone() };
    let mut parser = Parser::new(&e.expr);
    let v = parser.expr(&env)?;
    if parser.peek().is_some() {
        return Err(format!("trailing input in {:?}", e.expr));
    }
    Ok(match v {
        Val::F(x) => vec![x],
        Val::V(v) => v.to_vec(),
        other => return Err(format!("non-numeric result {other:?}")),
    })
}

/// Checks every entry whose expression `selects`, with per-component
/// tolerance `abs_tol + rel_tol*|expected|`. Returns (count, bit-exact count,
/// worst absolute error, worst relative error).
fn check_family(
    family: &str,
    selects: impl Fn(&str) -> bool,
    abs_tol: f32,
    rel_tol: f32,
) -> (usize, usize, f32, f32) {
    let entries = load();
    let (mut n, mut exact, mut worst_abs, mut worst_rel) = (0, 0, 0.0f32, 0.0f32);
    let mut failures = Vec::new();
    for e in entries.iter().filter(|e| selects(&e.expr)) {
        n += 1;
        let got = match eval(e) {
            Ok(g) => g,
            Err(msg) => {
                failures.push(format!("{} [{}] at {:?}: {msg}", e.expr, e.ty, e.p));
                continue;
            }
        };
        if got.len() != e.value.len() {
            failures.push(format!("{}: arity {} vs {}", e.expr, got.len(), e.value.len()));
            continue;
        }
        let mut all_exact = true;
        for (g, w) in got.iter().zip(&e.value) {
            let err = (g - w).abs();
            worst_abs = worst_abs.max(err);
            if *w != 0.0 {
                worst_rel = worst_rel.max(err / w.abs());
            }
            all_exact &= g.to_bits() == w.to_bits() || (*g == 0.0 && *w == 0.0);
            if err.is_nan() || err > abs_tol + rel_tol * w.abs() {
                failures
                    .push(format!("{} [{}] at p={:?}: got {got:?}, OSL {:?}", e.expr, e.ty, e.p, e.value));
                break;
            }
        }
        exact += all_exact as usize;
    }
    println!(
        "{family}: {n} values, {exact} bit-exact, worst abs error {worst_abs:e}, worst rel error {worst_rel:e}"
    );
    assert!(n > 0, "{family}: no reference values selected");
    assert!(failures.is_empty(), "{family}: {} of {n} disagree:\n{}", failures.len(), failures.join("\n"));
    (n, exact, worst_abs, worst_rel)
}

fn is_noise(expr: &str) -> bool {
    ["noise(", "snoise(", "cellnoise(", "hashnoise(", "pnoise(", "psnoise("]
        .iter()
        .any(|f| expr.starts_with(f))
}

/// Noise: the algorithms are OSL's, operation for operation, so we demand
/// bit-equality for every value (the 1e-6 fallback tolerance the data's
/// README allows is not needed).
#[test]
fn noise_matches_osl_bit_exactly() {
    let (n, exact, _, _) = check_family("noise", is_noise, 0.0, 0.0);
    assert_eq!(n, exact);
}

/// Spline: OSL's evaluation order is reproduced, so bit-equality.
#[test]
fn spline_matches_osl_bit_exactly() {
    let (n, exact, _, _) = check_family("spline", |e| e.starts_with("spline"), 0.0, 0.0);
    assert_eq!(n, exact);
}

/// Blackbody: OSL's table method with OIIO's fast_expm1/fast_cbrt,
/// reproduced exactly; the only operation not under our control is the
/// platform `powf` used to build the table, so the assertion allows 1e-6
/// relative (achieved: bit-exact with glibc).
#[test]
fn blackbody_matches_osl() {
    check_family("blackbody", |e| e.starts_with("blackbody"), 0.0, 1e-6);
}
