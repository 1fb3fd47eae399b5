//! Building the scene file's `[[lights]]`.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::Ctx;
use crate::lights::Light;
use crate::math::Rgb;
use crate::scene_file::LightDef;
use crate::scene_file::checks::*;
use crate::scene_file::{S, SceneError};
use crate::sky::{Sky, SkyTexture};

pub(super) fn build_light(ctx: &Ctx, sl: &S<LightDef>) -> Result<Light, SceneError> {
    let l = sl.get_ref();
    let kind = l.kind.get_ref().as_str();
    let g = given!(
        l,
        position,
        intensity,
        direction,
        cone_angle,
        falloff,
        irradiance,
        angular_diameter,
        radiance,
        corner,
        edge1,
        edge2,
        center,
        normal,
        radius,
        two_sided,
        texture,
        rotation,
        scale
    );
    let what = format!("a {kind} light");
    Ok(match kind {
        "point" => {
            only(ctx, "point light", &g, &["position", "intensity"])?;
            Light::Point {
                position: finite3(ctx, ctx.req_s(&l.position, sl, "position", &what)?, "position")?,
                intensity: color(ctx, &l.intensity, "intensity", Rgb::ONE)?,
            }
        }
        "spot" => {
            only(ctx, "spot light", &g, &["position", "intensity", "direction", "cone_angle", "falloff"])?;
            let cone = l.cone_angle.as_ref().map_or(Ok(30.0), |v| positive(ctx, v, "cone_angle"))?;
            if cone >= 180.0 {
                return ctx.err(
                    l.cone_angle.as_ref().map_or(sl.span(), |v| v.span()),
                    "cone_angle",
                    "must be below 180 degrees",
                );
            }
            let falloff = l.falloff.as_ref().map_or(0.0, |v| *v.get_ref());
            if !(0.0..=cone).contains(&falloff) {
                return ctx.err(
                    l.falloff.as_ref().map_or(sl.span(), |v| v.span()),
                    "falloff",
                    format!("must be between 0 and cone_angle ({cone}), got {falloff}"),
                );
            }
            Light::Spot {
                position: finite3(ctx, ctx.req_s(&l.position, sl, "position", &what)?, "position")?,
                direction: unit3(ctx, ctx.req_s(&l.direction, sl, "direction", &what)?, "direction")?,
                intensity: color(ctx, &l.intensity, "intensity", Rgb::ONE)?,
                cos_outer: cone.to_radians().cos(),
                cos_inner: (cone - falloff).to_radians().cos(),
            }
        }
        "distant" => {
            only(ctx, "distant light", &g, &["direction", "irradiance", "angular_diameter"])?;
            let dia = l.angular_diameter.as_ref().map_or(0.0, |v| *v.get_ref());
            if !(0.0..180.0).contains(&dia) {
                return ctx.err(
                    l.angular_diameter.as_ref().map_or(sl.span(), |v| v.span()),
                    "angular_diameter",
                    format!("must be in [0, 180) degrees, got {dia}"),
                );
            }
            Light::distant(
                unit3(ctx, ctx.req_s(&l.direction, sl, "direction", &what)?, "direction")?,
                color(ctx, &l.irradiance, "irradiance", Rgb::ONE)?,
                dia.to_radians(),
            )
        }
        "quad" => {
            only(ctx, "quad light", &g, &["corner", "edge1", "edge2", "radiance", "two_sided"])?;
            let e1 = finite3(ctx, ctx.req_s(&l.edge1, sl, "edge1", &what)?, "edge1")?;
            let e2 = finite3(ctx, ctx.req_s(&l.edge2, sl, "edge2", &what)?, "edge2")?;
            if !(e1.cross(e2).length() > 0.0) {
                return ctx.err(
                    l.edge2.as_ref().map_or(sl.span(), |v| v.span()),
                    "edge2",
                    "quad has zero area (edges parallel or zero)",
                );
            }
            Light::Quad {
                corner: finite3(ctx, ctx.req_s(&l.corner, sl, "corner", &what)?, "corner")?,
                edge1: e1,
                edge2: e2,
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
                two_sided: l.two_sided.as_ref().is_some_and(|v| *v.get_ref()),
            }
        }
        "disk" => {
            only(ctx, "disk light", &g, &["center", "normal", "radius", "radiance", "two_sided"])?;
            Light::Disk {
                center: finite3(ctx, ctx.req_s(&l.center, sl, "center", &what)?, "center")?,
                normal: unit3(ctx, ctx.req_s(&l.normal, sl, "normal", &what)?, "normal")?,
                radius: positive(ctx, ctx.req_s(&l.radius, sl, "radius", &what)?, "radius")?,
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
                two_sided: l.two_sided.as_ref().is_some_and(|v| *v.get_ref()),
            }
        }
        "sphere" => {
            only(ctx, "sphere light", &g, &["center", "radius", "radiance"])?;
            Light::Sphere {
                center: finite3(ctx, ctx.req_s(&l.center, sl, "center", &what)?, "center")?,
                radius: positive(ctx, ctx.req_s(&l.radius, sl, "radius", &what)?, "radius")?,
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
            }
        }
        "sky" => {
            only(ctx, "sky", &g, &["radiance", "texture", "rotation", "scale"])?;
            let texture = match &l.texture {
                Some(t) => {
                    let p = ctx.path(t, "texture")?;
                    Some(SkyTexture::load_exr(&p).or_else(|m| ctx.err(t.span(), "texture", m))?)
                }
                None => None,
            };
            let intensity = l.scale.as_ref().map_or(1.0, |v| *v.get_ref());
            if !(intensity >= 0.0 && intensity.is_finite()) {
                return ctx.err(
                    l.scale.as_ref().map_or(sl.span(), |v| v.span()),
                    "scale",
                    "must be finite and non-negative",
                );
            }
            Light::Sky(Sky {
                radiance: color(ctx, &l.radiance, "radiance", Rgb::ONE)?,
                intensity,
                rotation: l.rotation.as_ref().map_or(0.0, |v| v.get_ref().to_radians()),
                texture,
            })
        }
        other => {
            return ctx.err(
                l.kind.span(),
                "type",
                format!(
                    "unknown light type `{other}` (expected point, spot, distant, quad, disk, sphere or sky)"
                ),
            );
        }
    })
}
