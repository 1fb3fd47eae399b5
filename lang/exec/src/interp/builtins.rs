//! Pure builtins, dispatched by name and by the IR types of the call.
//!
//! The overload is identified by the result type (and the argument shapes):
//! float forms act on floats, triple forms act per component, with float
//! arguments promoted to triples as OSL does (`mix(color, color, float)`).
//! Int forms exist for `abs fabs sign min max clamp fmod mod select`.
//!
//! Every numeric definition comes from [`crate::library`] (OSL's safe math,
//! pattern functions, geometry, matrices, noise, splines, colour), the code
//! the JIT calls too, so the two cannot disagree on a formula. This module
//! only adds the dispatch, and `min`/`max` (IEEE minNum/maxNum: a NaN
//! operand loses, consistent with `library::math::clamp`).
//!
//! A builtin the library does not provide yet answers with an error naming
//! it, never a guess.

use super::value::{IDENTITY, Value};
use crate::library::math;
use nimbus_lang_front::types::{BaseType, Type};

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

/// The float function of a component-wise builtin, or `None`.
fn scalar_fn(name: &str, n: usize) -> Option<fn(&[f32]) -> f32> {
    let f: fn(&[f32]) -> f32 = match (name, n) {
        ("sin", 1) => |a| a[0].sin(),
        ("cos", 1) => |a| a[0].cos(),
        ("tan", 1) => |a| a[0].tan(),
        ("asin", 1) => |a| math::asin(a[0]),
        ("acos", 1) => |a| math::acos(a[0]),
        ("atan", 1) => |a| a[0].atan(),
        ("atan2", 2) => |a| a[0].atan2(a[1]),
        ("sinh", 1) => |a| a[0].sinh(),
        ("cosh", 1) => |a| a[0].cosh(),
        ("tanh", 1) => |a| a[0].tanh(),
        ("exp", 1) => |a| a[0].exp(),
        ("exp2", 1) => |a| a[0].exp2(),
        ("expm1", 1) => |a| a[0].exp_m1(),
        ("log", 1) => |a| math::log(a[0]),
        ("log", 2) => |a| math::log_base(a[0], a[1]),
        ("log2", 1) => |a| math::log2(a[0]),
        ("log10", 1) => |a| math::log10(a[0]),
        ("logb", 1) => |a| math::logb(a[0]),
        ("pow", 2) => |a| math::pow(a[0], a[1]),
        ("sqrt", 1) => |a| math::sqrt(a[0]),
        ("inversesqrt", 1) => |a| math::inversesqrt(a[0]),
        ("cbrt", 1) => |a| a[0].cbrt(),
        ("erf", 1) => |a| math::erf(a[0]),
        ("erfc", 1) => |a| math::erfc(a[0]),
        ("abs" | "fabs", 1) => |a| a[0].abs(),
        ("sign", 1) => |a| math::sign(a[0]),
        ("floor", 1) => |a| a[0].floor(),
        ("ceil", 1) => |a| a[0].ceil(),
        ("round", 1) => |a| math::round(a[0]),
        ("trunc", 1) => |a| a[0].trunc(),
        ("fmod", 2) => |a| math::fmod(a[0], a[1]),
        ("mod", 2) => |a| math::mod_f(a[0], a[1]),
        ("min", 2) => |a| a[0].min(a[1]),
        ("max", 2) => |a| a[0].max(a[1]),
        ("clamp", 3) => |a| math::clamp(a[0], a[1], a[2]),
        ("mix", 3) => |a| math::mix(a[0], a[1], a[2]),
        ("step", 2) => |a| math::step(a[0], a[1]),
        ("smoothstep", 3) => |a| math::smoothstep(a[0], a[1], a[2]),
        ("smooth_linearstep", 4) => |a| math::smooth_linearstep(a[0], a[1], a[2], a[3]),
        ("linearstep", 3) => |a| math::linearstep(a[0], a[1], a[2]),
        // stdosl.h: x * (M_PI/180) with the constant folded in float.
        ("radians", 1) => |a| a[0] * (std::f32::consts::PI / 180.0),
        ("degrees", 1) => |a| a[0] * (180.0 / std::f32::consts::PI),
        ("hypot", 2) => |a| math::hypot(a[0], a[1]),
        ("hypot", 3) => |a| math::hypot3(a[0], a[1], a[2]),
        _ => return None,
    };
    Some(f)
}

