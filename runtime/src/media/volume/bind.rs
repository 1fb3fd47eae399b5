//! Binding a compiled shader's parameters: instance values and fields bound
//! by name (docs/architecture.md, "Shader groups and binding").
//!
//! Precedence per parameter: field bound by name > instance value >
//! default. (Connections come first in a shader group; a linked group's
//! module has its connected inputs folded away, so what is left are the
//! params this module binds.) The *prepared block* is the shader's
//! parameter block with the given flags and encoded instance values set
//! once; a bound field's flag is set too, and its value bytes are written
//! per sample.
//!
//! Binding rules for a field of the volume file:
//! - it binds to the unconnected *input* parameter whose name equals the
//!   field's attribute (Field3D layer, VDB grid name) or, failing that, its
//!   name; output parameters never bind;
//! - an explicit binding (a scene's `[[volumes]] fields = { param =
//!   "field" }`, [`super::VolumeOptions::bindings`]) replaces that rule for
//!   its parameter: the parameter reads the named field, and no field of
//!   the parameter's own name binds to it;
//! - scalar field -> `float` (or a triple type, read as grey); vector field
//!   -> `color point vector normal`; any other pairing is an error naming
//!   the file, the field and the parameter;
//! - parameters listed in [`CONSTANT_PARAMS`] (the multiple-scattering
//!   controls, read by the renderer as constants of the volume) must not be
//!   bound to a field.
//!
//! Only the bound fields are loaded from the file.

use std::sync::Arc;

use nimbus_jit::CompiledShader;
use nimbus_lang::ir::{self, Literal};
use nimbus_lang::types::{BaseType, Type};

use crate::field::{Field, MappingAt};
use crate::io::VolumeFile;

/// Parameters the renderer reads as constants of the volume: they may be
/// set by instance values but never bound to fields or connected.
pub const CONSTANT_PARAMS: [&str; 4] = ["ms_octaves", "ms_attenuation", "ms_contribution", "ms_eccentricity"];

/// A field bound to a shader parameter.
#[derive(Debug, Clone)]
pub struct BoundField {
    /// The parameter's name (equal to the field's attribute or name, or
    /// explicitly bound to the field).
    pub param: String,
    pub field: Arc<Field>,
    /// Byte offset of the parameter's value in the block.
    pub offset: usize,
    /// The parameter is a triple (3 floats) rather than a float.
    pub triple: bool,
    /// The field's world-to-voxel map resolved once, when it is static
    /// (no motion samples).
    pub static_map: Option<VoxelMap>,
}

/// A field's world-to-voxel map resolved at one time.
// Held once per bound field and read by reference: boxing the frustum
// variant would add a pointer chase per lookup.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum VoxelMap {
    /// Null and matrix mappings: one affine transform in f32, no matrix
    /// work per lookup. f32 is enough: every sampler takes voxel
    /// coordinates in f32.
    Affine(glam::Affine3A),
    /// Frustum mappings (projective, or with a uniform z distribution).
    General(MappingAt),
}

impl VoxelMap {
    pub fn new(m: MappingAt) -> VoxelMap {
        match m.world_to_voxel_matrix().and_then(affine_world_to_voxel) {
            Some(a) => VoxelMap::Affine(a),
            None => VoxelMap::General(m),
        }
    }

    #[inline]
    pub fn apply(&self, p: glam::Vec3) -> glam::Vec3 {
        match self {
            VoxelMap::Affine(a) => a.transform_point3(p),
            VoxelMap::General(m) => m.world_to_voxel(p.as_dvec3()).as_vec3(),
        }
    }
}

/// A moving mapping's map at `time`, through `cache` (the map at the last
/// time seen): a ray has one time, so its lookups resolve the mapping once.
#[inline]
pub fn map_at_cached(
    cache: &mut Option<(f32, VoxelMap)>,
    time: f32,
    make: impl FnOnce() -> VoxelMap,
) -> &VoxelMap {
    if cache.as_ref().is_some_and(|(t, _)| t.to_bits() != time.to_bits()) {
        *cache = None;
    }
    &cache.get_or_insert_with(|| (time, make())).1
}

