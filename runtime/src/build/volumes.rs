//! Building the scene file's `[[volumes]]`: homogeneous media and shaded
//! volumes (a shader or a group, its volume file's fields bound by name).

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::{Path, PathBuf};

use super::{Ctx, volume_file};
use crate::math::Rgb;
use crate::media::{HomogeneousMedium, Medium, MediumRegion, MsParams};
use crate::scene_file::VolumeDef;
use crate::scene_file::checks::*;
use crate::scene_file::{S, SceneError};

/// World length of a voxel of `field`: the shortest world-space edge of
/// the voxel at the centre of its data window at time 0 (uniform for
/// matrix mappings; frustum voxels vary, and the centre's is the
/// representative one).
pub(super) fn voxel_size(field: &crate::field::Field) -> f64 {
    let dw = field.data_window();
    let m = field.mapping_at(0.0);
    let c = glam::DVec3::from_array(std::array::from_fn(|a| 0.5 * f64::from(dw.min[a] + dw.max[a])));
    let p = m.voxel_to_world(c);
    [glam::DVec3::X, glam::DVec3::Y, glam::DVec3::Z]
        .iter()
        .map(|&e| (m.voxel_to_world(c + e) - p).length())
        .fold(f64::INFINITY, f64::min)
}

pub(super) fn build_volume(ctx: &Ctx, sv: &S<VolumeDef>) -> Result<Medium, SceneError> {
    let v = sv.get_ref();
    if let (Some(_), Some(g)) = (&v.shader, &v.group) {
        return ctx.err(g.span(), "group", "give either `shader` or `group`, not both");
    }
    let shaded = v.shader.is_some() || v.group.is_some();
    if let Some(k) = &v.kind {
        let expected = if shaded { "shaded" } else { "homogeneous" };
        if k.get_ref() != expected {
            return ctx.err(
                k.span(),
                "type",
                format!(
                    "unknown volume type `{}` (expected {expected}{})",
                    k.get_ref(),
                    if shaded { ", since `shader` is given" } else { ", or give `shader`" }
                ),
            );
        }
    }
    if !shaded {
        only(
            ctx,
            "homogeneous volume",
            &given!(v, file, params, majorant_scale, velocity, velocity_scale, transform, fields),
            &[],
        )?;
    } else {
        only(
            ctx,
            "shaded volume",
            &given!(
                v,
                sigma_a,
                sigma_s,
                g,
                emission,
                ms_octaves,
                ms_attenuation,
                ms_contribution,
                ms_eccentricity
            ),
            &[],
        )?;
    }
    let has_shape =
        [v.min.is_some(), v.max.is_some(), v.center.is_some(), v.radius.is_some(), v.shape.is_some()];
    let region = if !shaded || has_shape.contains(&true) { Some(volume_region(ctx, sv)?) } else { None };
    if shaded {
        return build_shaded_volume(ctx, sv, region).map(Medium::Shaded);
    }
    let region = region.expect("homogeneous volumes always have a region");
    let g = v.g.as_ref().map_or(0.0, |x| *x.get_ref());
    if !(g > -1.0 && g < 1.0) {
        return ctx.err(
            v.g.as_ref().map_or(sv.span(), |x| x.span()),
            "g",
            format!("must be in (-1, 1), got {g}"),
        );
    }
    Ok(Medium::Homogeneous(HomogeneousMedium {
        region,
        sigma_a: color(ctx, &v.sigma_a, "sigma_a", Rgb::ZERO)?,
        sigma_s: color(ctx, &v.sigma_s, "sigma_s", Rgb::ZERO)?,
        g,
        emission: color(ctx, &v.emission, "emission", Rgb::ZERO)?,
        ms: ms_params(ctx, v)?,
    }))
}

