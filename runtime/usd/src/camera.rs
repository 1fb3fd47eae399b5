//! `UsdGeomCamera` as the `[camera]` table.
//!
//! - The camera looks down its -Z axis with +Y up; its world position,
//!   view direction and up come from its transform at the frame's time.
//! - The horizontal field of view is `2 atan(horizontalAperture / (2
//!   focalLength))`. When the image's aspect differs from the apertures',
//!   the aperture is expanded to fit (UsdRender's default
//!   `aspectRatioConformPolicy`, `expandAperture`).
//! - Depth of field: `fStop > 0` gives a thin lens of radius
//!   `focalLength / (2 fStop)`, the focal length in tenths of a scene unit
//!   (UsdGeomCamera's lens units), focused at `focusDistance`.
//! - `shutter:open` / `shutter:close` (time codes relative to the frame)
//!   are the shutter; velocities are per second, so volumes scale them by
//!   `1 / timeCodesPerSecond` (see `volumes`).
//! - `clippingRange` and `exposure` are not applied (said once).

use glam::DVec3;
use openusd::usd::Prim;
use toml::{Table, Value};

use crate::document::{num, table, vec3};
use crate::read::Reader;
use nimbus_runtime::scene_file::SceneError;

/// The camera at `prim`, for an image `aspect` wide per unit of height.
pub(crate) fn camera(r: &Reader, prim: &Prim, aspect: f64) -> Result<(Table, [f64; 2]), SceneError> {
    let key = |a: &str| format!("{}.{a}", prim.path());
    if let Some(p) = r.token(prim, "projection")?
        && p != "perspective"
    {
        return Err(r.error(key("projection"), format!("Nimbus renders perspective cameras only, not `{p}`")));
    }
    let m = r.world(prim)?;
    let position = m.transform_point3(DVec3::ZERO);
    let forward = m.transform_vector3(-DVec3::Z);
    let up = m.transform_vector3(DVec3::Y);
    if forward.length() < 1e-12 || up.length() < 1e-12 {
        return Err(r.error(prim.path(), "its transform collapses the view direction"));
    }
    let focal = r.f64(prim, "focalLength")?.unwrap_or(50.0);
    let h_ap = r.f64(prim, "horizontalAperture")?.unwrap_or(20.955);
    let v_ap = r.f64(prim, "verticalAperture")?.unwrap_or(15.2908);
    if !(focal > 0.0) {
        return Err(r.error(key("focalLength"), format!("must be positive, got {focal}")));
    }
    if !(h_ap > 0.0 && v_ap > 0.0) {
        return Err(r.error(key("horizontalAperture"), "the apertures must be positive"));
    }
    let h_ap = h_ap.max(v_ap * aspect);
    let fov = 2.0 * (h_ap / (2.0 * focal)).atan().to_degrees();
    // A unit step along the view: look_at - position is then the view
    // direction itself, as a scene file's look_at at any distance gives.
    let mut t = table([
        ("position", vec3(position)),
        ("look_at", vec3(position + forward.normalize())),
        ("up", vec3(up.normalize())),
        ("fov", num(fov)),
    ]);
    let f_stop = r.f64(prim, "fStop")?.unwrap_or(0.0);
    if f_stop > 0.0 {
        let focus = r.f64(prim, "focusDistance")?.unwrap_or(0.0);
        if !(focus > 0.0) {
            return Err(
                r.error(key("focusDistance"), "a camera with an fStop needs a positive focusDistance")
            );
        }
        t.insert("aperture_radius".into(), num(0.1 * focal / (2.0 * f_stop)));
        t.insert("focus_distance".into(), num(focus));
    }
    let open = r.f64(prim, "shutter:open")?.unwrap_or(0.0);
    let close = r.f64(prim, "shutter:close")?.unwrap_or(0.0);
    if close < open {
        return Err(r.error(key("shutter:close"), format!("closes ({close}) before it opens ({open})")));
    }
    if close > open {
        t.insert("shutter".into(), Value::Array(vec![num(open), num(close)]));
    }
    for name in ["clippingRange", "exposure", "horizontalApertureOffset", "verticalApertureOffset"] {
        if r.authored(prim, name) {
            r.warn(prim.path(), format!("`{name}` is not applied"));
        }
    }
    Ok((t, [open, close]))
}