/// The affine f32 form of a world-to-voxel matrix, if it is affine and
/// finite. f32 is enough: voxel coordinates are used in f32 by every
/// sampler, and the f64 product is rounded once per coefficient here.
pub fn affine_world_to_voxel(m: glam::DMat4) -> Option<glam::Affine3A> {
    let r = m.row(3);
    if r != glam::DVec4::new(0.0, 0.0, 0.0, 1.0) || !m.is_finite() {
        return None;
    }
    Some(glam::Affine3A::from_mat4(m.as_mat4()))
}

/// The parameter block prepared once, and the fields to sample per call.
#[derive(Debug, Clone)]
pub struct Bindings {
    /// Flags + values, as 4-byte words (the ABI wants 4-byte alignment).
    pub block: Vec<u32>,
    pub fields: Vec<BoundField>,
}

/// Converts an instance value to a literal of the parameter's type.
pub fn literal_for(ty: Type, v: &Literal) -> Result<Literal, String> {
    let bad = || Err(format!("a value of type {ty} is expected"));
    if let Some(n) = ty.array {
        let Literal::Aggregate(items) = v else { return bad() };
        if items.len() != n as usize {
            return Err(format!("{n} elements are expected, got {}", items.len()));
        }
        return items
            .iter()
            .map(|it| literal_for(ty.element(), it))
            .collect::<Result<_, _>>()
            .map(Literal::Aggregate);
    }
    Ok(match (ty.base, v) {
        (BaseType::Int, Literal::Int(i)) => Literal::Int(*i),
        (BaseType::Float, Literal::Float(x)) => Literal::Float(*x),
        (BaseType::Float, Literal::Int(i)) => Literal::Float(*i as f32),
        (b, Literal::Float(x)) if b.is_triple() => Literal::Triple([*x; 3]),
        (b, Literal::Int(i)) if b.is_triple() => Literal::Triple([*i as f32; 3]),
        (b, Literal::Triple(t)) if b.is_triple() => Literal::Triple(*t),
        (b, Literal::Aggregate(items)) if b.is_triple() && items.len() == 3 => {
            let mut t = [0.0; 3];
            for (k, it) in items.iter().enumerate() {
                t[k] = match it {
                    Literal::Float(x) => *x,
                    Literal::Int(i) => *i as f32,
                    _ => return bad(),
                };
            }
            Literal::Triple(t)
        }
        (BaseType::String, Literal::String(s)) => Literal::String(s.clone()),
        (BaseType::Matrix, Literal::Matrix(m)) => Literal::Matrix(*m),
        (BaseType::Matrix, Literal::Float(x)) => Literal::Float(*x),
        _ => return bad(),
    })
}

/// The index in the directory of `file` of the field that binds to
/// parameter `param`, if any: the explicit binding of `param` in
/// `explicit` (parameter, field index), else by name (attribute match
/// first, then name).
fn field_for(file: &VolumeFile, param: &str, explicit: &[(String, usize)]) -> Result<Option<usize>, String> {
    if let Some((_, i)) = explicit.iter().find(|(p, _)| p == param) {
        return Ok(Some(*i));
    }
    let fields = file.fields();
    for by_attribute in [true, false] {
        let key =
            |d: &crate::io::FieldDesc| if by_attribute { d.attribute == param } else { d.name == param };
        let hits: Vec<usize> = (0..fields.len()).filter(|&i| key(&fields[i])).collect();
        match hits.len() {
            0 => continue,
            1 => return Ok(Some(hits[0])),
            _ => {
                let names: Vec<String> = hits.iter().map(|&i| fields[i].full_name()).collect();
                return Err(format!(
                    "{}: several fields could bind to parameter `{param}`: {}",
                    file.path().display(),
                    names.join(", ")
                ));
            }
        }
    }
    Ok(None)
}