/// The region of a volume: `shape` box (min, max) or sphere (center, radius).
fn volume_region(ctx: &Ctx, sv: &S<VolumeDef>) -> Result<MediumRegion, SceneError> {
    let v = sv.get_ref();
    let shape = v.shape.as_ref().map_or("box", |s| s.get_ref().as_str());
    let what = format!("a {shape} volume");
    Ok(match shape {
        "box" => {
            only(ctx, "box volume", &given!(v, center, radius), &[])?;
            let lo = finite3(ctx, ctx.req_s(&v.min, sv, "min", &what)?, "min")?;
            let hi = finite3(ctx, ctx.req_s(&v.max, sv, "max", &what)?, "max")?;
            if !(hi.cmpgt(lo).all()) {
                return ctx.err(
                    v.max.as_ref().map_or(sv.span(), |x| x.span()),
                    "max",
                    "must exceed min on every axis",
                );
            }
            MediumRegion::Box(crate::geometry::Aabb::new(lo, hi))
        }
        "sphere" => {
            only(ctx, "sphere volume", &given!(v, min, max), &[])?;
            MediumRegion::Sphere {
                center: finite3(ctx, ctx.req_s(&v.center, sv, "center", &what)?, "center")?,
                radius: positive(ctx, ctx.req_s(&v.radius, sv, "radius", &what)?, "radius")?,
            }
        }
        other => {
            return ctx.err(
                v.shape.as_ref().map_or(sv.span(), |x| x.span()),
                "shape",
                format!("unknown volume shape `{other}` (expected box or sphere)"),
            );
        }
    })
}

/// A TOML instance value as a literal (numbers, booleans as 0/1, strings,
/// arrays of those).
fn toml_literal(v: &toml::Value) -> Result<nimbus_lang::ir::Literal, String> {
    use nimbus_lang::ir::Literal;
    Ok(match v {
        toml::Value::Integer(i) => {
            Literal::Int(i32::try_from(*i).map_err(|_| format!("integer {i} is out of range"))?)
        }
        toml::Value::Float(x) => {
            if !x.is_finite() {
                return Err(format!("{x} is not a finite number"));
            }
            Literal::Float(*x as f32)
        }
        toml::Value::Boolean(b) => Literal::Int(i32::from(*b)),
        toml::Value::String(s) => Literal::String(s.clone()),
        toml::Value::Array(a) => Literal::Aggregate(a.iter().map(toml_literal).collect::<Result<_, _>>()?),
        other => return Err(format!("a {} is not a shader value", other.type_str())),
    })
}

