//! Quality presets: one named point on the speed/accuracy trade per row of
//! [`PRESETS`], the single table that `--quality` and `[render] quality`
//! read.
//!
//! Precedence, lowest first: built-in defaults, the scene file's
//! `quality`, the scene file's explicit `[render]` keys, the command line's
//! `--quality`, the command line's explicit options (`--spp`, `--set`,
//! ...). So an explicit setting always beats a preset at its own level, and
//! the command line beats the file (`--quality preview` previews a scene
//! whose file asks for 1024 spp).
//!
//! A preset sets samples per pixel and path depth (the brute-force
//! multiple-scattering end of the trade is many volume bounces with
//! Russian roulette late). The volume method, marching step and the
//! multiple-scattering approximation join the table as columns when the
//! decoupled integrator lands; until then every preset uses unbiased
//! tracking.

use crate::scene::RenderSettings;

/// The named presets.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Quality {
    Preview,
    Draft,
    Production,
    Reference,
}

/// One row of the table.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Preset {
    pub quality: Quality,
    pub name: &'static str,
    pub spp: u32,
    pub max_surface_bounces: u32,
    pub max_volume_bounces: u32,
    pub rr_depth: u32,
}

/// The presets, fastest first. Each step costs roughly 4-8x the one before.
pub const PRESETS: [Preset; 4] = [
    // Interactive look: direct lighting plus one bounce.
    Preset {
        quality: Quality::Preview,
        name: "preview",
        spp: 4,
        max_surface_bounces: 1,
        max_volume_bounces: 1,
        rr_depth: 1,
    },
    // Look development: short paths, visible noise.
    Preset {
        quality: Quality::Draft,
        name: "draft",
        spp: 16,
        max_surface_bounces: 2,
        max_volume_bounces: 4,
        rr_depth: 2,
    },
    // Final frames.
    Preset {
        quality: Quality::Production,
        name: "production",
        spp: 256,
        max_surface_bounces: 8,
        max_volume_bounces: 64,
        rr_depth: 3,
    },
    // Ground truth for measuring the others: brute-force multiple
    // scattering (depth bounded only by Russian roulette in practice).
    Preset {
        quality: Quality::Reference,
        name: "reference",
        spp: 4096,
        max_surface_bounces: 64,
        max_volume_bounces: 100000,
        rr_depth: 16,
    },
];

impl Quality {
    /// The preset named `s` (`preview`, `draft`, `production`, `reference`).
    pub fn parse(s: &str) -> Option<Quality> {
        PRESETS.iter().find(|p| p.name == s).map(|p| p.quality)
    }

    /// The names, for error messages and `--help`.
    pub fn names() -> String {
        PRESETS.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
    }

    pub fn preset(self) -> &'static Preset {
        // The table has one row per variant (checked by a test).
        PRESETS.iter().find(|p| p.quality == self).unwrap_or(&PRESETS[0])
    }

    pub fn name(self) -> &'static str {
        self.preset().name
    }

    /// Sets the preset's columns in `st` and records the choice.
    pub fn apply(self, st: &mut RenderSettings) {
        let p = self.preset();
        st.spp = p.spp;
        st.max_surface_bounces = p.max_surface_bounces;
        st.max_volume_bounces = p.max_volume_bounces;
        st.rr_depth = p.rr_depth;
        st.quality = Some(self);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_has_exactly_one_row_and_costs_grow() {
        for q in [Quality::Preview, Quality::Draft, Quality::Production, Quality::Reference] {
            assert_eq!(PRESETS.iter().filter(|p| p.quality == q).count(), 1);
            assert_eq!(Quality::parse(q.name()), Some(q));
        }
        for w in PRESETS.windows(2) {
            assert!(w[0].spp < w[1].spp && w[0].max_volume_bounces < w[1].max_volume_bounces);
        }
        assert_eq!(Quality::parse("Preview"), None);
        assert_eq!(Quality::names(), "preview, draft, production, reference");
    }

    #[test]
    fn apply_sets_the_columns() {
        let mut st = RenderSettings::default();
        Quality::Draft.apply(&mut st);
        assert_eq!((st.spp, st.max_volume_bounces, st.quality), (16, 4, Some(Quality::Draft)));
    }
}