/// Folds into `module` as constants (`nimbus_lang::opt::specialize`) the
/// instance values of the parameters no field of `file` binds, and the
/// constant defaults of the other inputs that nothing sets, then optimizes
/// it: the compiled shader computes with literals instead of reading its
/// parameter block (a shader group's instance values are folded the same
/// way when it is linked). Returns the specialized module and the
/// instance values left for [`bind`]: those of field-bound parameters,
/// which the field overrides per sample. Unknown names and values of the
/// wrong type are errors, as in [`bind`]; `explicit` as in [`bind`].
pub fn specialize_instance(
    module: &ir::Module,
    instance: &[(String, Literal)],
    file: Option<&VolumeFile>,
    explicit: &[(String, usize)],
) -> Result<(ir::Module, Vec<(String, Literal)>), String> {
    let bound = |name: &str| -> Result<bool, String> {
        match file {
            Some(f) => Ok(field_for(f, name, explicit)?.is_some()),
            None => Ok(false),
        }
    };
    let Some(sh) = module.shader else {
        return Err("the module has no shader".into());
    };
    let args = &module.functions[sh].arguments;
    let mut keep = Vec::new();
    for a in args.iter().filter(|a| !a.is_output) {
        if bound(&a.name)? {
            keep.push(a.name.clone());
        }
    }
    let mut left = Vec::new();
    for (name, value) in instance {
        if keep.contains(name) {
            left.push((name.clone(), value.clone()));
        }
    }
    let folded = specialize(module, instance, |name| keep.iter().any(|k| k == name))?;
    Ok((folded, left))
}

/// Folds instance values and constant defaults into `module` (see
/// [`specialize_instance`]), leaving the parameters for which
/// `keep(name)` holds to be set per evaluation. Instance values of kept
/// parameters are checked but not folded.
pub fn specialize(
    module: &ir::Module,
    instance: &[(String, Literal)],
    keep: impl Fn(&str) -> bool,
) -> Result<ir::Module, String> {
    let Some(sh) = module.shader else {
        return Err("the module has no shader".into());
    };
    let args = &module.functions[sh].arguments;
    let mut fold = Vec::new();
    for (name, value) in instance {
        let Some(a) = args.iter().find(|a| &a.name == name) else {
            let names: Vec<&str> = args.iter().filter(|a| !a.is_output).map(|a| a.name.as_str()).collect();
            return Err(format!("the shader has no parameter `{name}` (it has: {})", names.join(", ")));
        };
        let lit = literal_for(a.ty, value).map_err(|e| format!("parameter `{name}`: {e}"))?;
        if a.is_output || !keep(name) {
            fold.push((name.clone(), lit));
        }
    }
    for a in args.iter().filter(|a| !a.is_output && !keep(&a.name)) {
        if let (Some(d), false) = (&a.default_value, fold.iter().any(|(n, _)| n == &a.name)) {
            fold.push((a.name.clone(), d.clone()));
        }
    }
    let mut m = module.clone();
    if !fold.is_empty() {
        nimbus_lang::opt::specialize(&mut m, &fold)?;
        nimbus_lang::opt::optimize(&mut m);
    }
    Ok(m)
}

