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

/// Where the multiple-scattering approximation applies (docs/architecture.md,
/// "The multiple-scattering approximation").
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

/// The largest image side, in pixels, a scene or an override may ask for.
pub const MAX_IMAGE_SIDE: u32 = 65536;

/// The most pixels an image may have (2^28: a 16k x 16k image, whose film
/// holds about 20 GiB).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;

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
    /// Write the beauty denoised by OIDN ([`crate::output::denoise`]),
    /// the undenoised one kept as the EXR's `noisy` layer.
    pub denoise: bool,
    /// Render only this window of the image ([`Crop`]); its pixels are
    /// exactly the whole render's.
    pub crop: Option<Crop>,
    /// The frame of a sequence (`[render] frame` or `--frame`): `$F`-style
    /// tokens in the scene's paths resolve to it ([`crate::scene_file::frames`]).
    pub frame: Option<i64>,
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
            denoise: false,
            crop: None,
            frame: None,
            quality: None,
            sampling: crate::settings::sampling::Sampling::default(),
        }
    }
}

/// A window of the image in pixels, half-open: `x0 <= x < x1`, `y0 <= y <
/// y1`, row 0 at the top. Sampling depends only on (seed, pixel, sample
/// index), so a crop's pixels are bit for bit the whole render's, and
/// crops that tile the image merge into exactly the whole render
/// ([`crate::output::merge`]).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Crop {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Crop {
    /// Parses `X0,Y0,X1,Y1`; the window must not be empty.
    pub fn parse(s: &str) -> Result<Crop, String> {
        let v: Vec<&str> = s.split(',').map(str::trim).collect();
        let [x0, y0, x1, y1] = v[..] else {
            return Err(format!("expected X0,Y0,X1,Y1 (pixels, half-open), got `{s}`"));
        };
        let n = |t: &str| t.parse::<u32>().map_err(|_| format!("`{t}` is not a pixel coordinate in `{s}`"));
        let c = Crop { x0: n(x0)?, y0: n(y0)?, x1: n(x1)?, y1: n(y1)? };
        if c.x1 <= c.x0 || c.y1 <= c.y0 {
            return Err(format!("the crop `{s}` is empty (need X0 < X1 and Y0 < Y1)"));
        }
        Ok(c)
    }

    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }

    /// Whether the window lies inside a `width` x `height` image.
    pub fn fits(&self, width: u32, height: u32) -> bool {
        self.x1 <= width && self.y1 <= height
    }
}

impl std::fmt::Display for Crop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crops_parse_and_reject_bad_windows() {
        assert_eq!(Crop::parse("0, 2,10,4"), Ok(Crop { x0: 0, y0: 2, x1: 10, y1: 4 }));
        assert!(Crop::parse("0,0,0,4").unwrap_err().contains("empty"));
        assert!(Crop::parse("5,0,2,4").unwrap_err().contains("empty"));
        assert!(Crop::parse("0,0,4").unwrap_err().contains("X0,Y0,X1,Y1"));
        assert!(Crop::parse("0,-1,4,4").unwrap_err().contains("`-1`"));
        let c = Crop::parse("2,3,7,9").unwrap();
        assert_eq!((c.width(), c.height(), c.to_string()), (5, 6, "2,3,7,9".to_string()));
        assert!(c.fits(7, 9) && !c.fits(6, 9) && !c.fits(7, 8));
    }
}
