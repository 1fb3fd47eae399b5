//! Light groups: `[[lights]] group = "key"` and `[[volumes]] light_group =
//! "fire"` name the group a light's (or a volume's emission's)
//! contribution is filed under, so that comp can rebalance them without a
//! re-render.
//!
//! Group 0 is [`DEFAULT_GROUP`]: lights and volumes without a group, and
//! emissive surfaces that are not lights. Named groups follow in order of
//! first appearance in the file (lights first, then volumes). A scene that
//! names no group has no groups ([`LightGroups::names`] empty): its film
//! and files are exactly what they were before groups existed.
//!
//! The transport files every contribution under exactly one group (module
//! docs of [`crate::transport`]), so the groups sum to the beauty up to
//! float addition order. A volume's emission is filed under its own group;
//! where emitting volumes of different groups overlap, each point's
//! emission is split by the volumes' own emissions there
//! ([`LightGroups::media_uniform`] is `None`).

use super::Ctx;
use crate::scene_file::{S, SceneError};

/// The group of lights and volumes that name none.
pub const DEFAULT_GROUP: &str = "default";

/// At most this many groups, the default included (a path sample carries
/// one colour per group).
pub const MAX_LIGHT_GROUPS: usize = 16;

/// The scene's light groups (module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LightGroups {
    /// The groups' names, [`DEFAULT_GROUP`] first; empty when the scene
    /// names no group.
    pub names: Vec<String>,
    /// Per light of [`super::Scene::lights`], its group (lights past the
    /// end, the media light included, are group 0; the media light's
    /// contributions are filed by the volumes instead).
    pub light: Vec<u16>,
    /// Per medium of [`super::Scene::media`], the group of its emission.
    pub media: Vec<u16>,
}

impl LightGroups {
    /// The group of light `li`.
    #[inline]
    pub fn light(&self, li: usize) -> u16 {
        self.light.get(li).copied().unwrap_or(0)
    }

    /// The group of every medium's emission when they all share one
    /// (always so without groups); `None` when emission must be split by
    /// medium.
    #[inline]
    pub fn media_uniform(&self) -> Option<u16> {
        match self.media.split_first() {
            None => Some(0),
            Some((&g, rest)) => rest.iter().all(|&h| h == g).then_some(g),
        }
    }

    /// Whether the scene names any group (and its files carry them).
    pub fn any(&self) -> bool {
        !self.names.is_empty()
    }
}

/// Assigns the groups named by `lights` and `volumes` (the `group` and
/// `light_group` keys, in file order): names are checked (1 to 64
/// characters of `A-Z a-z 0-9 _`, so that `light_<name>.R` is a plain EXR
/// channel name), and at most [`MAX_LIGHT_GROUPS`] groups exist.
pub(super) fn assign(
    ctx: &Ctx,
    lights: &[Option<&S<String>>],
    volumes: &[Option<&S<String>>],
) -> Result<LightGroups, SceneError> {
    let mut names = vec![DEFAULT_GROUP.to_string()];
    let mut index = |s: Option<&S<String>>, key: &str| -> Result<u16, SceneError> {
        let Some(s) = s else {
            return Ok(0);
        };
        let n = s.get_ref();
        if n.is_empty() || n.len() > 64 || !n.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
            return ctx.err(s.span(), key, format!("`{n}`: a group name is 1 to 64 letters, digits or `_`"));
        }
        if let Some(i) = names.iter().position(|m| m == n) {
            return Ok(i as u16);
        }
        if names.len() == MAX_LIGHT_GROUPS {
            return ctx.err(
                s.span(),
                key,
                format!("`{n}`: at most {MAX_LIGHT_GROUPS} light groups, `{DEFAULT_GROUP}` included"),
            );
        }
        names.push(n.clone());
        Ok((names.len() - 1) as u16)
    };
    let light = lights.iter().map(|s| index(*s, "group")).collect::<Result<Vec<_>, _>>()?;
    let media = volumes.iter().map(|s| index(*s, "light_group")).collect::<Result<Vec<_>, _>>()?;
    let named = lights.iter().chain(volumes).any(Option::is_some);
    if !named {
        return Ok(LightGroups::default());
    }
    Ok(LightGroups { names, light, media })
}
