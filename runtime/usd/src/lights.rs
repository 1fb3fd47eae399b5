//! UsdLux lights as Nimbus lights, with the units of the UsdLux
//! specification (the "Quantities and Units" of `UsdLuxLightAPI`):
//!
//! - every light's scalar emission is `L = intensity * 2^exposure`, times
//!   `color`, times the blackbody colour of `colorTemperature` when
//!   `enableColorTemperature` is on (normalised so that 6500 K is white);
//!   `L` is radiance (nits, in the scene's linear RGB);
//! - `SphereLight`, `RectLight`, `DiskLight` emit radiance `L`, divided by
//!   their world-space area when `normalize` is on (a sphere's `4 pi r^2`,
//!   a disk's `pi r^2`, a rectangle's `w h`), so their power no longer
//!   depends on their size;
//! - `SphereLight` with `treatAsPoint` is a point light of the same far
//!   field: intensity `I = L pi r^2` (`L / 4` when normalised);
//! - `DistantLight` of angular diameter `angle` is a disk of directions of
//!   radiance `L` (divided by `pi sin^2(angle / 2)` when normalised): its
//!   irradiance on a plane facing it is `E = L pi sin^2(angle / 2)`, or
//!   `E = L` when normalised; with `angle = 0` it is a delta light of
//!   irradiance `E = L` either way (the size factor is 1);
//! - `DomeLight` is the sky at radiance `L` times its lat-long texture,
//!   which maps as Hydra's and `nimbus_runtime::sky` do (u = 0 towards
//!   -Z, 0.25 towards +X, v = 0 the +Y pole); only a turn about the up
//!   axis orients it.
//!
//! Lights shine along their -Z axis; area lights are centred in their XY
//! plane. `runtime/usd/tests` checks each of these numbers against a
//! render.

use glam::{DMat4, DVec3};
use openusd::usd::Prim;
use toml::Table;

use crate::document::{num, path, table, text, vec3};
use crate::read::{Reader, type_name};
use nimbus_runtime::scene_file::SceneError;

/// The light types read here.
pub(crate) const LIGHT_TYPES: &[&str] =
    &["DistantLight", "SphereLight", "RectLight", "DiskLight", "DomeLight", "DomeLight_1"];

/// The light at `prim` as a `[[lights]]` table, `None` when it emits
/// nothing (zero intensity or colour is still a light: it renders black).
pub(crate) fn light(r: &Reader, prim: &Prim) -> Result<Table, SceneError> {
    let kind = type_name(prim);
    let m = r.world(prim)?;
    let l = emission(r, prim)?;
    let normalize = r.bool_or(prim, "inputs:normalize", false)?;
    for unsupported in ["inputs:shaping:cone:angle", "inputs:shaping:ies:file", "inputs:shaping:focus"] {
        if r.authored(prim, unsupported) {
            r.warn(
                prim.path(),
                format!("`{unsupported}` (light shaping) is not supported; the light is unshaped"),
            );
        }
    }
    for (name, fallback) in [("inputs:diffuse", 1.0), ("inputs:specular", 1.0)] {
        if r.f64(prim, name)?.is_some_and(|v| v != fallback) {
            r.warn(prim.path(), format!("`{name}` is not supported (Nimbus lights are physical)"));
        }
    }
    Ok(match kind.as_str() {
        "DistantLight" => {
            let angle = r.f32_or(prim, "inputs:angle", 0.53)?;
            if !(0.0..180.0).contains(&angle) {
                return Err(r.error(
                    format!("{}.inputs:angle", prim.path()),
                    format!("Nimbus's distant lights take angles in [0, 180) degrees, got {angle}"),
                ));
            }
            let half = f64::from(angle).to_radians() * 0.5;
            let size = if angle > 0.0 { std::f64::consts::PI * half.sin().powi(2) } else { 1.0 };
            let irradiance = if normalize { l } else { l * size };
            let to_light = axis(m, DVec3::Z, r, prim)?;
            let mut t = table([
                ("type", text("distant")),
                ("direction", vec3(to_light)),
                ("irradiance", vec3(irradiance)),
            ]);
            if angle > 0.0 {
                t.insert("angular_diameter".into(), num(angle.into()));
            }
            t
        }
        "SphereLight" => {
            let (center, scale) = (m.transform_point3(DVec3::ZERO), uniform_scale(r, prim, m)?);
            let radius = f64::from(r.f32_or(prim, "inputs:radius", 0.5)?) * scale;
            if r.bool_or(prim, "treatAsPoint", false)? || radius == 0.0 {
                let intensity = if normalize { l / 4.0 } else { l * std::f64::consts::PI * radius * radius };
                table([("type", text("point")), ("position", vec3(center)), ("intensity", vec3(intensity))])
            } else {
                let area = 4.0 * std::f64::consts::PI * radius * radius;
                let radiance = if normalize { l / area } else { l };
                table([
                    ("type", text("sphere")),
                    ("center", vec3(center)),
                    ("radius", num(radius)),
                    ("radiance", vec3(radiance)),
                ])
            }
        }
        "RectLight" => {
            let w = f64::from(r.f32_or(prim, "inputs:width", 1.0)?);
            let h = f64::from(r.f32_or(prim, "inputs:height", 1.0)?);
            if r.authored(prim, "inputs:texture:file") {
                r.warn(
                    prim.path(),
                    "`inputs:texture:file` on a RectLight is not supported; it emits its colour",
                );
            }
            // Emits along -Z: edge1 x edge2 = Y x X = -Z.
            let corner = m.transform_point3(DVec3::new(-0.5 * w, -0.5 * h, 0.0));
            let edge1 = m.transform_vector3(DVec3::new(0.0, h, 0.0));
            let edge2 = m.transform_vector3(DVec3::new(w, 0.0, 0.0));
            let area = edge1.cross(edge2).length();
            if area <= 0.0 {
                return Err(r.error(prim.path(), "the rectangle has no area (width, height or transform)"));
            }
            let radiance = if normalize { l / area } else { l };
            table([
                ("type", text("quad")),
                ("corner", vec3(corner)),
                ("edge1", vec3(edge1)),
                ("edge2", vec3(edge2)),
                ("radiance", vec3(radiance)),
            ])
        }
        "DiskLight" => {
            let radius = f64::from(r.f32_or(prim, "inputs:radius", 0.5)?) * uniform_scale(r, prim, m)?;
            if radius <= 0.0 {
                return Err(r.error(format!("{}.inputs:radius", prim.path()), "must be positive"));
            }
            let radiance = if normalize { l / (std::f64::consts::PI * radius * radius) } else { l };
            table([
                ("type", text("disk")),
                ("center", vec3(m.transform_point3(DVec3::ZERO))),
                ("normal", vec3(axis(m, -DVec3::Z, r, prim)?)),
                ("radius", num(radius)),
                ("radiance", vec3(radiance)),
            ])
        }
        _ => dome(r, prim, m, l)?,
    })
}

