//! Adaptive sampling and time limits: the per-pixel stopping rule (the
//! settings are [`crate::settings::sampling::Sampling`]).
//! [`crate::render`] runs the rounds.
//!
//! # Adaptive sampling (`target_error`)
//!
//! Rounds: every pixel first takes `min_spp` samples; after each round a
//! pixel whose estimated relative error (as [`crate::film`] defines it) is
//! at most `target_error` stops, the others double their sample count
//! (capped at `max_spp`, which defaults to `spp`). Doubling keeps the
//! counts at powers of two when `min_spp` is one, where the Sobol sequence
//! is best stratified.
//!
//! **No bias from the stopping rule.** The rule never looks at the samples
//! that make the image. Each pixel draws a second, *decision* stream of
//! samples from the same integrand with an independent scramble (the
//! sampler seeded with `seed ^` [`DECISION_SALT`]); its mean and variance
//! estimate the pixel's error, and only they decide whether the pixel goes
//! on. The image stream is the one a uniform render uses (sample indices
//! `0..n` under the scene seed), so given the count `n` it chooses, the
//! pixel's value is the plain mean of `n` samples independent of that
//! choice, and its expectation is the pixel's integral: the stopping rule
//! adds no bias, whatever it decides. (Deciding from the image samples
//! themselves biases dark: a pixel that drew a firefly looks noisy, keeps
//! sampling and dilutes it, while an unlucky quiet neighbour stops early.)
//! The cost is the decision stream: [`decision_count`] samples for `n`
//! image samples, a quarter of them in the long run, counted in the render
//! summary and in every sample-count comparison the tests make.
//!
//! # Time limits (`time_limit`)
//!
//! Progressive whole passes over the image: pass sizes 1, 1, 2, 4, 8, then
//! 16 samples per pixel per pass (so the first passes reach powers of two),
//! up to `max_spp` (default 65536). A pass starts only if the time per
//! sample measured so far predicts it ends within the limit, and a pass
//! still running at the limit is discarded whole, so every pixel always has
//! the same count and the image is the one a uniform render with that
//! count gives, bit for bit. The first pass always completes, so a
//! time-limited render always writes a complete image. Combined with
//! `target_error`, the limit cuts the adaptive rounds the same way.

/// XORed into the scene seed for the decision stream: any constant gives
/// an independent scramble, because the sampler hashes its seed.
pub const DECISION_SALT: u64 = 0x6a09_e667_f3bc_c908;

/// Decision samples drawn alongside `n` image samples: a quarter, but at
/// least 8 (or `n` when smaller) so the first variance estimate is not
/// hopeless.
pub fn decision_count(n: u32) -> u32 {
    (n / 4).max(n.min(8))
}

/// The per-pass sample counts of a time-limited render (module docs).
pub fn pass_size(done: u32) -> u32 {
    done.clamp(1, 16)
}

/// Running luminance statistics of a pixel's decision stream.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Decision {
    /// Decision samples drawn (the next sample index), including
    /// non-finite ones, which are not added.
    pub taken: u32,
    /// Finite samples added.
    pub count: u32,
    pub sum: f64,
    pub sum2: f64,
    /// Set once the pixel has stopped.
    pub done: bool,
}

impl Decision {
    pub fn add(&mut self, y: f64) {
        self.count += 1;
        self.sum += y;
        self.sum2 += y * y;
    }

    /// Estimated relative error of a mean of `n` image samples: the
    /// decision stream's sample variance over `n`, relative to its mean
    /// luminance with the dark-pixel floor `eps` ([`decision_floor`]).
    /// `None` below two decision samples.
    pub fn relative_error(&self, n: u32, eps: f64) -> Option<f64> {
        if self.count < 2 || n == 0 {
            return None;
        }
        let c = self.count as f64;
        let mean = self.sum / c;
        let s2 = ((self.sum2 - c * mean * mean) / (c - 1.0)).max(0.0);
        Some((s2 / n as f64 / (mean * mean + eps * eps)).sqrt())
    }
}

/// The dark-pixel floor of the stopping rule: the film's
/// [`crate::film::RELATIVE_FLOOR`] times the mean luminance of every
/// pixel's decision stream, so "dark" means dark for this image at any
/// exposure (an absolute floor stopped every pixel of a scene at radiance
/// 1e-6 at once). It reads the decision streams only, never the image
/// samples, so the stopping rule stays free of bias (module docs).
pub fn decision_floor(decisions: &[Decision]) -> f64 {
    let (sum, n) = decisions
        .iter()
        .filter(|d| d.count > 0)
        .fold((0.0, 0u64), |(s, n), d| (s + d.sum / d.count as f64, n + 1));
    if n == 0 { 0.0 } else { crate::film::image_floor(sum / n as f64) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedules() {
        assert_eq!(decision_count(1), 1);
        assert_eq!(decision_count(16), 8);
        assert_eq!(decision_count(64), 16);
        let mut done = 0;
        let mut seen = Vec::new();
        for _ in 0..7 {
            done += pass_size(done);
            seen.push(done);
        }
        assert_eq!(seen, [1, 2, 4, 8, 16, 32, 48]);
    }

    #[test]
    fn relative_error_of_known_samples() {
        let mut d = Decision::default();
        assert_eq!(d.relative_error(4, 1e-3), None);
        for y in [1.0, 3.0] {
            d.add(y);
        }
        // mean 2, s^2 = 2; for 8 image samples: sqrt(2 / 8 / (4 + 1e-6)).
        let e = d.relative_error(8, 1e-3).unwrap();
        assert!((e - (2.0f64 / 8.0 / (4.0 + 1e-6)).sqrt()).abs() < 1e-12);
    }

    /// The floor scales with the decision streams' mean, so scaling every
    /// sample by any factor leaves every pixel's decision unchanged; with
    /// the old absolute floor a pixel at 1e-6 read as converged at once.
    #[test]
    fn stopping_rule_is_scale_free() {
        let samples = [[1.0, 3.0, 2.5, 1.5], [0.0, 0.0, 0.0, 0.002], [10.0, 11.0, 9.0, 10.5]];
        let errors = |scale: f64| -> Vec<f64> {
            let ds: Vec<Decision> = samples
                .iter()
                .map(|px| {
                    let mut d = Decision::default();
                    px.iter().for_each(|&y| d.add(y * scale));
                    d
                })
                .collect();
            let eps = decision_floor(&ds);
            ds.iter().map(|d| d.relative_error(16, eps).unwrap()).collect()
        };
        let one = errors(1.0);
        for scale in [1e-9, 1e-6, 1e3, 1e9] {
            for (a, b) in one.iter().zip(errors(scale)) {
                assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "scale {scale}: {a} vs {b}");
            }
        }
        // A 1e-6 pixel with a 25% spread is not converged at 10%.
        assert!(errors(1e-6)[0] > 0.1);
        assert_eq!(decision_floor(&[]), 0.0);
    }
}