use math::{dot, length, normalize};

fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn transform_by(result: Type, m: &[f32; 16], p: [f32; 3]) -> Value {
    Value::Triple(match result.base {
        BaseType::Point => math::transform_point(m, p),
        BaseType::Normal => math::transform_normal(m, p),
        _ => math::transform_vector(m, p),
    })
}

fn color_space(name: &str) -> Result<crate::library::color::ColorSpace, String> {
    crate::library::color::ColorSpace::from_name(name)
        .ok_or_else(|| format!("unknown color space \"{name}\" (Nimbus has no OCIO)"))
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
        ("faceforward", 3) => Value::Triple(math::faceforward(t(0)?, t(1)?, t(2)?)),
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
                let tt = math::clamp(math::div(dot(sub3(q, a), d), dd), 0.0, 1.0);
                let c = [a[0] + tt * d[0], a[1] + tt * d[1], a[2] + tt * d[2]];
                Value::Float(length(sub3(q, c)))
            }
        }
        // rotate(p, angle, axis): about an axis through the origin.
        ("rotate", 3) => Value::Triple(math::rotate(t(0)?, fl(1)?, [0.0; 3], t(2)?)),
        ("rotate", 4) => Value::Triple(math::rotate(t(0)?, fl(1)?, t(2)?, t(3)?)),
        ("inverse", 1) => Value::Matrix(math::inverse(&args[0].as_matrix().ok_or_else(bad_args)?)),
        ("arraylength", 1) => match &args[0] {
            Value::Aggregate(items) => Value::Int(i32::try_from(items.len()).unwrap_or(i32::MAX)),
            _ => return Err(bad_args()),
        },
        ("noise" | "snoise" | "cellnoise" | "hashnoise" | "pnoise" | "psnoise", _) => {
            noise(name, args, result)?
        }
        ("__dnoise" | "__dsnoise" | "__dpnoise" | "__dpsnoise", _) => dnoise(&name[3..], args, result)?,
        ("spline", _) => spline(args, result)?,
        ("luminance", 1) => Value::Float(crate::library::color::luminance(t(0)?)),
        ("blackbody", 1) => Value::Triple(crate::library::color::blackbody(fl(0)?)),
        ("wavelength_color", 1) => Value::Triple(crate::library::color::wavelength_color(fl(0)?)),
        // transformc(to, c) converts from rgb; transformc(from, to, c).
        ("transformc", 2) => {
            let to = color_space(s(0)?)?;
            Value::Triple(crate::library::color::transformc(
                crate::library::color::ColorSpace::Rgb,
                to,
                t(1)?,
            ))
        }
        ("transformc", 3) => {
            let (from, to) = (color_space(s(0)?)?, color_space(s(1)?)?);
            Value::Triple(crate::library::color::transformc(from, to, t(2)?))
        }
        // OSL's int hash() family.
        ("hash", 1 | 2) => {
            use crate::library::noise as n;
            Value::Int(match args {
                [Value::Int(i)] => n::hash_int(*i),
                [Value::Float(x)] => n::hash_int_f([*x]),
                [Value::Triple(p)] => n::hash_int_f(*p),
                [Value::Float(x), Value::Float(y)] => n::hash_int_f([*x, *y]),
                [Value::Triple(p), Value::Float(t)] => n::hash_int_f(n::xyzt(*p, *t)),
                [Value::String(_)] => return Err(needs_library("hash(string)")),
                _ => return Err(bad_args()),
            })
        }
        ("splineinverse", _) => splineinverse(args)?,
        ("reflect", 2) => Value::Triple(math::reflect(t(0)?, t(1)?)),
        ("refract", 3) => Value::Triple(math::refract(t(0)?, t(1)?, fl(2)?)),
        ("determinant", 1) => {
            let m = args[0].as_matrix().ok_or_else(bad_args)?;
            Value::Float(math::determinant(&m))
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
                transform_by(result, &math::inverse(&m), t(1)?)
            }
            _ => return Err(bad_args()),
        },
        ("transform", 3) => {
            let (from, to) = (s(0)?, s(1)?);
            let a =
                transform_space_matrix(from).ok_or_else(|| format!("transform: unknown space \"{from}\""))?;
            let b = transform_space_matrix(to).ok_or_else(|| format!("transform: unknown space \"{to}\""))?;
            transform_by(result, &math::mat_mul(&a, &math::inverse(&b)), t(2)?)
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
            Value::Matrix(math::mat_mul(&a, &math::inverse(&b)))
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
        ("transformu", _) => return Err(needs_library(name)),
        _ => {
            if scalar_fn(name, 1).is_some() || scalar_fn(name, 2).is_some() || scalar_fn(name, 3).is_some() {
                return Err(bad_args());
            }
            return Err(format!("builtin `{name}` is not implemented by the interpreter"));
        }
    })
}