/// Prepares the parameter block of `shader` and binds the fields of
/// `file` (loading only those that bind). `instance` values are by
/// parameter name; unknown names are errors. `explicit` binds parameters
/// to fields by index (a scene's `fields`), overriding the name rule for
/// those parameters.
pub fn bind(
    shader: &CompiledShader,
    instance: &[(String, Literal)],
    file: Option<&VolumeFile>,
    explicit: &[(String, usize)],
) -> Result<Bindings, String> {
    let lay = shader.layout();
    let mut block = vec![0u32; (lay.params_size as usize).div_ceil(4).max(1)];
    let mut fields = Vec::new();
    {
        // SAFETY: viewing the u32 buffer as bytes (any bit pattern is valid).
        let bytes = unsafe { std::slice::from_raw_parts_mut(block.as_mut_ptr() as *mut u8, block.len() * 4) };
        for (name, value) in instance {
            let Some((i, a)) = lay.arg(name) else {
                let names: Vec<&str> =
                    lay.args.iter().filter(|a| !a.is_output).map(|a| a.name.as_str()).collect();
                return Err(format!("the shader has no parameter `{name}` (it has: {})", names.join(", ")));
            };
            let lit = literal_for(a.ty, value).map_err(|e| format!("parameter `{name}`: {e}"))?;
            let mut enc = Vec::new();
            shader.encode(a.ty, &lit, &mut enc).map_err(|e| format!("parameter `{name}`: {e}"))?;
            if enc.len() != a.size as usize {
                return Err(format!("parameter `{name}`: encoded {} bytes, expected {}", enc.len(), a.size));
            }
            bytes[a.offset as usize..(a.offset + a.size) as usize].copy_from_slice(&enc);
            bytes[i] = 1;
        }
        if let Some(file) = file {
            for (i, a) in lay.args.iter().enumerate() {
                if a.is_output {
                    continue;
                }
                let Some(fi) = field_for(file, &a.name, explicit)? else { continue };
                let desc = &file.fields()[fi];
                let where_ = || format!("{}: field '{}'", file.path().display(), desc.full_name());
                if CONSTANT_PARAMS.contains(&a.name.as_str()) {
                    return Err(format!(
                        "{}: parameter `{}` is a constant of the volume and must not be bound to a field",
                        where_(),
                        a.name
                    ));
                }
                let triple = match (desc.components, a.ty.base, a.ty.array) {
                    (_, _, Some(_)) => None,
                    (1, BaseType::Float, None) => Some(false),
                    (1 | 3, b, None) if b.is_triple() => Some(true),
                    _ => None,
                };
                let Some(triple) = triple else {
                    return Err(format!(
                        "{}: a {}-component field cannot bind to parameter `{}` of type {} \
                         (scalar fields bind to float, vector fields to color/point/vector/normal)",
                        where_(),
                        desc.components,
                        a.name,
                        a.ty
                    ));
                };
                let field = file.load_index(fi).map_err(|e| e.to_string())?;
                let static_map = (field.mapping.time_samples() <= 1)
                    .then(|| VoxelMap::new(field.mapping.at(0.0, field.extents())));

                bytes[i] = 1;
                fields.push(BoundField {
                    param: a.name.clone(),
                    field,
                    offset: a.offset as usize,
                    triple,
                    static_map,
                });
            }
        }
    }
    Ok(Bindings { block, fields })
}

impl BoundField {
    /// Samples the field at world point `p` (time `time`) and writes the
    /// value at the parameter's offset in `bytes`.
    #[inline]
    pub fn write(&self, bytes: &mut [u8], p: glam::Vec3, time: f32) {
        let voxel = match &self.static_map {
            Some(m) => m.apply(p),
            None => self.map_at(time).apply(p),
        };
        self.write_voxel(bytes, voxel);
    }

    /// The world-to-voxel map at `time` (resolving a moving mapping:
    /// callers on the per-sample path cache it per ray time).
    pub fn map_at(&self, time: f32) -> VoxelMap {
        self.static_map.unwrap_or_else(|| VoxelMap::new(self.field.mapping_at(f64::from(time))))
    }

    /// Samples the field at voxel-space `voxel` and writes the value at
    /// the parameter's offset in `bytes`.
    #[inline]
    pub fn write_voxel(&self, bytes: &mut [u8], voxel: glam::Vec3) {
        let v = self.field.sample(voxel, crate::field::Interp::Linear);
        self.write_value(bytes, v);
    }

    /// Writes `v` (three components; a scalar's value repeated) at the
    /// parameter's offset.
    #[inline]
    pub fn write_value(&self, bytes: &mut [u8], v: [f32; 3]) {
        let n = if self.triple { 3 } else { 1 };
        for (k, x) in v.iter().take(n).enumerate() {
            let o = self.offset + 4 * k;
            bytes[o..o + 4].copy_from_slice(&x.to_ne_bytes());
        }
    }
}
