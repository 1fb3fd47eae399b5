//! Building the scene file's `[[surfaces]]`: shapes, materials and OBJ
//! meshes.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;

use glam::Vec3;

use super::Ctx;
use super::Material;
use crate::math::Rgb;
use crate::scene_file::SurfaceDef;
use crate::scene_file::checks::*;
use crate::scene_file::{S, SceneError};
use crate::shapes::Shape;

fn material(ctx: &Ctx, s: &SurfaceDef) -> Result<Material, SceneError> {
    if s.emission.is_some() {
        if let Some(a) = &s.albedo {
            return ctx.err(
                a.span(),
                "albedo",
                "a surface is either diffuse (albedo) or emissive (emission), not both",
            );
        }
        return Ok(Material::Emissive {
            radiance: color(ctx, &s.emission, "emission", Rgb::ZERO)?,
            two_sided: s.two_sided.as_ref().is_some_and(|v| *v.get_ref()),
        });
    }
    let albedo = color(ctx, &s.albedo, "albedo", Rgb::splat(0.5))?;
    if albedo.max_element() > 1.0 {
        return ctx.err(
            s.albedo.as_ref().map(|a| a.span()).unwrap_or(0..0),
            "albedo",
            "must be at most 1 (energy conservation)",
        );
    }
    Ok(Material::Diffuse { albedo })
}

pub(super) fn build_surface(
    ctx: &Ctx,
    ss: &S<SurfaceDef>,
    out: &mut Vec<(Shape, Material)>,
) -> Result<(), SceneError> {
    let s = ss.get_ref();
    let kind = s.kind.get_ref().as_str();
    let g = given!(
        s, center, radius, corner, edge1, edge2, point, normal, file, points, triangles, translate, scale
    );
    let what = format!("a {kind} surface");
    let m = material(ctx, s)?;
    if matches!(m, Material::Diffuse { .. })
        && let Some(t) = &s.two_sided
    {
        return ctx.err(t.span(), "two_sided", "applies only to emissive surfaces");
    }
    let shape = match kind {
        "sphere" => {
            only(ctx, "sphere", &g, &["center", "radius"])?;
            Shape::Sphere {
                center: finite3(ctx, ctx.req_s(&s.center, ss, "center", &what)?, "center")?,
                radius: positive(ctx, ctx.req_s(&s.radius, ss, "radius", &what)?, "radius")?,
            }
        }
        "quad" => {
            only(ctx, "quad", &g, &["corner", "edge1", "edge2"])?;
            let e1 = finite3(ctx, ctx.req_s(&s.edge1, ss, "edge1", &what)?, "edge1")?;
            let e2 = finite3(ctx, ctx.req_s(&s.edge2, ss, "edge2", &what)?, "edge2")?;
            if !(e1.cross(e2).length() > 0.0) {
                return ctx.err(
                    s.edge2.as_ref().map_or(ss.span(), |v| v.span()),
                    "edge2",
                    "quad has zero area (edges parallel or zero)",
                );
            }
            Shape::Quad {
                corner: finite3(ctx, ctx.req_s(&s.corner, ss, "corner", &what)?, "corner")?,
                edge1: e1,
                edge2: e2,
            }
        }
        "disk" => {
            only(ctx, "disk", &g, &["center", "normal", "radius"])?;
            Shape::Disk {
                center: finite3(ctx, ctx.req_s(&s.center, ss, "center", &what)?, "center")?,
                normal: unit3(ctx, ctx.req_s(&s.normal, ss, "normal", &what)?, "normal")?,
                radius: positive(ctx, ctx.req_s(&s.radius, ss, "radius", &what)?, "radius")?,
            }
        }
        "plane" => {
            only(ctx, "plane", &g, &["point", "normal"])?;
            Shape::Plane {
                point: finite3(ctx, ctx.req_s(&s.point, ss, "point", &what)?, "point")?,
                normal: unit3(ctx, ctx.req_s(&s.normal, ss, "normal", &what)?, "normal")?,
            }
        }
        "mesh" => {
            only(ctx, "mesh", &g, &["file", "points", "triangles", "translate", "scale"])?;
            let translate = s.translate.as_ref().map_or(Ok(Vec3::ZERO), |v| finite3(ctx, v, "translate"))?;
            let scale = s.scale.as_ref().map_or(Ok(1.0), |v| positive(ctx, v, "scale"))?;
            let tris = match (&s.file, &s.points, &s.triangles) {
                (Some(f), None, None) => {
                    let path = ctx.path(f, "file")?;
                    load_obj(&path).or_else(|m| ctx.err(f.span(), "file", m))?
                }
                (None, Some(p), Some(t)) => inline_mesh(ctx, p, t)?,
                (Some(_), Some(p), _) => {
                    return ctx.err(
                        p.span(),
                        "points",
                        "give either `file` or `points` and `triangles`, not both",
                    );
                }
                (Some(_), None, Some(t)) => {
                    return ctx.err(
                        t.span(),
                        "triangles",
                        "give either `file` or `points` and `triangles`, not both",
                    );
                }
                (None, Some(_), None) => {
                    return ctx.err(ss.span(), "triangles", "missing for an inline mesh (with `points`)");
                }
                (None, None, Some(_)) => {
                    return ctx.err(ss.span(), "points", "missing for an inline mesh (with `triangles`)");
                }
                (None, None, None) => {
                    return ctx.err(
                        ss.span(),
                        "file",
                        format!("missing for {what} (or give `points` and `triangles`)"),
                    );
                }
            };
            for t in tris {
                out.push((Shape::Triangle { v: t.map(|p| p * scale + translate) }, m));
            }
            return Ok(());
        }
        other => {
            return ctx.err(
                s.kind.span(),
                "type",
                format!("unknown surface type `{other}` (expected sphere, quad, disk, plane or mesh)"),
            );
        }
    };
    out.push((shape, m));
    Ok(())
}

