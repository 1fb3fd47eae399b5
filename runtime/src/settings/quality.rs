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
//! A preset sets samples per pixel, path depth, the volume method, the
//! multiple-scattering approximation and the alpha estimator: all but
//! `reference` take alpha from the camera path (the default), since the
//! ratio-tracked alpha walks every camera ray to its end (cloud64 at 4
//! spp: 4.00 s with it, 1.86 s without, the beauty's RMSE unchanged at
//! 0.0288); at production sample counts the path alpha is about as
//! converged as the beauty. `reference` keeps the smooth ratio-tracked
//! alpha; any preset takes `alpha = "ratio"` for compositing. The fast
//! end replaces multiple-scattering bounces by the octave approximation on
//! camera vertices; the accurate end is brute-force bounces (Russian
//! roulette late). Every preset tracks (unbiased): decoupled marching pays
//! off on voxel clouds (twice the single-scattering efficiency on cloud64)
//! but costs a shader call per step on procedural volumes (a 4-spp marched
//! preview of examples/fog_bank.toml took 2x a tracked 16-spp render), so
//! it stays an explicit `method = "decoupled"` choice. The column is kept
//! so a preset can choose it. Under `strategy = "bsdf"`, which the
//! approximation cannot use, a preset leaves `ms` off.

use crate::settings::{AlphaMethod, Method, MsMode, RenderSettings, Strategy};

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
    pub method: Method,
    pub ms: MsMode,
    pub alpha: AlphaMethod,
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
        method: Method::Tracking,
        ms: MsMode::Camera,
        alpha: AlphaMethod::Path,
    },
    // Look development: short paths, visible noise.
    Preset {
        quality: Quality::Draft,
        name: "draft",
        spp: 16,
        max_surface_bounces: 2,
        max_volume_bounces: 4,
        rr_depth: 2,
        method: Method::Tracking,
        ms: MsMode::Camera,
        alpha: AlphaMethod::Path,
    },
    // Final frames.
    Preset {
        quality: Quality::Production,
        name: "production",
        spp: 256,
        max_surface_bounces: 8,
        max_volume_bounces: 64,
        rr_depth: 3,
        method: Method::Tracking,
        ms: MsMode::Off,
        alpha: AlphaMethod::Path,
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
        method: Method::Tracking,
        ms: MsMode::Off,
        alpha: AlphaMethod::Ratio,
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
    ///
    /// A scene that asks for single scattering (`max_volume_bounces <= 1`
    /// when the preset is applied, e.g. examples/cloud64.toml under
    /// `--quality` or `--preview`) keeps its bounce count and `ms` mode: a
    /// preset trades noise and depth for time but must not add scattering
    /// orders the scene's own render does not have (the approximation made
    /// a preview of cloud64 1.8x as bright as its render).
    pub fn apply(self, st: &mut RenderSettings) {
        let p = self.preset();
        let single = st.max_volume_bounces <= 1;
        st.spp = p.spp;
        st.max_surface_bounces = p.max_surface_bounces;
        st.rr_depth = p.rr_depth;
        st.method = p.method;
        st.alpha = p.alpha;
        if st.strategy == Strategy::BsdfOnly {
            st.ms = MsMode::Off;
        } else if !single {
            st.ms = p.ms;
        }
        if !single {
            st.max_volume_bounces = p.max_volume_bounces;
        }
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
        assert_eq!((st.method, st.ms, st.alpha), (Method::Tracking, MsMode::Camera, AlphaMethod::Path));
        Quality::Reference.apply(&mut st);
        assert_eq!((st.method, st.ms, st.alpha), (Method::Tracking, MsMode::Off, AlphaMethod::Ratio));
        st.method = Method::Decoupled;
        Quality::Production.apply(&mut st);
        assert_eq!(st.method, Method::Tracking, "a preset sets the method");
        let mut bsdf = RenderSettings { strategy: Strategy::BsdfOnly, ..RenderSettings::default() };
        Quality::Preview.apply(&mut bsdf);
        assert_eq!(bsdf.ms, MsMode::Off, "the approximation needs light sampling");
        let mut single = RenderSettings { max_volume_bounces: 1, ..RenderSettings::default() };
        Quality::Preview.apply(&mut single);
        assert_eq!((single.spp, single.max_volume_bounces, single.ms), (4, 1, MsMode::Off), "stays single");
        let mut none = RenderSettings { max_volume_bounces: 0, ..RenderSettings::default() };
        Quality::Reference.apply(&mut none);
        assert_eq!((none.max_volume_bounces, none.ms), (0, MsMode::Off), "no volume bounce stays none");
    }
}