/// `DomeLight` (and `DomeLight_1`): constant, or a lat-long texture turned
/// about the up axis.
fn dome(r: &Reader, prim: &Prim, m: DMat4, l: DVec3) -> Result<Table, SceneError> {
    // The dome's own frame in the world: only a turn about +Y is a sky
    // rotation. Hydra's default orientation is Nimbus's (u = 0 at -Z, +Y up).
    let y = m.transform_vector3(DVec3::Y).normalize_or_zero();
    let x = m.transform_vector3(DVec3::X).normalize_or_zero();
    let rotation = (-x.z).atan2(x.x).to_degrees();
    let format = r.token(prim, "inputs:texture:format")?.unwrap_or_else(|| "automatic".into());
    let texture = r.asset(prim, "inputs:texture:file")?;
    // A constant dome looks the same however it is turned.
    if texture.is_some() && (y - DVec3::Y).length() > 1e-4 {
        r.warn(
            prim.path(),
            "the dome is tilted off the up axis; Nimbus turns skies about the up axis only, so the tilt is ignored",
        );
    }
    let mut t = table([("type", text("sky")), ("radiance", vec3(l))]);
    if let Some(file) = texture {
        if !matches!(format.as_str(), "automatic" | "latlong") {
            return Err(r.error(
                format!("{}.inputs:texture:format", prim.path()),
                format!("Nimbus reads lat-long dome textures only, not `{format}`"),
            ));
        }
        // The texel carries the colour; the emission scales it.
        t.insert("texture".into(), path(&file));
    }
    if rotation.abs() > 1e-9 {
        t.insert("rotation".into(), num(rotation));
    }
    Ok(t)
}

/// `L = intensity * 2^exposure * color * blackbody(colorTemperature)`.
fn emission(r: &Reader, prim: &Prim) -> Result<DVec3, SceneError> {
    let fallback = if type_name(prim) == "DistantLight" { 50000.0 } else { 1.0 };
    let intensity = r.f64(prim, "inputs:intensity")?.unwrap_or(fallback);
    let exposure = r.f64(prim, "inputs:exposure")?.unwrap_or(0.0);
    let color = r.vec3(prim, "inputs:color")?.unwrap_or(DVec3::ONE);
    let mut l = color * (intensity * exposure.exp2());
    if r.bool_or(prim, "inputs:enableColorTemperature", false)? {
        let k = r.f64(prim, "inputs:colorTemperature")?.unwrap_or(6500.0);
        l *= temperature_color(k);
    }
    if !l.is_finite() || l.min_element() < 0.0 {
        return Err(r.error(prim.path(), format!("its emission must be finite and non-negative, got {l}")));
    }
    Ok(l)
}

/// The linear RGB of a blackbody at `kelvin` (OSL's `blackbody`, clamped
/// to UsdLux's 1000-10000 K), scaled per channel so that 6500 K is white.
pub(crate) fn temperature_color(kelvin: f64) -> DVec3 {
    let bb = |k: f64| {
        let c = nimbus_lang::library::color::blackbody(k.clamp(1000.0, 10000.0) as f32);
        DVec3::new(c[0].into(), c[1].into(), c[2].into())
    };
    bb(kelvin) / bb(6500.0)
}

/// The world direction of the light's local `axis`, as transformed: the
/// scene build normalises it (in `f32`, as it does a scene file's), so a
/// stage that spells a scene file's direction builds the same light.
fn axis(m: DMat4, local: DVec3, r: &Reader, prim: &Prim) -> Result<DVec3, SceneError> {
    let d = m.transform_vector3(local);
    if !(d.length() > 1e-12) {
        return Err(r.error(prim.path(), "its transform collapses the light's axis"));
    }
    Ok(d)
}

/// The scale of a transform that must scale uniformly (a sphere or disk
/// stays round only under uniform scale).
pub(crate) fn uniform_scale(r: &Reader, prim: &Prim, m: DMat4) -> Result<f64, SceneError> {
    let s = [DVec3::X, DVec3::Y, DVec3::Z].map(|a| m.transform_vector3(a).length());
    let (lo, hi) = (s[0].min(s[1]).min(s[2]), s[0].max(s[1]).max(s[2]));
    if hi - lo > 1e-6 * hi.max(1.0) {
        return Err(r.error(
            prim.path(),
            format!(
                "its transform scales unevenly ({:.6}, {:.6}, {:.6}); Nimbus needs uniform scale here",
                s[0], s[1], s[2]
            ),
        ));
    }
    Ok(hi)
}