/// The directional derivative of noise `name` (`noise`, `snoise`,
/// `pnoise`, `psnoise`): `args` are the noise's arguments followed by one
/// derivative per non-string argument (see `nimbus_lang_transform::deriv`).
fn dnoise(name: &str, args: &[Value], result: Type) -> Result<Value, String> {
    use crate::library::noise::NoiseKind;
    use crate::library::noise::deriv::{Coords, dnoise};
    let bad = || format!("builtin `__d{name}`: malformed arguments");
    let (kind, rest) = match args.first() {
        Some(Value::String(k)) => (
            NoiseKind::from_name(k).ok_or_else(|| format!("{name}: unknown noise type \"{k}\""))?,
            &args[1..],
        ),
        _ => (if name.contains("snoise") { NoiseKind::Perlin } else { NoiseKind::UPerlin }, args),
    };
    if rest.len() % 2 != 0 {
        return Err(bad());
    }
    let n = rest.len() / 2;
    let (vals, ds) = rest.split_at(n);
    let periodic = name.starts_with('p');
    let npos = if periodic { n / 2 } else { n };
    let flat = |vs: &[Value]| -> Option<Vec<f32>> {
        let mut out = Vec::new();
        for v in vs {
            match v {
                Value::Float(x) => out.push(*x),
                Value::Int(i) => out.push(*i as f32),
                Value::Triple(t) => out.extend_from_slice(t),
                _ => return None,
            }
        }
        Some(out)
    };
    let coords = |v: Vec<f32>| -> Option<Coords> {
        if v.is_empty() || v.len() > 4 {
            return None;
        }
        let mut x = [0.0; 4];
        x[..v.len()].copy_from_slice(&v);
        Some(Coords { n: v.len(), x })
    };
    let x = coords(flat(&vals[..npos]).ok_or_else(bad)?).ok_or_else(bad)?;
    let dx = coords(flat(&ds[..npos]).ok_or_else(bad)?).ok_or_else(bad)?;
    let periods = if periodic {
        let p = flat(&vals[npos..]).ok_or_else(bad)?;
        let mut pp = [1.0; 4];
        for (i, v) in p.iter().take(4).enumerate() {
            pp[i] = *v;
        }
        Some(pp)
    } else {
        None
    };
    let d = dnoise(kind, x, dx, periods);
    Ok(if result.is_triple() { Value::Triple(d) } else { Value::Float(d[0]) })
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
            call_pure_builtin("transformu", &[Value::String("mm".into()), Value::Float(1.0)], Type::FLOAT)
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
