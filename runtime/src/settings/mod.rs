//! The settings stage: how to render, as plain data. The scene file's
//! `[render]` table and the command line's overrides fill a
//! [`RenderSettings`] (`crate::build`); the integrator, the film's
//! adaptive passes and the tile driver read it. [`quality`] holds the
//! presets, [`sampling`] the adaptive and progressive controls.

pub mod quality;
pub mod sampling;

use std::path::PathBuf;

/// Volume integration methods.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Method {
    /// Delta tracking for distances, residual ratio tracking for
    /// transmittance (unbiased).
    Tracking,
    /// Decoupled ray marching (Kulla & Fajardo 2012): one jittered march
    /// per ray, distances sampled from the table (biased by the step).
    Decoupled,
}

/// How camera rays that see no surface estimate their alpha, `1 -
/// transmittance` (decoupled marching always reads it from its table).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum AlphaMethod {
    /// A ratio-tracking transmittance estimate of the whole camera ray:
    /// smooth, but it walks the ray to its end (in dense media more shader
    /// calls than the rest of the path: 58% of cloud64_ms's preview).
    Ratio,
    /// The camera path's own free flight: its weight where it escapes, 0
    /// where it collides. Unbiased and free, but one binary estimate per
    /// sample in grey media, so noisy at few samples.
    Path,
}

/// How shadow rays estimate media transmittance.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ShadowMethod {
    /// Residual ratio tracking (unbiased).
    Ratio,
    /// Jittered ray marching with `shadow_step` (biased by the step).
    March,
}

/// Where the multiple-scattering approximation (DESIGN §7) applies.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum MsMode {
    /// Plain transport (single and brute-force multiple scattering).
    Off,
    /// On the shadow rays of the first medium scattering vertex; the path
    /// ends there (direct lighting only).
    Camera,
    /// On the shadow rays of the first two medium scattering vertices (one
    /// indirect bounce); the path ends at the second.
    CameraIndirect,
}

impl MsMode {
    /// How many medium scattering vertices use the approximation (0: off).
    pub fn depth(self) -> u32 {
        match self {
            MsMode::Off => 0,
            MsMode::Camera => 1,
            MsMode::CameraIndirect => 2,
        }
    }
}

/// Which direct-lighting estimators the integrator combines.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// Light sampling and BSDF/phase sampling, power-heuristic MIS.
    Mis,
    /// Light sampling only (emitters hit by scattered rays count only when
    /// light sampling cannot reach them).
    LightOnly,
    /// BSDF/phase sampling only (brute force; delta lights are invisible).
    BsdfOnly,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub seed: u64,
    /// 0 = all cores.
    pub threads: usize,
    pub method: Method,
    /// Decoupled marching step in world units; `None`: 1/64 of each ray's
    /// occupied extent.
    pub march_step: Option<f32>,
    /// Shadow-ray transmittance estimator; `None`: ratio tracking with
    /// `Tracking`, marching with `Decoupled`.
    pub shadow: Option<ShadowMethod>,
    /// Marched shadow-ray step in world units; `None`: 1/32 of the shadow
    /// ray's occupied extent.
    pub shadow_step: Option<f32>,
    /// Equiangular sampling toward point, spot and area lights, combined
    /// with distance sampling by one-sample MIS (no effect without such
    /// lights).
    pub equiangular: bool,
    /// Emitting media become a light ([`crate::media_light`]): shading
    /// points sample their emission by next-event estimation, and rays
    /// gather it by a track-length estimator. Off, only the free flights'
    /// collisions find it.
    pub media_lights: bool,
    pub ms: MsMode,
    pub alpha: AlphaMethod,
    pub strategy: Strategy,
    pub max_surface_bounces: u32,
    pub max_volume_bounces: u32,
    pub rr_depth: u32,
    pub tile_size: u32,
    pub exr: Option<PathBuf>,
    pub png: Option<PathBuf>,
    pub half: bool,
    /// The preset these settings started from, if any.
    pub quality: Option<crate::settings::quality::Quality>,
    /// Adaptive sampling and time limits.
    pub sampling: crate::settings::sampling::Sampling,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 320,
            height: 240,
            spp: 16,
            seed: 0,
            threads: 0,
            method: Method::Tracking,
            march_step: None,
            shadow: None,
            shadow_step: None,
            equiangular: true,
            media_lights: true,
            ms: MsMode::Off,
            // The beauty does not need the ratio-tracked alpha, which
            // walks every camera ray to its end (41% of a dense scene's
            // render time); compositing can ask for it.
            alpha: AlphaMethod::Path,
            strategy: Strategy::Mis,
            max_surface_bounces: 8,
            max_volume_bounces: 64,
            rr_depth: 3,
            tile_size: 16,
            exr: None,
            png: None,
            half: false,
            quality: None,
            sampling: crate::settings::sampling::Sampling::default(),
        }
    }
}
