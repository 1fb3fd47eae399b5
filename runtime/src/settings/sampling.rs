//! Adaptive sampling and time-limit settings; what they do is
//! [`crate::film::adaptive`]'s docs.

/// Adaptive sampling and time-limit settings (`[render]` keys of the same
/// names).
#[derive(Clone, Debug, PartialEq)]
pub struct Sampling {
    /// Stop a pixel at this relative error of its mean (e.g. 0.01 = 1%).
    pub target_error: Option<f32>,
    /// Samples every pixel takes before the first decision.
    pub min_spp: u32,
    /// Cap on a pixel's samples; `None`: `spp` when adaptive, the
    /// sampler's maximum under a time limit.
    pub max_spp: Option<u32>,
    /// Seconds of rendering (progressive passes).
    pub time_limit: Option<f32>,
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling { target_error: None, min_spp: 16, max_spp: None, time_limit: None }
    }
}
