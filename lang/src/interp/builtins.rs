//! Pure builtins, dispatched by name and by the IR types of the call.
//!
//! The overload is identified by the result type (and the argument shapes):
//! float forms act on floats, triple forms act per component, with float
//! arguments promoted to triples as OSL does (`mix(color, color, float)`).
//! Int forms exist for `abs min max clamp sign`.
//!
//! Numerics follow OSL's "safe" definitions (OIIO `fmath.h`):
//! `sqrt(x<0) = 0`, `inversesqrt(x<=0) = 0`, `log` family clamps its
//! argument into [FLT_MIN, FLT_MAX], `pow(x, 0) = 1`, `pow(0, y) = 0`,
//! `pow(x<0, non-integer) = 0`, `asin`/`acos` clamp to [-1, 1],
//! `fmod(x, 0) = 0`, `normalize(0) = 0`.
//!
//! Builtins whose exact values come from OSL's tables and algorithms
//! (noise family, `spline`, `blackbody`, `luminance` and colour spaces)
//! belong to [`crate::library`]; until it provides them the interpreter
//! answers with an error naming the builtin, never a guess.

use super::ops::{float_div, float_mod};
use super::value::{IDENTITY, Value, mat_inverse};
use crate::types::{BaseType, Type};

/// The matrix from named space `name` to common space, if Nimbus knows the
/// space. In a Nimbus volume, "common", "world", "object" and "shader" are
/// all world space (the renderer gives volume shaders world-space P), so
/// these are the identity; camera-dependent spaces are not known to a
/// shader evaluation.
pub fn transform_space_matrix(name: &str) -> Option<[f32; 16]> {
    match name {
        "common" | "world" | "object" | "shader" => Some(IDENTITY),
        _ => None,
    }
}

fn safe_sqrt(x: f32) -> f32 {
    if x >= 0.0 { x.sqrt() } else { 0.0 }
}

fn safe_inversesqrt(x: f32) -> f32 {
    if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 }
}

fn log_clamp(x: f32) -> f32 {
    // NaN stays NaN, as in OIIO.
    x.clamp(f32::MIN_POSITIVE, f32::MAX)
}

fn safe_pow(x: f32, y: f32) -> f32 {
    if y == 0.0 {
        return 1.0;
    }
    if x == 0.0 {
        return 0.0;
    }
    if x < 0.0 && y != y.floor() {
        return 0.0;
    }
    x.powf(y)
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    if x < e0 {
        0.0
    } else if x >= e1 {
        1.0
    } else {
        let t = (x - e0) / (e1 - e0);
        (3.0 - 2.0 * t) * (t * t)
    }
}

/// stdosl.h's `linearstep`: clamp, then scale; `step` when the edges meet.
fn linearstep(e0: f32, e1: f32, x: f32) -> f32 {
    if e0 != e1 {
        let xc = osl_max(osl_min(x, e1), e0);
        (xc - e0) / (e1 - e0)
    } else {
        step(e0, x)
    }
}

fn step(edge: f32, x: f32) -> f32 {
    if x < edge { 0.0 } else { 1.0 }
}

/// stdosl.h's `smooth_linearstep`.
fn smooth_linearstep(e0: f32, e1: f32, x_: f32, eps_: f32) -> f32 {
    if e0 == e1 {
        return step(e0, x_);
    }
    let rampup = |x: f32, r: f32| float_div(0.5, r) * x * x;
    let width_inv = float_div(1.0, e1 - e0);
    let eps = eps_ * width_inv;
    let x = (x_ - e0) * width_inv;
    if x <= -eps {
        0.0
    } else if x >= eps && x <= 1.0 - eps {
        x
    } else if x >= 1.0 + eps {
        1.0
    } else if x < eps {
        rampup(x + eps, 2.0 * eps)
    } else {
        1.0 - rampup(1.0 + eps - x, 2.0 * eps)
    }
}

/// C++ `std::min(a, b)`: `b < a ? b : a` (so a NaN `a` is kept).
pub fn osl_min(a: f32, b: f32) -> f32 {
    if b < a { b } else { a }
}

/// C++ `std::max(a, b)`: `a < b ? b : a`.
pub fn osl_max(a: f32, b: f32) -> f32 {
    if a < b { b } else { a }
}