/// A `[[volumes]]` table with `shader`: compiles the shader, opens the
/// file (directory only; bound fields load on binding) and builds the
/// volume.
fn build_shaded_volume(
    ctx: &Ctx,
    sv: &S<VolumeDef>,
    region: Option<MediumRegion>,
) -> Result<std::sync::Arc<crate::media::volume::ShadedVolume>, SceneError> {
    use crate::media::volume::{ShadedVolume, VolumeOptions, compile};
    let v = sv.get_ref();
    let transform = match &v.transform {
        Some(t) if v.file.is_none() => {
            return ctx.err(
                t.span(),
                "transform",
                "needs a volume file (`file`): it places the file's fields (a volume without one is \
                 placed by shape/min/max/center/radius)",
            );
        }
        Some(t) => volume_file::transform(ctx, t)?,
        None => None,
    };
    let file = match &v.file {
        Some(f) => {
            let path = ctx.path(f, "file")?;
            let mut vf = match crate::io::open(&path) {
                Ok(vf) => vf,
                Err(e) => return ctx.err(f.span(), "file", e.to_string()),
            };
            // Placed first, so a preview's level choice sees where the
            // fields are.
            if let (Some(t), Some(ts)) = (&transform, &v.transform) {
                vf = match crate::io::placed::placed_file(vf, t.clone()) {
                    Ok(vf) => vf,
                    Err(e) => return ctx.err(ts.span(), "transform", e.to_string()),
                };
            }
            let opened = match ctx.levels.get() {
                Some(levels) => crate::io::coarse::coarse_file(vf, |d| levels.level(d)),
                None => Ok(vf),
            };
            match opened {
                Ok(vf) => Some((f, vf)),
                Err(e) => return ctx.err(f.span(), "file", e.to_string()),
            }
        }
        None => None,
    };
    let bindings = volume_file::field_bindings(ctx, v.fields.as_ref(), file.as_ref().map(|(_, f)| f))?;
    let majorant_scale = match &v.majorant_scale {
        Some(m) => positive(ctx, m, "majorant_scale")?,
        None => 1.0,
    };
    let (sh, name) = match (&v.shader, &v.group) {
        (Some(sh), _) => (sh, sh.get_ref()),
        (None, Some(g)) => (g, g.get_ref()),
        (None, None) => return ctx.err(sv.span(), "shader", "a shaded volume needs `shader` or `group`"),
    };
    let mut ms = None;
    let mut instance = Vec::new();
    let module = if v.group.is_some() {
        let fields = file.as_ref().map_or_else(Vec::new, |(_, f)| group_field_inputs(f, &bindings));
        let (module, group_ms) = link_group(ctx, sh, v.params.as_ref(), &fields)?;
        volume_file::check_bound_params(ctx, v.fields.as_ref(), &module, true)?;
        ms = Some(group_ms);
        module
    } else {
        if let Some(p) = &v.params {
            for (k, val) in p.get_ref() {
                match toml_literal(val) {
                    Ok(l) => instance.push((k.clone(), l)),
                    Err(e) => return ctx.err(p.span(), "params", format!("`{k}`: {e}")),
                }
            }
        }
        let module = if compile::is_library_name(name) {
            compile::compile_library(name)
        } else {
            let path = ctx.path(sh, "shader")?;
            compile::compile_path(&path)
        };
        let module = match module {
            Ok(m) => m,
            Err(e) => return ctx.err(sh.span(), "shader", e),
        };
        volume_file::check_bound_params(ctx, v.fields.as_ref(), &module, false)?;
        module
    };
    let linear = transform.as_ref().map(|t| glam::DMat3::from_mat4(t.local_to_world(0.0)));
    let velocity = velocity_options(ctx, sv, file.as_ref().map(|(_, f)| f), linear)?;
    let opts = VolumeOptions {
        name: name.clone(),
        region,
        majorant_scale,
        ms,
        velocity,
        bindings,
        shutter: ctx.shutter.get(),
        ..VolumeOptions::default()
    };
    match ShadedVolume::new(&module, &instance, file.as_ref().map(|(_, f)| f), &opts) {
        Ok(vol) => Ok(std::sync::Arc::new(vol)),
        Err(e) => {
            // Blame the key the message is about.
            // A binding error names the field and the parameter.
            let explicit = |f: &S<toml::Table>| {
                e.contains("field '") && f.get_ref().keys().any(|p| e.contains(&format!("parameter `{p}`")))
            };
            let (span, key) = if let (Some(vel), true) = (&v.velocity, e.contains(": velocity: ")) {
                (vel.span(), "velocity")
            } else if let Some(f) = v.fields.as_ref().filter(|f| explicit(f)) {
                (f.span(), "fields")
            } else if e.contains("parameter `") && !e.contains("field '") {
                (v.params.as_ref().map_or(sh.span(), |p| p.span()), "params")
            } else if let Some((f, _)) = &file {
                (f.span(), "file")
            } else {
                (sh.span(), if v.group.is_some() { "group" } else { "shader" })
            };
            ctx.err(span, key, e)
        }
    }
}

/// The velocity blur of a shaded volume (`velocity`, `velocity_scale`;
/// [`crate::media::volume::velocity`]), checked here so the errors name
/// the key: no file, a missing grid (the file's fields listed), a grid
/// that is not a vector grid, a non-finite scale.
fn velocity_options(
    ctx: &Ctx,
    sv: &S<VolumeDef>,
    file: Option<&crate::io::VolumeFile>,
    linear: Option<glam::DMat3>,
) -> Result<Option<crate::media::volume::VelocityOptions>, SceneError> {
    let v = sv.get_ref();
    let Some(grid) = &v.velocity else {
        if let Some(s) = &v.velocity_scale {
            return ctx.err(s.span(), "velocity_scale", "needs `velocity` (the vector grid to blur by)");
        }
        return Ok(None);
    };
    let scale = match &v.velocity_scale {
        Some(s) if !s.get_ref().is_finite() => {
            return ctx.err(s.span(), "velocity_scale", format!("must be finite, got {}", s.get_ref()));
        }
        Some(s) => *s.get_ref(),
        None => 1.0,
    };
    let Some(file) = file else {
        return ctx.err(
            grid.span(),
            "velocity",
            format!("velocity '{}' needs a volume file (`file`) to read the grid from", grid.get_ref()),
        );
    };
    if let Err(e) = crate::media::volume::velocity::find_grid(file, grid.get_ref()) {
        return ctx.err(grid.span(), "velocity", e);
    }
    Ok(Some(crate::media::volume::VelocityOptions {
        grid: grid.get_ref().clone(),
        scale,
        shutter: ctx.shutter.get(),
        linear,
    }))
}

