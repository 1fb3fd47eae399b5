//! UsdGeom gprims as diffuse `[[surfaces]]`, enough to ground a volume:
//! `Sphere` (uniformly scaled), `Cube` (six quads), `Plane` (a quad) and
//! `Mesh` (its faces fanned into triangles), each in world space with its
//! `primvars:displayColor` (the first value; 0.5 grey when unauthored) as
//! albedo.

use glam::{DMat4, DVec3};
use nimbus_runtime::scene_file::SceneError;
use openusd::usd::Prim;
use toml::{Table, Value};

use crate::document::{num, table, text, vec3};
use crate::lights::uniform_scale;
use crate::read::{Reader, type_name};

pub(crate) const SURFACE_TYPES: &[&str] = &["Sphere", "Cube", "Plane", "Mesh"];

/// The surfaces of `prim` (a cube is six).
pub(crate) fn surfaces(r: &Reader, prim: &Prim) -> Result<Vec<Table>, SceneError> {
    let m = r.world(prim)?;
    let albedo = r
        .vec3_array(prim, "primvars:displayColor")?
        .and_then(|c| c.first().copied())
        .unwrap_or(DVec3::splat(0.5));
    let two_sided = r.bool_or(prim, "doubleSided", false)?;
    let with = |mut t: Table| {
        t.insert("albedo".into(), vec3(albedo));
        t
    };
    Ok(match type_name(prim).as_str() {
        "Sphere" => {
            let radius = r.f64(prim, "radius")?.unwrap_or(1.0) * uniform_scale(r, prim, m)?;
            vec![with(table([
                ("type", text("sphere")),
                ("center", vec3(m.transform_point3(DVec3::ZERO))),
                ("radius", num(radius)),
            ]))]
        }
        "Cube" => {
            let h = 0.5 * r.f64(prim, "size")?.unwrap_or(2.0);
            // Each face: a corner and two edges whose cross product points
            // out of the cube.
            let faces = [
                (DVec3::new(h, -h, -h), DVec3::Y, DVec3::Z),
                (DVec3::new(-h, -h, -h), DVec3::Z, DVec3::Y),
                (DVec3::new(-h, h, -h), DVec3::Z, DVec3::X),
                (DVec3::new(-h, -h, -h), DVec3::X, DVec3::Z),
                (DVec3::new(-h, -h, h), DVec3::X, DVec3::Y),
                (DVec3::new(-h, -h, -h), DVec3::Y, DVec3::X),
            ];
            faces.iter().map(|&(c, a, b)| with(quad(m, c, a * 2.0 * h, b * 2.0 * h, false))).collect()
        }
        "Plane" => {
            let w = r.f64(prim, "width")?.unwrap_or(2.0);
            let l = r.f64(prim, "length")?.unwrap_or(2.0);
            let axis = r.token(prim, "axis")?.unwrap_or_else(|| "Z".into());
            // The plane's normal is +axis; width runs along the next axis.
            let (u, v) = match axis.as_str() {
                "X" => (DVec3::Y, DVec3::Z),
                "Y" => (DVec3::Z, DVec3::X),
                _ => (DVec3::X, DVec3::Y),
            };
            let corner = -0.5 * w * u - 0.5 * l * v;
            vec![with(quad(m, corner, u * w, v * l, two_sided))]
        }
        _ => vec![with(mesh(r, prim, m)?)],
    })
}

fn quad(m: DMat4, corner: DVec3, e1: DVec3, e2: DVec3, two_sided: bool) -> Table {
    let mut t = table([
        ("type", text("quad")),
        ("corner", vec3(m.transform_point3(corner))),
        ("edge1", vec3(m.transform_vector3(e1))),
        ("edge2", vec3(m.transform_vector3(e2))),
    ]);
    if two_sided {
        t.insert("two_sided".into(), Value::Boolean(true));
    }
    t
}

fn mesh(r: &Reader, prim: &Prim, m: DMat4) -> Result<Table, SceneError> {
    let key = |a: &str| format!("{}.{a}", prim.path());
    let points = r.vec3_array(prim, "points")?.unwrap_or_default();
    let counts = r.int_array(prim, "faceVertexCounts")?.unwrap_or_default();
    let indices = r.int_array(prim, "faceVertexIndices")?.unwrap_or_default();
    let mut triangles = Vec::new();
    let mut at = 0usize;
    for (face, &n) in counts.iter().enumerate() {
        let n = usize::try_from(n)
            .map_err(|_| r.error(key("faceVertexCounts"), format!("face {face} has {n} vertices")))?;
        let Some(ids) = indices.get(at..at + n) else {
            return Err(r.error(
                key("faceVertexIndices"),
                format!("face {face} runs past the {} indices", indices.len()),
            ));
        };
        at += n;
        for &i in ids {
            if !(0..points.len() as i64).contains(&i) {
                return Err(r.error(
                    key("faceVertexIndices"),
                    format!("face {face} names point {i}, but there are {} points", points.len()),
                ));
            }
        }
        for k in 1..n.saturating_sub(1) {
            triangles.push(Value::Array([ids[0], ids[k], ids[k + 1]].map(Value::Integer).to_vec()));
        }
    }
    if triangles.is_empty() {
        return Err(r.error(prim.path(), "the mesh has no faces with three or more vertices"));
    }
    let world: Vec<Value> = points.iter().map(|&p| vec3(m.transform_point3(p))).collect();
    Ok(table([
        ("type", text("mesh")),
        ("points", Value::Array(world)),
        ("triangles", Value::Array(triangles)),
    ]))
}