fn sign(x: f32) -> f32 {
    if x < 0.0 {
        -1.0
    } else if x > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// The float function of a component-wise builtin, or `None`.
fn scalar_fn(name: &str, n: usize) -> Option<fn(&[f32]) -> f32> {
    let f: fn(&[f32]) -> f32 = match (name, n) {
        ("sin", 1) => |a| a[0].sin(),
        ("cos", 1) => |a| a[0].cos(),
        ("tan", 1) => |a| a[0].tan(),
        ("asin", 1) => |a| a[0].clamp(-1.0, 1.0).asin(),
        ("acos", 1) => |a| a[0].clamp(-1.0, 1.0).acos(),
        ("atan", 1) => |a| a[0].atan(),
        ("atan2", 2) => |a| a[0].atan2(a[1]),
        ("sinh", 1) => |a| a[0].sinh(),
        ("cosh", 1) => |a| a[0].cosh(),
        ("tanh", 1) => |a| a[0].tanh(),
        ("exp", 1) => |a| a[0].exp(),
        ("exp2", 1) => |a| a[0].exp2(),
        ("expm1", 1) => |a| a[0].exp_m1(),
        ("log", 1) => |a| log_clamp(a[0]).ln(),
        ("log", 2) => |a| float_div(log_clamp(a[0]).ln(), log_clamp(a[1]).ln()),
        ("log2", 1) => |a| log_clamp(a[0]).log2(),
        ("log10", 1) => |a| log_clamp(a[0]).log10(),
        ("pow", 2) => |a| safe_pow(a[0], a[1]),
        ("sqrt", 1) => |a| safe_sqrt(a[0]),
        ("inversesqrt", 1) => |a| safe_inversesqrt(a[0]),
        ("cbrt", 1) => |a| a[0].cbrt(),
        ("abs" | "fabs", 1) => |a| a[0].abs(),
        ("sign", 1) => |a| sign(a[0]),
        ("floor", 1) => |a| a[0].floor(),
        ("ceil", 1) => |a| a[0].ceil(),
        // C `roundf`: halves away from zero.
        ("round", 1) => |a| a[0].round(),
        ("trunc", 1) => |a| a[0].trunc(),
        ("fmod", 2) => |a| float_mod(a[0], a[1]),
        // stdosl.h: `a - b*floor(a/b)` with OSL's safe division, so
        // mod(a, 0) == a.
        ("mod", 2) => |a| a[0] - a[1] * float_div(a[0], a[1]).floor(),
        ("min", 2) => |a| osl_min(a[0], a[1]),
        ("max", 2) => |a| osl_max(a[0], a[1]),
        // stdosl.h: max(min(x, hi), lo), so lo wins when lo > hi.
        ("clamp", 3) => |a| osl_max(osl_min(a[0], a[2]), a[1]),
        ("mix", 3) => |a| a[0] * (1.0 - a[2]) + a[1] * a[2],
        ("step", 2) => |a| step(a[0], a[1]),
        ("smoothstep", 3) => |a| smoothstep(a[0], a[1], a[2]),
        ("smooth_linearstep", 4) => |a| smooth_linearstep(a[0], a[1], a[2], a[3]),
        ("linearstep", 3) => |a| linearstep(a[0], a[1], a[2]),
        ("radians", 1) => |a| a[0] * (std::f32::consts::PI / 180.0),
        ("degrees", 1) => |a| a[0] * (180.0 / std::f32::consts::PI),
        // stdosl.h: sqrt(a*a + b*b), not a scaled hypot.
        ("hypot", 2) => |a| (a[0] * a[0] + a[1] * a[1]).sqrt(),
        ("hypot", 3) => |a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt(),
        _ => return None,
    };
    Some(f)
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale3(a: [f32; 3], s: f32) -> [f32; 3] {
    a.map(|x| x * s)
}

fn length(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

fn normalize(a: [f32; 3]) -> [f32; 3] {
    let l = length(a);
    if l == 0.0 { [0.0; 3] } else { a.map(|x| x / l) }
}

/// `p * M` for a point (homogeneous, divided by w unless w is 0 or 1).
pub fn transform_point(m: &[f32; 16], p: [f32; 3]) -> [f32; 3] {
    let r = |c: usize| p[0] * m[c] + p[1] * m[4 + c] + p[2] * m[8 + c] + m[12 + c];
    let (x, y, z, w) = (r(0), r(1), r(2), r(3));
    if w != 0.0 && w != 1.0 { [x / w, y / w, z / w] } else { [x, y, z] }
}

/// `v * M` for a direction (upper 3x3).
pub fn transform_vector(m: &[f32; 16], v: [f32; 3]) -> [f32; 3] {
    let r = |c: usize| v[0] * m[c] + v[1] * m[4 + c] + v[2] * m[8 + c];
    [r(0), r(1), r(2)]
}

/// Normals transform by the inverse transpose.
pub fn transform_normal(m: &[f32; 16], n: [f32; 3]) -> [f32; 3] {
    let inv = mat_inverse(m);
    let r = |row: usize| n[0] * inv[row * 4] + n[1] * inv[row * 4 + 1] + n[2] * inv[row * 4 + 2];
    [r(0), r(1), r(2)]
}

fn transform_by(result: Type, m: &[f32; 16], p: [f32; 3]) -> Value {
    Value::Triple(match result.base {
        BaseType::Point => transform_point(m, p),
        BaseType::Normal => transform_normal(m, p),
        _ => transform_vector(m, p),
    })
}

fn needs_library(name: &str) -> String {
    format!(
        "builtin `{name}` needs OSL-exact numerics from nimbus_lang::library, which does not provide it yet; \
         the interpreter will not approximate it"
    )
}

/// Evaluates pure builtin `name` on `args` for a call whose result has type
/// `result` (see the module docs). Errors name the builtin and the problem.
pub fn call_pure_builtin(name: &str, args: &[Value], result: Type) -> Result<Value, String> {
    let bad_args = || {
        let kinds: Vec<&str> = args.iter().map(Value::kind_name).collect();
        format!("builtin `{name}` does not take ({}) returning {result}", kinds.join(", "))
    };
    // Int forms.
    if result == Type::INT && args.iter().all(|a| matches!(a, Value::Int(_))) {
        let i: Vec<i32> = args.iter().filter_map(Value::as_int).collect();
        match (name, i.as_slice()) {
            ("abs", [a]) => return Ok(Value::Int(a.wrapping_abs())),
            ("sign", [a]) => return Ok(Value::Int(a.signum())),
            ("min", [a, b]) => return Ok(Value::Int(*a.min(b))),
            ("max", [a, b]) => return Ok(Value::Int(*a.max(b))),
            ("fabs", [a]) => return Ok(Value::Int(a.wrapping_abs())),
            ("clamp", [x, lo, hi]) => return Ok(Value::Int((*x).min(*hi).max(*lo))),
            ("fmod", [a, b]) => return Ok(Value::Int(super::ops::int_mod(*a, *b))),
            // stdosl.h: a - b*(int)floor(a/b) with OSL's int division, so
            // mod(a, 0) == a and the sign follows the dividend.
            ("mod", [a, b]) => {
                return Ok(Value::Int(a.wrapping_sub(b.wrapping_mul(super::ops::int_div(*a, *b)))));
            }
            ("select", [x, y, c]) => return Ok(Value::Int(if *c != 0 { *y } else { *x })),
            _ => {}
        }
    }
    // Component-wise float and triple forms.
    if let Some(f) = scalar_fn(name, args.len()) {
        if result.is_triple() {
            let t: Vec<[f32; 3]> =
                args.iter().map(Value::as_triple).collect::<Option<_>>().ok_or_else(bad_args)?;
            let out: [f32; 3] = std::array::from_fn(|c| {
                let lane: Vec<f32> = t.iter().map(|a| a[c]).collect();
                f(&lane)
            });
            return Ok(Value::Triple(out));
        }
        if result == Type::FLOAT {
            let x: Vec<f32> = args.iter().map(Value::as_float).collect::<Option<_>>().ok_or_else(bad_args)?;
            return Ok(Value::Float(f(&x)));
        }
        return Err(bad_args());
    }
    let t = |i: usize| args.get(i).and_then(Value::as_triple).ok_or_else(bad_args);
    let fl = |i: usize| args.get(i).and_then(Value::as_float).ok_or_else(bad_args);
    let s = |i: usize| args.get(i).and_then(Value::as_str).ok_or_else(bad_args);
    let int = |b: bool| Value::Int(b as i32);
    Ok(match (name, args.len()) {
        ("isnan", 1) => int(fl(0)?.is_nan()),
        ("isinf", 1) => int(fl(0)?.is_infinite()),
        ("isfinite", 1) => int(fl(0)?.is_finite()),
        ("dot", 2) => Value::Float(dot(t(0)?, t(1)?)),
        ("cross", 2) => {
            let (a, b) = (t(0)?, t(1)?);
            Value::Triple([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
        }
        ("length", 1) => Value::Float(length(t(0)?)),
        ("distance", 2) => Value::Float(length(sub3(t(0)?, t(1)?))),
        ("normalize", 1) => Value::Triple(normalize(t(0)?)),
        // stdosl.h: dot(I, Nref) > 0 ? -N : N.
        ("faceforward", 3) => {
            let n = t(0)?;
            Value::Triple(if dot(t(1)?, t(2)?) > 0.0 { n.map(|x| -x) } else { n })
        }
        // select(x, y, cond): cond != 0 ? y : x, per component for a
        // triple condition.
        ("select", 3) => {
            if result.is_triple() {
                let (x, y) = (t(0)?, t(1)?);
                let c = match &args[2] {
                    Value::Triple(c) => *c,
                    other => [other.as_float().ok_or_else(bad_args)?; 3],
                };
                Value::Triple(std::array::from_fn(|i| if c[i] != 0.0 { y[i] } else { x[i] }))
            } else {
                let c = args[2].as_float().ok_or_else(bad_args)?;
                Value::Float(if c != 0.0 { fl(1)? } else { fl(0)? })
            }
        }
        // stdosl.h: distance from q to the segment a-b.
        ("distance", 3) => {
            let (a, b, q) = (t(0)?, t(1)?, t(2)?);
            let d = sub3(b, a);
            let dd = dot(d, d);
            if dd == 0.0 {
                Value::Float(length(sub3(q, a)))
            } else {
                let tt = osl_max(osl_min(float_div(dot(sub3(q, a), d), dd), 1.0), 0.0);
                let c = [a[0] + tt * d[0], a[1] + tt * d[1], a[2] + tt * d[2]];
                Value::Float(length(sub3(q, c)))
            }
        }
        ("rotate", 3 | 4) => {
            let p = t(0)?;
            let angle = fl(1)?;
            let (a, axis) = if args.len() == 4 {
                let (a, b) = (t(2)?, t(3)?);
                (a, normalize(sub3(b, a)))
            } else {
                ([0.0; 3], normalize(t(2)?))
            };
            Value::Triple(rotate(p, angle, a, axis))
        }
        ("inverse", 1) => Value::Matrix(mat_inverse(&args[0].as_matrix().ok_or_else(bad_args)?)),
        ("arraylength", 1) => match &args[0] {
            Value::Aggregate(items) => Value::Int(i32::try_from(items.len()).unwrap_or(i32::MAX)),
            _ => return Err(bad_args()),
        },
        ("noise" | "snoise" | "cellnoise" | "hashnoise" | "pnoise" | "psnoise", _) => {
            noise(name, args, result)?
        }
        ("spline", _) => spline(args, result)?,
        ("splineinverse", _) => splineinverse(args)?,
        ("reflect", 2) => {
            let (i, n) = (t(0)?, t(1)?);
            Value::Triple(sub3(i, scale3(n, 2.0 * dot(n, i))))
        }
        ("refract", 3) => {
            let (i, n, eta) = (t(0)?, t(1)?, fl(2)?);
            let idn = dot(i, n);
            let k = 1.0 - eta * eta * (1.0 - idn * idn);
            Value::Triple(if k < 0.0 {
                [0.0; 3]
            } else {
                sub3(scale3(i, eta), scale3(n, eta * idn + k.sqrt()))
            })
        }
        ("determinant", 1) => {
            let m = args[0].as_matrix().ok_or_else(bad_args)?;
            Value::Float(determinant(&m))
        }
        ("transpose", 1) => {
            let m = args[0].as_matrix().ok_or_else(bad_args)?;
            Value::Matrix(std::array::from_fn(|i| m[(i % 4) * 4 + i / 4]))
        }
        ("transform", 2) => match &args[0] {
            Value::Matrix(m) => transform_by(result, m, t(1)?),
            Value::String(to) => {
                let m =
                    transform_space_matrix(to).ok_or_else(|| format!("transform: unknown space \"{to}\""))?;
                // common -> `to` is the inverse of `to` -> common.
                transform_by(result, &mat_inverse(&m), t(1)?)
            }
            _ => return Err(bad_args()),
        },
        ("transform", 3) => {
            let (from, to) = (s(0)?, s(1)?);
            let a =
                transform_space_matrix(from).ok_or_else(|| format!("transform: unknown space \"{from}\""))?;
            let b = transform_space_matrix(to).ok_or_else(|| format!("transform: unknown space \"{to}\""))?;
            transform_by(result, &super::value::mat_mul(&a, &mat_inverse(&b)), t(2)?)
        }
        ("matrix", 1) if result == Type::MATRIX => {
            let sp = s(0)?;
            Value::Matrix(
                transform_space_matrix(sp).ok_or_else(|| format!("matrix: unknown space \"{sp}\""))?,
            )
        }
        ("matrix", 2) if result == Type::MATRIX => {
            let (from, to) = (s(0)?, s(1)?);
            let a =
                transform_space_matrix(from).ok_or_else(|| format!("matrix: unknown space \"{from}\""))?;
            let b = transform_space_matrix(to).ok_or_else(|| format!("matrix: unknown space \"{to}\""))?;
            Value::Matrix(super::value::mat_mul(&a, &mat_inverse(&b)))
        }
        ("strlen", 1) => Value::Int(i32::try_from(s(0)?.len()).unwrap_or(i32::MAX)),
        ("concat", _) => {
            let mut out = String::new();
            for i in 0..args.len() {
                out.push_str(s(i)?);
            }
            Value::String(out)
        }
        ("startswith", 2) => int(s(0)?.starts_with(s(1)?)),
        ("endswith", 2) => int(s(0)?.ends_with(s(1)?)),
        ("stoi", 1) => Value::Int(parse_leading_int(s(0)?)),
        ("stof", 1) => Value::Float(parse_leading_float(s(0)?)),
        ("substr", 2 | 3) => {
            let st = s(0)?;
            let len = st.len() as i64;
            let mut start = i64::from(args[1].as_int().ok_or_else(bad_args)?);
            if start < 0 {
                start += len;
            }
            let start = start.clamp(0, len);
            let n = match args.get(2) {
                Some(v) => i64::from(v.as_int().ok_or_else(bad_args)?),
                None => len,
            };
            let end = (start + n.max(0)).min(len);
            // Byte offsets as OSL; a cut inside a UTF-8 sequence yields the
            // replacement character rather than a panic.
            Value::String(String::from_utf8_lossy(&st.as_bytes()[start as usize..end as usize]).into_owned())
        }
        ("blackbody" | "wavelength_color" | "luminance" | "erf" | "erfc" | "hash", _) => {
            return Err(needs_library(name));
        }
        _ => {
            if scalar_fn(name, 1).is_some() || scalar_fn(name, 2).is_some() || scalar_fn(name, 3).is_some() {
                return Err(bad_args());
            }
            return Err(format!("builtin `{name}` is not implemented by the interpreter"));
        }
    })
}

/// stdosl.h's `rotate`: about `axis` (unit) through point `a`.
fn rotate(p: [f32; 3], angle: f32, a: [f32; 3], axis: [f32; 3]) -> [f32; 3] {
    let (sinang, cosang) = (angle.sin(), angle.cos());
    let cosang1 = 1.0 - cosang;
    let [x, y, z] = axis;
    let m = [
        x * x + (1.0 - x * x) * cosang,
        x * y * cosang1 + z * sinang,
        x * z * cosang1 - y * sinang,
        0.0,
        x * y * cosang1 - z * sinang,
        y * y + (1.0 - y * y) * cosang,
        y * z * cosang1 + x * sinang,
        0.0,
        x * z * cosang1 + y * sinang,
        y * z * cosang1 - x * sinang,
        z * z + (1.0 - z * z) * cosang,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
    ];
    let r = transform_vector(&m, sub3(p, a));
    [r[0] + a[0], r[1] + a[1], r[2] + a[2]]
}

/// The noise family through `crate::library::noise`. The kind comes from
/// the builtin's name or, for a leading name string, from that name; the
/// dimension from the argument shapes (float, float+float, point,
/// point+float), periodic forms followed by as many period arguments.
fn noise(name: &str, args: &[Value], result: Type) -> Result<Value, String> {
    use crate::library::noise::{self as n, NoiseKind};
    let (kind, rest) = match args.first() {
        Some(Value::String(k)) => {
            let kind =
                NoiseKind::from_name(k).ok_or_else(|| format!("{name}: unknown noise type \"{k}\""))?;
            (kind, &args[1..])
        }
        _ => (
            match name {
                "snoise" | "psnoise" => NoiseKind::Perlin,
                "cellnoise" => NoiseKind::Cell,
                "hashnoise" => NoiseKind::Hash,
                _ => NoiseKind::UPerlin,
            },
            args,
        ),
    };
    let periodic = name.starts_with('p');
    let bad = || {
        let kinds: Vec<&str> = args.iter().map(Value::kind_name).collect();
        format!("builtin `{name}` does not take ({})", kinds.join(", "))
    };
    let f = |v: &Value| match v {
        Value::Float(x) => Some(*x),
        Value::Int(i) => Some(*i as f32),
        _ => None,
    };
    let tr = |v: &Value| match v {
        Value::Triple(x) => Some(*x),
        _ => None,
    };
    let triple = result.is_triple();
    let v = if periodic {
        match rest {
            [x, px] if f(x).is_some() => {
                let (x, px) = (f(x).ok_or_else(bad)?, f(px).ok_or_else(bad)?);
                if triple {
                    Value::Triple(n::vpnoise1(kind, x, px))
                } else {
                    Value::Float(n::pnoise1(kind, x, px))
                }
            }
            [p, pp] => {
                let (p, pp) = (tr(p).ok_or_else(bad)?, tr(pp).ok_or_else(bad)?);
                if triple {
                    Value::Triple(n::vpnoise3(kind, p, pp))
                } else {
                    Value::Float(n::pnoise3(kind, p, pp))
                }
            }
            [x, y, px, py] if f(x).is_some() => {
                let (x, y) = (f(x).ok_or_else(bad)?, f(y).ok_or_else(bad)?);
                let (px, py) = (f(px).ok_or_else(bad)?, f(py).ok_or_else(bad)?);
                if triple {
                    Value::Triple(n::vpnoise2(kind, x, y, px, py))
                } else {
                    Value::Float(n::pnoise2(kind, x, y, px, py))
                }
            }
            [p, t, pp, pt] => {
                let (p, t) = (tr(p).ok_or_else(bad)?, f(t).ok_or_else(bad)?);
                let (pp, pt) = (tr(pp).ok_or_else(bad)?, f(pt).ok_or_else(bad)?);
                if triple {
                    Value::Triple(n::vpnoise4(kind, p, t, pp, pt))
                } else {
                    Value::Float(n::pnoise4(kind, p, t, pp, pt))
                }
            }
            _ => return Err(bad()),
        }
    } else {
        match rest {
            [x] if f(x).is_some() => {
                let x = f(x).ok_or_else(bad)?;
                if triple { Value::Triple(n::vnoise1(kind, x)) } else { Value::Float(n::noise1(kind, x)) }
            }
            [p] => {
                let p = tr(p).ok_or_else(bad)?;
                if triple { Value::Triple(n::vnoise3(kind, p)) } else { Value::Float(n::noise3(kind, p)) }
            }
            [x, y] if f(x).is_some() => {
                let (x, y) = (f(x).ok_or_else(bad)?, f(y).ok_or_else(bad)?);
                if triple {
                    Value::Triple(n::vnoise2(kind, x, y))
                } else {
                    Value::Float(n::noise2(kind, x, y))
                }
            }
            [p, t] => {
                let (p, t) = (tr(p).ok_or_else(bad)?, f(t).ok_or_else(bad)?);
                if triple {
                    Value::Triple(n::vnoise4(kind, p, t))
                } else {
                    Value::Float(n::noise4(kind, p, t))
                }
            }
            _ => return Err(bad()),
        }
    };
    Ok(v)
}

/// The knots of `spline(basis, x, ...)`: an array, a count and an array
/// (the first `count` knots, clamped to the array), or separate values.
fn spline_knots(rest: &[Value]) -> Vec<Value> {
    match rest {
        [Value::Aggregate(items)] => items.clone(),
        [Value::Int(n), Value::Aggregate(items)] => {
            let n = (*n).clamp(0, i32::try_from(items.len()).unwrap_or(i32::MAX)) as usize;
            items[..n].to_vec()
        }
        vals => vals.to_vec(),
    }
}

fn spline(args: &[Value], result: Type) -> Result<Value, String> {
    use crate::library::spline::{self as sp, Basis};
    let (Some(Value::String(basis)), Some(x)) = (args.first(), args.get(1).and_then(Value::as_float)) else {
        return Err("spline(basis, x, knots...) needs a basis name and a float".into());
    };
    let basis = Basis::from_name(basis);
    let knots = spline_knots(&args[2..]);
    if result.is_triple() {
        let k: Vec<[f32; 3]> = knots
            .iter()
            .map(Value::as_triple)
            .collect::<Option<_>>()
            .ok_or("spline: knots must be triples for a triple result")?;
        Ok(Value::Triple(sp::spline3(basis, x, &k)))
    } else {
        let k: Vec<f32> =
            knots.iter().map(Value::as_float).collect::<Option<_>>().ok_or("spline: knots must be floats")?;
        Ok(Value::Float(sp::spline(basis, x, &k)))
    }
}

fn splineinverse(args: &[Value]) -> Result<Value, String> {
    use crate::library::spline::{self as sp, Basis};
    let (Some(Value::String(basis)), Some(y)) = (args.first(), args.get(1).and_then(Value::as_float)) else {
        return Err("splineinverse(basis, y, knots...) needs a basis name and a float".into());
    };
    let knots = spline_knots(&args[2..]);
    let k: Vec<f32> = knots
        .iter()
        .map(Value::as_float)
        .collect::<Option<_>>()
        .ok_or("splineinverse: knots must be floats")?;
    Ok(Value::Float(sp::splineinverse(Basis::from_name(basis), y, &k)))
}

fn determinant(m: &[f32; 16]) -> f32 {
    // Laplace expansion along the first row, in f64 for stability.
    let a = |r: usize, c: usize| f64::from(m[r * 4 + c]);
    let minor = |skip: usize| {
        let cols: Vec<usize> = (0..4).filter(|&c| c != skip).collect();
        let (c0, c1, c2) = (cols[0], cols[1], cols[2]);
        a(1, c0) * (a(2, c1) * a(3, c2) - a(2, c2) * a(3, c1))
            - a(1, c1) * (a(2, c0) * a(3, c2) - a(2, c2) * a(3, c0))
            + a(1, c2) * (a(2, c0) * a(3, c1) - a(2, c1) * a(3, c0))
    };
    let d = a(0, 0) * minor(0) - a(0, 1) * minor(1) + a(0, 2) * minor(2) - a(0, 3) * minor(3);
    d as f32
}

/// C `atoi`: optional whitespace and sign, then digits; 0 if none.
fn parse_leading_int(s: &str) -> i32 {
    let t = s.trim_start();
    let (neg, digits) = match t.as_bytes().first() {
        Some(b'-') => (true, &t[1..]),
        Some(b'+') => (false, &t[1..]),
        _ => (false, t),
    };
    let mut v: i64 = 0;
    for b in digits.bytes().take_while(u8::is_ascii_digit) {
        v = (v * 10 + i64::from(b - b'0')).min(i64::from(i32::MAX) + 1);
    }
    let v = if neg { -v } else { v };
    v.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

/// C `atof` on the longest numeric prefix; 0 if none.
fn parse_leading_float(s: &str) -> f32 {
    let t = s.trim_start();
    let mut best = 0.0;
    for end in (1..=t.len()).rev() {
        if t.is_char_boundary(end)
            && let Ok(v) = t[..end].parse::<f32>()
        {
            best = v;
            break;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(name: &str, args: &[f32]) -> f32 {
        let a: Vec<Value> = args.iter().map(|x| Value::Float(*x)).collect();
        match call_pure_builtin(name, &a, Type::FLOAT).unwrap() {
            Value::Float(x) => x,
            v => panic!("{v:?}"),
        }
    }

    #[test]
    fn safe_math_matches_osl() {
        assert_eq!(f("sqrt", &[-4.0]), 0.0);
        assert_eq!(f("inversesqrt", &[0.0]), 0.0);
        assert_eq!(f("pow", &[-2.0, 0.5]), 0.0);
        assert_eq!(f("pow", &[-2.0, 3.0]), -8.0);
        assert_eq!(f("pow", &[0.0, 0.0]), 1.0);
        assert_eq!(f("log", &[0.0]), f32::MIN_POSITIVE.ln());
        assert_eq!(f("acos", &[2.0]), 0.0);
        assert_eq!(f("fmod", &[5.0, 0.0]), 0.0);
        assert_eq!(f("mod", &[-1.0, 3.0]), 2.0);
        assert_eq!(f("mod", &[5.0, 0.0]), 5.0);
        assert_eq!(f("round", &[-2.5]), -3.0);
        assert_eq!(f("step", &[1.0, 1.0]), 1.0);
        assert_eq!(f("smoothstep", &[0.0, 1.0, 0.5]), 0.5);
        assert_eq!(f("smoothstep", &[0.0, 1.0, 0.25]), 0.15625);
        assert_eq!(f("linearstep", &[0.0, 2.0, 0.5]), 0.25);
    }

    #[test]
    fn triple_forms_promote_floats() {
        let r = call_pure_builtin(
            "mix",
            &[Value::Triple([0.0, 2.0, 4.0]), Value::Triple([4.0, 2.0, 0.0]), Value::Float(0.25)],
            Type::COLOR,
        )
        .unwrap();
        assert_eq!(r, Value::Triple([1.0, 2.0, 3.0]));
        let r = call_pure_builtin(
            "clamp",
            &[Value::Triple([-1.0, 0.5, 2.0]), Value::Float(0.0), Value::Float(1.0)],
            Type::COLOR,
        )
        .unwrap();
        assert_eq!(r, Value::Triple([0.0, 0.5, 1.0]));
    }

    #[test]
    fn geometry() {
        let v = |x: [f32; 3]| Value::Triple(x);
        assert_eq!(
            call_pure_builtin("cross", &[v([1.0, 0.0, 0.0]), v([0.0, 1.0, 0.0])], Type::VECTOR).unwrap(),
            v([0.0, 0.0, 1.0])
        );
        assert_eq!(call_pure_builtin("normalize", &[v([0.0; 3])], Type::VECTOR).unwrap(), v([0.0; 3]));
        assert_eq!(
            call_pure_builtin("reflect", &[v([1.0, -1.0, 0.0]), v([0.0, 1.0, 0.0])], Type::VECTOR).unwrap(),
            v([1.0, 1.0, 0.0])
        );
        let mut m = IDENTITY;
        m[12] = 5.0; // translation row (row-vector convention)
        let p = call_pure_builtin("transform", &[Value::Matrix(m), v([1.0, 2.0, 3.0])], Type::POINT).unwrap();
        assert_eq!(p, v([6.0, 2.0, 3.0]));
        let d =
            call_pure_builtin("transform", &[Value::Matrix(m), v([1.0, 2.0, 3.0])], Type::VECTOR).unwrap();
        assert_eq!(d, v([1.0, 2.0, 3.0]));
        let mut s = IDENTITY;
        s[5] = 2.0;
        assert_eq!(
            call_pure_builtin("determinant", &[Value::Matrix(s)], Type::FLOAT).unwrap(),
            Value::Float(2.0)
        );
    }

    #[test]
    fn strings_and_ints() {
        let st = |x: &str| Value::String(x.into());
        assert_eq!(call_pure_builtin("stoi", &[st("  -42abc")], Type::INT).unwrap(), Value::Int(-42));
        assert_eq!(call_pure_builtin("stof", &[st("2.5e1x")], Type::FLOAT).unwrap(), Value::Float(25.0));
        assert_eq!(
            call_pure_builtin("substr", &[st("density"), Value::Int(-3)], Type::STRING).unwrap(),
            st("ity")
        );
        assert_eq!(call_pure_builtin("abs", &[Value::Int(-3)], Type::INT).unwrap(), Value::Int(3));
        assert!(
            call_pure_builtin("luminance", &[Value::Triple([1.0; 3])], Type::FLOAT)
                .unwrap_err()
                .contains("library")
        );
        assert_eq!(
            call_pure_builtin("mod", &[Value::Int(-7), Value::Int(3)], Type::INT).unwrap(),
            Value::Int(-1)
        );
        assert_eq!(
            call_pure_builtin("mod", &[Value::Int(7), Value::Int(0)], Type::INT).unwrap(),
            Value::Int(7)
        );
        assert_eq!(
            call_pure_builtin("clamp", &[Value::Int(5), Value::Int(3), Value::Int(1)], Type::INT).unwrap(),
            Value::Int(3)
        );
    }

    #[test]
    fn noise_and_spline_dispatch_to_the_library() {
        use crate::library::noise::{self as n, NoiseKind};
        use crate::library::spline::{Basis, spline};
        let p = [0.3, 1.7, -2.2];
        let v = |name: &str, args: &[Value], ty: Type| call_pure_builtin(name, args, ty).unwrap();
        assert_eq!(
            v("noise", &[Value::Triple(p)], Type::FLOAT),
            Value::Float(n::noise3(NoiseKind::UPerlin, p))
        );
        assert_eq!(
            v("snoise", &[Value::Triple(p), Value::Float(0.5)], Type::COLOR),
            Value::Triple(n::vnoise4(NoiseKind::Perlin, p, 0.5))
        );
        assert_eq!(
            v("noise", &[Value::String("cell".into()), Value::Float(2.5), Value::Float(1.0)], Type::FLOAT),
            Value::Float(n::noise2(NoiseKind::Cell, 2.5, 1.0))
        );
        assert_eq!(
            v("pnoise", &[Value::Triple(p), Value::Triple([4.0; 3])], Type::FLOAT),
            Value::Float(n::pnoise3(NoiseKind::UPerlin, p, [4.0; 3]))
        );
        assert!(
            call_pure_builtin("noise", &[Value::String("gabor".into()), Value::Float(1.0)], Type::FLOAT)
                .is_err()
        );
        let knots = Value::Aggregate(vec![Value::Float(0.0), Value::Float(10.0), Value::Float(20.0)]);
        let got =
            v("spline", &[Value::String("linear".into()), Value::Float(0.25), knots.clone()], Type::FLOAT);
        assert_eq!(got, Value::Float(spline(Basis::Linear, 0.25, &[0.0, 10.0, 20.0])));
        // A count limits the knots used.
        let got = v(
            "spline",
            &[Value::String("linear".into()), Value::Float(0.5), Value::Int(2), knots],
            Type::FLOAT,
        );
        assert_eq!(got, Value::Float(spline(Basis::Linear, 0.5, &[0.0, 10.0])));
    }
}
