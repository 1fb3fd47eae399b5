//! The camera ray's depth and opacity AOVs (`[output] depth = true`), for
//! compositing volumes over plates.
//!
//! Per camera ray (each sample's own ray through its pixel):
//! - `depth`: the distance along the ray to the first surface; infinite
//!   where the ray meets none.
//! - `volume_depth`: the distance along the ray at which the camera ray's
//!   transmittance falls to 0.5 (the median of the depth at which the
//!   ray's light comes from, for a purely absorbing medium: half of what
//!   lies behind is hidden there). Surfaces are opaque, as in alpha: where
//!   the media's transmittance stays above 0.5 up to the first surface,
//!   it is that surface's `depth`; where it stays above 0.5 and the ray
//!   meets no surface, it is infinite, as `depth` is. A chromatic medium
//!   uses the mean of the channels' transmittances, as alpha does.
//! - `opacity`: one minus the media's transmittance from the camera to the
//!   first surface (to infinity without one): the volume's own coverage,
//!   what a volume laid over a plate needs. Where the ray meets no
//!   surface it estimates what alpha estimates (`1 - T`); alpha is 1 on a
//!   surface, the opacity of the media in front of it.
//!
//! A pixel holds the nearest `depth` and `volume_depth` of its samples
//! (the front of what the pixel sees; a minimum, so crops, merges and any
//! thread count give the same bits) and the mean `opacity`.
//!
//! **Estimator**: a deterministic march of the extinction against the
//! ray's majorant segments (midpoint rule, no random numbers, so the
//! path's samples are untouched): each step covers at most
//! [`MAX_STEP_DEPTH`] of its majorant's optical depth (at most
//! [`MAX_STEPS`] steps per ray), the optical depth `tau` is summed per
//! channel, and the 0.5 crossing is solved inside its step with the step's
//! extinction constant. It is exact for piecewise-constant extinction
//! along the ray (homogeneous media; tested against a slab's `z0 +
//! ln(2)/sigma_t` and `1 - exp(-sigma_t d)`); for smooth heterogeneous
//! media the midpoint rule's error in `tau` per step is at most `h^3/24`
//! times the largest second derivative of `sigma_t` along the ray, `h`
//! the step. It is not unbiased in `opacity` where the extinction varies
//! inside a step (ratio tracking would be, at the price of noise).

use super::path::{PathSample, Walker};
use crate::geometry::Ray;
use crate::math::{Rgb, average};
use crate::media::volume::ray::RayContext;
use crate::media::{merged_segments, sigma_t_dir};

/// The largest majorant optical depth of one step of the march.
pub const MAX_STEP_DEPTH: f32 = 1.0 / 16.0;

/// The most steps of one camera ray's march (a denser ray takes longer
/// steps).
pub const MAX_STEPS: f32 = 4096.0;

impl Walker<'_> {
    /// Fills `out`'s `depth`, `volume_depth` and `opacity` for camera ray
    /// `ray` (calling ray `ctx`): module docs. Draws no random numbers.
    pub(crate) fn camera_depth(&mut self, out: &mut PathSample, ray: &Ray, ctx: &RayContext) {
        let scene = self.scene;
        let t_end = scene.intersect(ray, 0.0, f32::INFINITY).map_or(f32::INFINITY, |h| h.t);
        out.depth = t_end;
        self.segs.clear();
        merged_segments(&scene.media, ray, 0.0, t_end, self.segs);
        let live = |s: &&crate::media::MajorantSegment| s.sigma_maj > 0.0 && (s.t1 - s.t0).is_finite();
        let total: f32 = self.segs.iter().filter(live).map(|s| s.sigma_maj * (s.t1 - s.t0)).sum();
        let per_step = (total / MAX_STEP_DEPTH).ceil().clamp(1.0, MAX_STEPS);
        let per_step = if total > 0.0 { total / per_step } else { 1.0 };
        let mut tau = Rgb::ZERO;
        let mut half = None;
        for seg in self.segs.iter().filter(live) {
            let len = seg.t1 - seg.t0;
            let n = ((seg.sigma_maj * len / per_step).ceil() as u32).clamp(1, MAX_STEPS as u32);
            let h = len / n as f32;
            for k in 0..n {
                let a = seg.t0 + k as f32 * h;
                let b = if k + 1 == n { seg.t1 } else { seg.t0 + (k + 1) as f32 * h };
                let sigma = sigma_t_dir(&scene.media, ray.at(0.5 * (a + b)), ray.d, ray.time, ctx);
                self.ctr.medium_evals += 1;
                let next = tau + sigma * (b - a);
                if half.is_none() && average((-next).exp()) <= 0.5 {
                    half = Some(half_point(a, b, tau, sigma));
                }
                tau = next;
            }
        }
        out.opacity = 1.0 - average((-tau).exp());
        out.volume_depth = half.unwrap_or(t_end);
    }
}

/// Where in the step `[a, b]` (optical depth `tau_a` at `a`, extinction
/// `sigma` constant inside) the mean transmittance falls to 0.5; it is
/// above at `a` and at most 0.5 at `b`.
fn half_point(a: f32, b: f32, tau_a: Rgb, sigma: Rgb) -> f32 {
    let tr = |t: f32| average((-(tau_a + sigma * (t - a))).exp());
    if sigma.x == sigma.y && sigma.y == sigma.z && tau_a.x == tau_a.y && tau_a.y == tau_a.z && sigma.x > 0.0 {
        // Grey: in closed form.
        return (a + (std::f32::consts::LN_2 - tau_a.x) / sigma.x).clamp(a, b);
    }
    let (mut lo, mut hi) = (a, b);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if tr(mid) > 0.5 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}
