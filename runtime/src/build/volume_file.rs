//! The keys of a shaded volume that say how its file's fields are used:
//! `transform` (where the fields are: an object-to-world transform,
//! static or time-sampled) and `fields` (which field a parameter reads,
//! when it is not the one of its own name).
//!
//! # `transform`
//!
//! 16 numbers, a row-major 4x4 matrix in the column-vector convention
//! (`world = M * p`, translation in elements 3, 7 and 11, last row `0 0 0
//! 1`), or an array of `{ time, matrix }` samples with strictly increasing
//! times in scene time (the unit of `[camera] shutter`). Every matrix
//! must be finite and invertible (the field mappings' own scale-free test,
//! `crate::field::mapping`). A curve whose samples are all one matrix is
//! that static matrix; the identity is no transform at all (the volume is
//! bit for bit the untransformed one). Each field's local-to-world becomes
//! `T(t) * M(t)` ([`crate::field::Mapping::transformed`], composed by
//! [`crate::io::placed`]).
//!
//! # `fields`
//!
//! `{ param = "field", ... }`: each parameter reads the named field of the
//! file (found as `velocity` finds its grid: `name:attribute`, attribute,
//! or name) instead of a field of its own name
//! ([`crate::media::volume::VolumeOptions::bindings`]). Checked here: a
//! file is given, each value is a string naming a field of it (else the
//! error lists the file's fields), and each key is a parameter that
//! binds ([`check_bound_params`]); the type rules and the constants that
//! never bind are the binding's own ([`crate::media::volume::bind`]),
//! their errors blamed on `fields`.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::DMat4;

use super::Ctx;
use crate::field::MatrixMapping;
use crate::io::VolumeFile;
use crate::scene_file::{S, SceneError};

const TRANSFORM_FORMS: &str = "16 numbers (a row-major 4x4 matrix, translation in elements 3, 7, 11) \
     or an array of { time = t, matrix = [16 numbers] } samples";

/// The volume's `transform` as time-sampled object-to-world matrices;
/// `None` for the identity (see the module docs).
pub(super) fn transform(ctx: &Ctx, t: &S<toml::Value>) -> Result<Option<MatrixMapping>, SceneError> {
    let bad = |m: String| -> SceneError {
        match ctx.err::<std::convert::Infallible>(t.span(), "transform", m) {
            Err(e) => e,
            Ok(never) => match never {},
        }
    };
    let toml::Value::Array(items) = t.get_ref() else {
        return Err(bad(format!("expected {TRANSFORM_FORMS}, got {}", t.get_ref())));
    };
    let tables = items.iter().filter(|v| v.is_table()).count();
    let mut samples: Vec<(f64, DMat4)> = Vec::new();
    if tables == 0 {
        samples.push((0.0, matrix(items).map_err(bad)?));
    } else if tables < items.len() {
        return Err(bad(format!("mixes numbers and {{ time, matrix }} samples; expected {TRANSFORM_FORMS}")));
    } else {
        for (i, item) in items.iter().enumerate() {
            let sample = |m: String| Err(bad(format!("sample {i}: {m}")));
            let Some(tab) = item.as_table() else { return sample("expected { time, matrix }".into()) };
            if let Some(k) = tab.keys().find(|k| *k != "time" && *k != "matrix") {
                return sample(format!("unknown key `{k}` (expected time, matrix)"));
            }
            let time = match tab.get("time").map(number) {
                Some(Some(x)) if x.is_finite() => x,
                Some(_) => return sample("`time` must be a finite number".into()),
                None => return sample("missing `time`".into()),
            };
            let m = match tab.get("matrix") {
                Some(toml::Value::Array(a)) => {
                    matrix(a).map_err(|m| bad(format!("sample {i}: `matrix`: {m}")))?
                }
                Some(_) => return sample("`matrix` must be an array of 16 numbers".into()),
                None => return sample("missing `matrix`".into()),
            };
            if let Some(&(prev, _)) = samples.last()
                && !(time > prev)
            {
                return sample(format!("times must be strictly increasing, but {time} follows {prev}"));
            }
            samples.push((time, m));
        }
    }
    for (time, m) in &samples {
        if let Err(e) = crate::field::mapping::check_matrix(m, "the matrix") {
            let at =
                if items.iter().any(|v| v.is_table()) { format!(" at time {time}") } else { String::new() };
            return Err(bad(format!("{e}{at}: a transform must be invertible")));
        }
    }
    if samples.iter().all(|s| s.1 == samples[0].1) {
        if samples[0].1 == DMat4::IDENTITY {
            return Ok(None);
        }
        samples.truncate(1);
        samples[0].0 = 0.0;
    }
    MatrixMapping::new(samples).map(Some).map_err(|e| bad(e.0))
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// 16 numbers, row-major, as a column-vector matrix: finite, with the
/// last row `0 0 0 1`.
fn matrix(items: &[toml::Value]) -> Result<DMat4, String> {
    if items.len() != 16 {
        return Err(format!("a 4x4 matrix needs 16 numbers, got {}", items.len()));
    }
    let mut rows = [0.0f64; 16];
    for (i, (x, v)) in rows.iter_mut().zip(items).enumerate() {
        *x = match number(v) {
            Some(n) if n.is_finite() => n,
            Some(n) => return Err(format!("element {i} is {n}; every element must be finite")),
            None => return Err(format!("element {i} is {v}, not a number")),
        };
    }
    if rows[12..] != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!(
            "the last row must be 0 0 0 1 (an affine transform; translation goes in elements 3, 7, 11), \
             got {:?}",
            &rows[12..]
        ));
    }
    // Row-major in, glam's column-major storage out.
    Ok(DMat4::from_cols_array(&rows).transpose())
}