/// The fields of a volume file as group inputs, under the names
/// [`crate::media::volume::ShadedVolume`] binds by: the explicitly bound
/// parameters (`fields`) first, then the attribute, and the field name
/// when it differs.
fn group_field_inputs(
    f: &crate::io::VolumeFile,
    bindings: &[(String, usize)],
) -> Vec<nimbus_lang::group::FieldInput> {
    let mut out: Vec<nimbus_lang::group::FieldInput> = bindings
        .iter()
        .map(|(p, i)| nimbus_lang::group::FieldInput {
            name: p.clone(),
            components: f.fields()[*i].components as u32,
        })
        .collect();
    for d in f.fields() {
        for n in [&d.attribute, &d.name] {
            if !out.iter().any(|x| &x.name == n) {
                out.push(nimbus_lang::group::FieldInput { name: n.clone(), components: d.components as u32 });
            }
        }
    }
    out
}

/// Links the `.group` file `g` (relative to the scene) with the scene's
/// `params` (keys `layer.param`) as instance values, binding `fields` by
/// name, optimized. Returns the linked module and the root layer's
/// multiple-scattering controls (its `ms_*` instance values, else the
/// seed's defaults: linking folds them, so the renderer reads them here).
fn link_group(
    ctx: &Ctx,
    g: &S<String>,
    params: Option<&S<toml::Table>>,
    fields: &[nimbus_lang::group::FieldInput],
) -> Result<(nimbus_lang::ir::Module, MsParams), SceneError> {
    use nimbus_lang::group::{self, InstanceValue, LibraryResolver, LinkOptions, ParamValue};
    let (path, text) = match library_group(ctx, g)? {
        Some(found) => found,
        None => {
            let path = ctx.path(g, "group")?;
            match std::fs::read_to_string(&path) {
                Ok(t) => (path, t),
                Err(e) => return ctx.err(g.span(), "group", format!("cannot read {}: {e}", path.display())),
            }
        }
    };
    let mut sm = nimbus_lang::span::SourceMap::new();
    let id = match sm.add(path.display().to_string(), text) {
        Ok(id) => id,
        Err(e) => return ctx.err(g.span(), "group", e.to_string()),
    };
    let (parsed, diags) = group::parse(&sm, id);
    let Some(mut grp) = parsed.filter(|_| !diags.iter().any(|d| d.is_error())) else {
        return ctx.err(g.span(), "group", nimbus_lang::report::render(&diags, &sm, false));
    };
    if let Some(p) = params {
        for (key, val) in p.get_ref() {
            let Some((layer, param)) = key.split_once('.') else {
                return ctx.err(p.span(), "params", format!("`{key}`: group params are named `layer.param`"));
            };
            let Some(l) = grp.layers.iter_mut().find(|l| l.name == layer) else {
                return ctx.err(p.span(), "params", format!("`{key}`: the group has no layer `{layer}`"));
            };
            let value = match toml_literal(val).map(|lit| literal_scalars(&lit)) {
                Ok(Some(v)) => v,
                Ok(None) => {
                    return ctx.err(p.span(), "params", format!("`{key}`: mixed value types"));
                }
                Err(e) => return ctx.err(p.span(), "params", format!("`{key}`: {e}")),
            };
            l.values.retain(|v| v.param != param);
            l.values.push(InstanceValue {
                param: param.to_string(),
                declared: None,
                value,
                span: nimbus_lang::span::Span::DUMMY,
            });
        }
    }
    let root_ms = grp.layers.last().map(|root| {
        let get = |name: &str| -> Result<Option<f32>, String> {
            Ok(root.values.iter().find(|v| v.param == name).and_then(|v| match &v.value {
                ParamValue::Floats(x) if x.len() == 1 => Some(x[0]),
                ParamValue::Ints(x) if x.len() == 1 => Some(x[0] as f32),
                _ => None,
            }))
        };
        crate::media::volume::ms_params_from(get)
    });
    let ms = match root_ms.unwrap_or(Ok(MsParams::default())) {
        Ok(ms) => ms,
        Err(e) => return ctx.err(g.span(), "group", e),
    };
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut resolver = LibraryResolver::new(&mut sm, base);
    let opts = LinkOptions { fields: fields.to_vec(), optimize: true };
    match group::link(&grp, &opts, &mut |req| resolver.resolve(req)) {
        Ok(linked) => Ok((linked.module, ms)),
        Err(diags) => ctx.err(g.span(), "group", nimbus_lang::report::render(&diags, &sm, false)),
    }
}

