//! Checks of scene-file values that name the key and the line of a bad
//! one ([`SceneError`]).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::Vec3;

use super::{Color, S, SceneError, Source};
use crate::math::Rgb;

/// The value named by string key `key`, one of `options`; otherwise an
/// error `unknown WHAT `x` (expected a, b or c)`.
pub(crate) fn one_of<T: Copy>(
    ctx: &Source,
    v: &S<String>,
    key: &str,
    what: &str,
    options: &[(&str, T)],
) -> Result<T, SceneError> {
    let name = v.get_ref().as_str();
    if let Some(&(_, t)) = options.iter().find(|(n, _)| *n == name) {
        return Ok(t);
    }
    let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
    let expected = match names.split_last() {
        Some((last, [])) => last.to_string(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    };
    ctx.err(v.span(), key, format!("unknown {what} `{name}` (expected {expected})"))
}

pub(crate) fn int_in(ctx: &Source, v: &S<i64>, key: &str, lo: i64, hi: i64) -> Result<i64, SceneError> {
    let x = *v.get_ref();
    if x < lo || x > hi {
        return ctx.err(v.span(), key, format!("must be between {lo} and {hi}, got {x}"));
    }
    Ok(x)
}

pub(crate) fn finite3(ctx: &Source, v: &S<[f32; 3]>, key: &str) -> Result<Vec3, SceneError> {
    let a = Vec3::from_array(*v.get_ref());
    if !a.is_finite() {
        return ctx.err(v.span(), key, "must be finite");
    }
    Ok(a)
}

pub(crate) fn unit3(ctx: &Source, v: &S<[f32; 3]>, key: &str) -> Result<Vec3, SceneError> {
    let a = finite3(ctx, v, key)?;
    if !(a.length_squared() > 0.0) {
        return ctx.err(v.span(), key, "must be a non-zero vector");
    }
    Ok(a.normalize())
}

pub(crate) fn color(ctx: &Source, v: &Option<S<Color>>, key: &str, default: Rgb) -> Result<Rgb, SceneError> {
    match v {
        None => Ok(default),
        Some(c) => {
            let x = c.get_ref().0;
            if !x.is_finite() || x.min_element() < 0.0 {
                return ctx.err(c.span(), key, "must be finite and non-negative");
            }
            Ok(x)
        }
    }
}

pub(crate) fn positive(ctx: &Source, v: &S<f32>, key: &str) -> Result<f32, SceneError> {
    let x = *v.get_ref();
    if !(x > 0.0 && x.is_finite()) {
        return ctx.err(v.span(), key, format!("must be positive, got {x}"));
    }
    Ok(x)
}

/// Rejects keys that exist in the file format but do not apply to `kind`.
pub(crate) fn only(
    ctx: &Source,
    kind: &str,
    given: &[(&str, Option<std::ops::Range<usize>>)],
    allowed: &[&str],
) -> Result<(), SceneError> {
    for (k, sp) in given {
        if let Some(sp) = sp
            && !allowed.contains(k)
        {
            return ctx.err(
                sp.clone(),
                k,
                format!("does not apply to a {kind} (allowed: {})", allowed.join(", ")),
            );
        }
    }
    Ok(())
}

/// The spans of the optional keys `$f` of definition `$d` that are
/// given, for [`only`].
macro_rules! given {
    ($d:expr, $($f:ident),*) => {
        [$((stringify!($f), $d.$f.as_ref().map(|v| v.span()))),*]
    };
}
pub(crate) use given;

impl Source {
    /// `v`, or an error at `table` naming the missing key.
    pub(crate) fn req_s<'b, T>(
        &self,
        v: &'b Option<S<T>>,
        table: &S<impl Sized>,
        key: &str,
        what: &str,
    ) -> Result<&'b S<T>, SceneError> {
        match v {
            Some(v) => Ok(v),
            None => self.err(table.span(), key, format!("missing for {what}")),
        }
    }
}