/// The volume's `fields` as explicit bindings (parameter, index of the
/// field in `file`'s directory). Each value names a field of the file
/// (as `velocity` does: `name:attribute`, the attribute or the name).
pub(super) fn field_bindings(
    ctx: &Ctx,
    fields: Option<&S<toml::Table>>,
    file: Option<&VolumeFile>,
) -> Result<Vec<(String, usize)>, SceneError> {
    let Some(f) = fields else { return Ok(Vec::new()) };
    let Some(file) = file else {
        return ctx.err(f.span(), "fields", "needs a volume file (`file`) whose fields to bind");
    };
    let mut out = Vec::new();
    for (param, v) in f.get_ref() {
        let toml::Value::String(name) = v else {
            return ctx.err(
                f.span(),
                "fields",
                format!("`{param}`: expected the name of a field of the file (a string), got {v}"),
            );
        };
        match file.find(name) {
            Ok(i) => out.push((param.clone(), i)),
            Err(e) => return ctx.err(f.span(), "fields", format!("`{param} = \"{name}\"`: {e}")),
        }
    }
    Ok(out)
}

/// Checks that every explicitly bound parameter is one the shader (or
/// the linked group) reads a field through: `inputs` are the module's
/// input parameters. For a linked group these are exactly the fields some
/// layer's unconnected parameter of that name and a fitting type reads
/// (the linker drops the rest), so "reads" is checked. For a single
/// shader they are its declared inputs: whether its code reads one needs
/// a read analysis of the IR (the group linker's is private to the
/// language crate; the parameter's default code stores into it, so a
/// plain scan for argument expressions cannot tell), so a declared but
/// unread parameter is accepted, and its field is loaded and sampled for
/// nothing.
pub(super) fn check_bound_params(
    ctx: &Ctx,
    fields: Option<&S<toml::Table>>,
    module: &nimbus_lang::ir::Module,
    group: bool,
) -> Result<(), SceneError> {
    let (Some(f), Some(sh)) = (fields, module.shader) else { return Ok(()) };
    let inputs: Vec<&str> =
        module.functions[sh].arguments.iter().filter(|a| !a.is_output).map(|a| a.name.as_str()).collect();
    for param in f.get_ref().keys() {
        if inputs.contains(&param.as_str()) {
            continue;
        }
        let msg = if group {
            format!(
                "`{param}`: no layer of the group reads an unconnected parameter `{param}` of a type the \
                 field fits (scalar fields bind to float, vector fields to color/point/vector/normal; \
                 name the parameter alone, not `layer.param`)"
            )
        } else {
            format!("`{param}`: the shader has no input parameter `{param}` (it has: {})", inputs.join(", "))
        };
        return ctx.err(f.span(), "fields", msg);
    }
    Ok(())
}