/// The library group `g` names (`group = "pyro"` or `"pyro.group"`,
/// `shaders/groups/pyro.group`, embedded in the binary) when no file of
/// that name is next to the scene: its path (for messages) and text.
fn library_group(ctx: &Ctx, g: &S<String>) -> Result<Option<(PathBuf, String)>, SceneError> {
    let name = g.get_ref();
    if !crate::media::volume::compile::is_library_name(name) || ctx.output_path(g, "group")?.is_file() {
        return Ok(None);
    }
    let file = if name.ends_with(".group") { name.clone() } else { format!("{name}.group") };
    Ok(nimbus_shaders::group_source(&file).map(|t| (nimbus_shaders::groups_dir().join(&file), t.to_string())))
}

/// The scalars of a TOML-made literal as a group instance value: strings,
/// or numbers (integers only if every number is one, since a group's
/// float param accepts them). `None` when strings and numbers mix.
fn literal_scalars(l: &nimbus_lang::ir::Literal) -> Option<nimbus_lang::group::ParamValue> {
    use nimbus_lang::group::ParamValue;
    use nimbus_lang::ir::Literal;
    #[derive(Default)]
    struct Scalars {
        numbers: Vec<f32>,
        ints: Vec<i32>,
        all_int: bool,
        strings: Vec<String>,
    }
    fn walk(l: &Literal, s: &mut Scalars) {
        match l {
            Literal::Int(i) => {
                s.ints.push(*i);
                s.numbers.push(*i as f32);
            }
            Literal::Float(x) => {
                s.all_int = false;
                s.numbers.push(*x);
            }
            Literal::String(x) => s.strings.push(x.clone()),
            Literal::Aggregate(items) => items.iter().for_each(|i| walk(i, s)),
            Literal::Triple(_) | Literal::Matrix(_) | Literal::NullClosure => s.all_int = false,
        }
    }
    let mut s = Scalars { all_int: true, ..Scalars::default() };
    walk(l, &mut s);
    match (s.numbers.is_empty(), s.strings.is_empty()) {
        (false, true) if s.all_int => Some(ParamValue::Ints(s.ints)),
        (false, true) => Some(ParamValue::Floats(s.numbers)),
        (true, false) => Some(ParamValue::Strings(s.strings)),
        _ => None,
    }
}

/// The multiple-scattering controls of a homogeneous volume: octaves in
/// 1..=64, attenuation, contribution and eccentricity in [0, 1].
fn ms_params(ctx: &Ctx, v: &VolumeDef) -> Result<MsParams, SceneError> {
    let mut ms = MsParams::default();
    if let Some(n) = &v.ms_octaves {
        ms.octaves = int_in(ctx, n, "ms_octaves", 1, 64)? as u32;
    }
    for (key, val, dst) in [
        ("ms_attenuation", &v.ms_attenuation, &mut ms.attenuation),
        ("ms_contribution", &v.ms_contribution, &mut ms.contribution),
        ("ms_eccentricity", &v.ms_eccentricity, &mut ms.eccentricity),
    ] {
        if let Some(x) = val {
            let f = *x.get_ref();
            if !(0.0..=1.0).contains(&f) {
                return ctx.err(x.span(), key, format!("must be in [0, 1], got {f}"));
            }
            *dst = f;
        }
    }
    Ok(ms)
}