/// The triangles of an inline mesh (`points`, and `triangles` of 0-based
/// indices into them): every point finite, every index in range, at least
/// one triangle. Zero-area triangles are dropped, as [`load_obj`] drops
/// them, so an inline mesh renders as the OBJ file of the same faces.
fn inline_mesh(
    ctx: &Ctx,
    points: &S<Vec<[f32; 3]>>,
    triangles: &S<Vec<[i64; 3]>>,
) -> Result<Vec<[Vec3; 3]>, SceneError> {
    let pts = points.get_ref();
    if let Some(i) = pts.iter().position(|p| !Vec3::from_array(*p).is_finite()) {
        return ctx.err(points.span(), "points", format!("point {i} is not finite: {:?}", pts[i]));
    }
    if triangles.get_ref().is_empty() {
        return ctx.err(triangles.span(), "triangles", "an inline mesh needs at least one triangle");
    }
    let mut tris = Vec::with_capacity(triangles.get_ref().len());
    for (t, idx) in triangles.get_ref().iter().enumerate() {
        let mut v = [Vec3::ZERO; 3];
        for (k, &i) in idx.iter().enumerate() {
            let Some(p) = usize::try_from(i).ok().and_then(|i| pts.get(i)) else {
                return ctx.err(
                    triangles.span(),
                    "triangles",
                    format!(
                        "triangle {t} has index {i}, out of range: there are {} points (indices are 0-based)",
                        pts.len()
                    ),
                );
            };
            v[k] = Vec3::from_array(*p);
        }
        if (v[1] - v[0]).cross(v[2] - v[0]).length_squared() > 0.0 {
            tris.push(v);
        }
    }
    if tris.is_empty() {
        return ctx.err(triangles.span(), "triangles", "every triangle has zero area");
    }
    Ok(tris)
}

/// Triangles of every model in an OBJ file (faces triangulated).
pub fn load_obj(path: &Path) -> Result<Vec<[Vec3; 3]>, String> {
    let opts =
        tobj::LoadOptions { triangulate: true, single_index: false, ignore_points: true, ignore_lines: true };
    let (models, _) =
        tobj::load_obj(path, &opts).map_err(|e| format!("{}: cannot read OBJ: {e}", path.display()))?;
    let mut tris = Vec::new();
    for m in &models {
        let pos = &m.mesh.positions;
        let idx = &m.mesh.indices;
        if idx.len() % 3 != 0 {
            return Err(format!(
                "{}: model `{}` has a face index count not divisible by 3",
                path.display(),
                m.name
            ));
        }
        for f in idx.chunks_exact(3) {
            let mut v = [Vec3::ZERO; 3];
            for (k, &i) in f.iter().enumerate() {
                let i = i as usize * 3;
                if i + 2 >= pos.len() {
                    return Err(format!(
                        "{}: model `{}` has a vertex index out of range",
                        path.display(),
                        m.name
                    ));
                }
                v[k] = Vec3::new(pos[i], pos[i + 1], pos[i + 2]);
            }
            if v.iter().all(|p| p.is_finite()) && (v[1] - v[0]).cross(v[2] - v[0]).length_squared() > 0.0 {
                tris.push(v);
            }
        }
    }
    if tris.is_empty() {
        return Err(format!("{}: OBJ file has no triangles", path.display()));
    }
    Ok(tris)
}
