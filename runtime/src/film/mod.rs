//! The film stage: what the integrator's path samples become. This
//! module holds the pixels; [`adaptive`] the per-pixel stopping rule.
//!
//! The film: per-pixel sums of path samples with a box filter (a pixel's
//! value is the mean of the samples drawn uniformly over its square), and
//! the per-pixel error estimates the adaptive and time-limited renders use.
//!
//! Sums are f64 so that 2^16 samples per pixel keep full f32 precision in
//! the mean. Samples with a NaN or infinite component are not added; the
//! caller counts them. A pixel with no accepted sample reads as 0 (its
//! `sample_count` AOV says 0).
//!
//! Every pixel is written by exactly one tile, and samples within a pixel
//! are added in sample-index order, so the film is independent of the
//! thread count.
//!
//! # Error estimates
//!
//! Besides the sums, each pixel keeps the sums of squares of the beauty
//! R, G, B and of its luminance Y (Rec.709). With `n` samples of sample
//! variance `s^2` (the unbiased estimator, `n - 1` in the denominator) the
//! standard error of the pixel's mean is `sqrt(s^2 / n)`: the `error.R/G/B`
//! AOV. This is the Monte Carlo standard error; the sampler is a scrambled
//! Sobol sequence, whose true error is usually somewhat lower for
//! smooth integrands, so the estimate leans conservative (the tests measure
//! it against the spread across seeds).
//!
//! The **relative error** of a pixel is `sqrt(var(mean Y) / (Y^2 +
//! eps^2))`: the error relative to the pixel's brightness, measured in
//! absolute terms for pixels darker than `eps` (so black pixels do not
//! demand infinite samples). The image's **relative RMSE** is `sqrt(mean
//! over pixels of var(mean Y) / (Y^2 + eps^2))`, over pixels with at least
//! two samples (a single sample has no variance estimate).
//!
//! For the image's relative RMSE, `eps` is [`RELATIVE_FLOOR`] times the
//! image's mean luminance (over pixels with a sample): "dark" means dark
//! *for this image*. An absolute floor would make the number meaningless
//! away from radiance ~1: a scene at 1e-6 everywhere would report its
//! noise divided by 1e3 (every pixel under the floor), a scene at 1e6
//! would be unaffected. With the relative floor, scaling every sample by
//! any factor leaves the relative RMSE unchanged. An image whose mean is
//! 0 has no variance either and reports 0.
//!
//! The per-pixel [`Pixel::relative_error2`] (the error AOV) uses the
//! absolute [`LUMINANCE_FLOOR`]. Adaptive decisions use the same relative
//! floor as the image, taken from the decision streams' mean luminance
//! rather than the image's, so they never read the image samples (see
//! [`crate::film::adaptive::decision_floor`]).
//!
//! While a round renders, the progress estimate is summed tile by tile
//! ([`ErrorSum::add_tile`]) with the floor of the running mean of the
//! tiles so far; once the round is in the film, [`Film::relative_rmse`] is
//! exact. The two agree when the tiles' brightness is similar.
//!
//! # Light groups and depth
//!
//! Light groups ([`crate::build::groups`]) add three sums per group to
//! each pixel (only when the scene names a group), and `[output] depth`
//! the nearest `depth` and `volume_depth` of the pixel's samples and the
//! sum of their `opacity` ([`crate::transport::depth`]); a minimum is
//! independent of the order samples arrive in, like the sums.

pub mod adaptive;

use crate::transport::PathSample;

/// Channel layout of [`Film::channels`], in EXR order of presentation.
pub const AOV_NAMES: [&str; 4] = ["surfaces", "volume_direct", "volume_indirect", "emission"];

/// The absolute `eps` of a pixel's own relative error (adaptive
/// decisions): radiance below this luminance counts as this bright.
/// Scenes are usually exposed for radiance around 1, where 1e-3 is below
/// an 8-bit display step.
pub const LUMINANCE_FLOOR: f64 = 1e-3;

/// The image's `eps` as a fraction of its mean luminance (module docs):
/// the same 1e-3 as [`LUMINANCE_FLOOR`] for an image of mean 1.
pub const RELATIVE_FLOOR: f64 = 1e-3;

const N: usize = 16;

/// The EXR layer of light group `name` is `light_<name>`.
pub const LIGHT_GROUP_PREFIX: &str = "light_";

/// Rec.709 luminance weights (as [`crate::math::luminance`]), in f64.
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

#[derive(Clone, Debug)]
pub struct Pixel {
    /// beauty rgb, alpha, then the four AOVs' rgb in [`AOV_NAMES`] order.
    sums: [f64; N],
    /// Sums of squares of the beauty R, G, B and luminance Y.
    squares: [f64; 4],
    pub count: u32,
    /// Sums of the light groups' R, G, B (three per group of the film's
    /// [`Film::light_groups`]; empty without groups).
    groups: Vec<f64>,
    /// The nearest `depth` and `volume_depth` of the samples (infinite
    /// without one), and the sum of their `opacity`
    /// ([`crate::transport::depth`]).
    depth: f32,
    volume_depth: f32,
    opacity: f64,
}

impl Default for Pixel {
    fn default() -> Pixel {
        Pixel {
            sums: [0.0; N],
            squares: [0.0; 4],
            count: 0,
            groups: Vec::new(),
            depth: f32::INFINITY,
            volume_depth: f32::INFINITY,
            opacity: 0.0,
        }
    }
}

impl Pixel {
    pub fn add(&mut self, s: &PathSample) {
        let v = [
            s.l.x,
            s.l.y,
            s.l.z,
            s.alpha,
            s.surfaces.x,
            s.surfaces.y,
            s.surfaces.z,
            s.volume_direct.x,
            s.volume_direct.y,
            s.volume_direct.z,
            s.volume_indirect.x,
            s.volume_indirect.y,
            s.volume_indirect.z,
            s.emission.x,
            s.emission.y,
            s.emission.z,
        ];
        for (a, b) in self.sums.iter_mut().zip(v) {
            *a += b as f64;
        }
        for (a, g) in self.groups.chunks_exact_mut(3).zip(&s.groups) {
            a[0] += g.x as f64;
            a[1] += g.y as f64;
            a[2] += g.z as f64;
        }
        self.depth = self.depth.min(s.depth);
        self.volume_depth = self.volume_depth.min(s.volume_depth);
        self.opacity += s.opacity as f64;
        let (r, g, b) = (s.l.x as f64, s.l.y as f64, s.l.z as f64);
        let y = LUMA[0] * r + LUMA[1] * g + LUMA[2] * b;
        for (q, v) in self.squares.iter_mut().zip([r, g, b, y]) {
            *q += v * v;
        }
        self.count += 1;
    }

    fn mean(&self, i: usize) -> f32 {
        if self.count == 0 { 0.0 } else { (self.sums[i] / self.count as f64) as f32 }
    }

    /// Mean of light group `g`'s channel `c` (0..3 = R, G, B).
    pub fn group_mean(&self, g: usize, c: usize) -> f32 {
        if self.count == 0 { 0.0 } else { (self.groups[3 * g + c] / self.count as f64) as f32 }
    }

    /// Mean beauty luminance.
    pub fn luminance(&self) -> f64 {
        if self.count == 0 { 0.0 } else { self.luminance_sum() / self.count as f64 }
    }

    /// Sum of the samples' luminance, in f64 (luminance is linear).
    fn luminance_sum(&self) -> f64 {
        LUMA[0] * self.sums[0] + LUMA[1] * self.sums[1] + LUMA[2] * self.sums[2]
    }

    /// Estimated variance of the mean of beauty channel `c` (0..3 = R, G,
    /// B; 3 = luminance); `None` with fewer than two samples.
    pub fn variance_of_mean(&self, c: usize) -> Option<f64> {
        if self.count < 2 {
            return None;
        }
        let n = self.count as f64;
        let sum = if c == 3 { self.luminance_sum() } else { self.sums[c] };
        let mean = sum / n;
        // Clamped: rounding can make a zero variance slightly negative.
        let s2 = ((self.squares[c] - n * mean * mean) / (n - 1.0)).max(0.0);
        Some(s2 / n)
    }

    /// Standard error of the mean of beauty R, G, B (0 with fewer than two
    /// samples: unknown, and the AOV cannot hold "unknown").
    pub fn stderr_rgb(&self) -> [f32; 3] {
        [0, 1, 2].map(|c| self.variance_of_mean(c).map_or(0.0, |v| v.sqrt() as f32))
    }

    /// Squared relative error of the mean with the absolute
    /// [`LUMINANCE_FLOOR`] (see the module docs).
    pub fn relative_error2(&self) -> Option<f64> {
        self.relative_error2_floor(LUMINANCE_FLOOR)
    }

    /// Squared relative error of the mean with floor `eps`; 0 when the
    /// variance is 0 (whatever `eps`, so a black pixel with `eps` 0 is 0,
    /// not NaN).
    pub fn relative_error2_floor(&self, eps: f64) -> Option<f64> {
        let v = self.variance_of_mean(3)?;
        if v == 0.0 {
            return Some(0.0);
        }
        let y = self.luminance();
        Some(v / (y * y + eps * eps))
    }
}

/// The image floor `eps` for pixels of mean luminance `mean`.
pub fn image_floor(mean: f64) -> f64 {
    RELATIVE_FLOOR * mean.max(0.0)
}

/// The relative RMSE as it accumulates tile by tile during a round (the
/// progress estimate; module docs): the sum of squared relative errors
/// over pixels that have one, how many they are, and the luminance of the
/// pixels seen so far, whose mean sets the floor.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct ErrorSum {
    pub sum: f64,
    pub pixels: u64,
    pub luminance_sum: f64,
    pub lit_pixels: u64,
}

impl ErrorSum {
    /// Adds a finished tile's pixels, each with the floor of the running
    /// mean luminance including this tile.
    pub fn add_tile(&mut self, px: &[Pixel]) {
        for p in px.iter().filter(|p| p.count > 0) {
            self.luminance_sum += p.luminance();
            self.lit_pixels += 1;
        }
        let eps = image_floor(self.luminance_sum / self.lit_pixels.max(1) as f64);
        for p in px {
            if let Some(r) = p.relative_error2_floor(eps) {
                self.sum += r;
                self.pixels += 1;
            }
        }
    }

    /// The relative RMSE, if any pixel has an estimate.
    pub fn rmse(&self) -> Option<f64> {
        (self.pixels > 0).then(|| (self.sum / self.pixels as f64).sqrt())
    }
}

/// A window of `width` x `height` pixels at `origin` of a `display`-sized
/// image (the whole image unless the render was cropped). Pixel
/// coordinates of the methods below are the window's own.
#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    /// The window's top-left pixel in the image.
    pub origin: [u32; 2],
    /// The whole image's size.
    pub display: [u32; 2],
    /// The scene's [`crate::build::render_id`]: which image this is a
    /// window of (0 when not made by a render).
    pub render_id: u64,
    /// The light groups' names ([`crate::build::groups`]), each an EXR
    /// layer `light_<name>`; empty when the scene names none.
    pub light_groups: Vec<String>,
    /// Write the `depth`, `volume_depth` and `opacity` channels.
    pub depth_aovs: bool,
    pixels: Vec<Pixel>,
}

impl Film {
    /// A film of the whole `width` x `height` image.
    pub fn new(width: u32, height: u32) -> Film {
        Film::window([width, height], [0, 0], width, height)
    }

    /// A film of the `width` x `height` window at `origin` of a
    /// `display`-sized image.
    pub fn window(display: [u32; 2], origin: [u32; 2], width: u32, height: u32) -> Film {
        Film {
            width,
            height,
            origin,
            display,
            render_id: 0,
            light_groups: Vec::new(),
            depth_aovs: false,
            pixels: vec![Pixel::default(); width as usize * height as usize],
        }
    }

    /// This film with per-pixel sums for the light groups `names` (none
    /// when empty), every pixel cleared.
    pub fn with_light_groups(mut self, names: &[String]) -> Film {
        let px = Pixel { groups: vec![0.0; 3 * names.len()], ..Pixel::default() };
        self.pixels = vec![px; self.pixels.len()];
        self.light_groups = names.to_vec();
        self
    }

    pub fn pixel(&self, x: u32, y: u32) -> &Pixel {
        &self.pixels[y as usize * self.width as usize + x as usize]
    }

    pub fn pixel_mut(&mut self, x: u32, y: u32) -> &mut Pixel {
        &mut self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// All pixels, row-major.
    pub fn pixels(&self) -> &[Pixel] {
        &self.pixels
    }

    /// Copies a tile's pixels (row-major, `w x h`) in at (`x0`, `y0`).
    pub fn put_tile(&mut self, x0: u32, y0: u32, w: u32, h: u32, px: &[Pixel]) {
        for y in 0..h {
            for x in 0..w {
                *self.pixel_mut(x0 + x, y0 + y) = px[(y * w + x) as usize].clone();
            }
        }
    }

    /// Copies a tile's pixels out (row-major, `w x h`) from (`x0`, `y0`).
    pub fn get_tile(&self, x0: u32, y0: u32, w: u32, h: u32) -> Vec<Pixel> {
        let mut out = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                out.push(self.pixel(x0 + x, y0 + y).clone());
            }
        }
        out
    }

    /// Beauty RGB mean of a pixel.
    pub fn rgb(&self, x: u32, y: u32) -> [f32; 3] {
        let p = self.pixel(x, y);
        [p.mean(0), p.mean(1), p.mean(2)]
    }

    /// Every pixel's beauty RGB mean, row by row (row 0 at the top).
    pub fn beauty_rgb(&self) -> Vec<[f32; 3]> {
        (0..self.height).flat_map(|y| (0..self.width).map(move |x| self.rgb(x, y))).collect()
    }

    /// Standard error of a pixel's beauty RGB mean (the `error` AOV).
    pub fn error_rgb(&self, x: u32, y: u32) -> [f32; 3] {
        self.pixel(x, y).stderr_rgb()
    }

    /// The image's estimated relative RMSE, with the floor relative to the
    /// image's mean luminance (module docs); `None` when no pixel has two
    /// samples.
    pub fn relative_rmse(&self) -> Option<f64> {
        let mut e = ErrorSum::default();
        e.add_tile(&self.pixels);
        e.rmse()
    }

    /// All output channels, named as in the EXR: `R G B A`, then
    /// `<aov>.R/G/B` for each of [`AOV_NAMES`], then `error.R/G/B` (the
    /// standard error of the beauty mean), then `sample_count`, then
    /// `depth`, `volume_depth` and `opacity` when [`Self::depth_aovs`], then
    /// `light_<group>.R/G/B` for each light group (none when the scene
    /// names none); row-major, row 0 at the top.
    pub fn channels(&self) -> Vec<(String, Vec<f32>)> {
        let mut out = Vec::new();
        let col = |i: usize| self.pixels.iter().map(|p| p.mean(i)).collect::<Vec<f32>>();
        for (i, n) in ["R", "G", "B"].iter().enumerate() {
            out.push((n.to_string(), col(i)));
        }
        // A coverage: the path estimator's per-sample alpha is unbiased
        // but leaves [0, 1] under chromatic extinction (its null-collision
        // weights are per channel), so a pixel's mean can too, at few
        // samples; clamped here, not per sample, so the mean stays
        // unbiased wherever it lies inside.
        out.push(("A".to_string(), self.pixels.iter().map(|p| p.mean(3).clamp(0.0, 1.0)).collect()));
        for (k, aov) in AOV_NAMES.iter().enumerate() {
            for (c, n) in ["R", "G", "B"].iter().enumerate() {
                out.push((format!("{aov}.{n}"), col(4 + 3 * k + c)));
            }
        }
        let err: Vec<[f32; 3]> = self.pixels.iter().map(Pixel::stderr_rgb).collect();
        for (c, n) in ["R", "G", "B"].iter().enumerate() {
            out.push((format!("error.{n}"), err.iter().map(|e| e[c]).collect()));
        }
        out.push(("sample_count".to_string(), self.pixels.iter().map(|p| p.count as f32).collect()));
        if self.depth_aovs {
            out.push(("depth".to_string(), self.pixels.iter().map(|p| p.depth).collect()));
            out.push(("volume_depth".to_string(), self.pixels.iter().map(|p| p.volume_depth).collect()));
            let opacity = |p: &Pixel| if p.count == 0 { 0.0 } else { (p.opacity / p.count as f64) as f32 };
            out.push(("opacity".to_string(), self.pixels.iter().map(opacity).collect()));
        }
        for (g, name) in self.light_groups.iter().enumerate() {
            for (c, n) in ["R", "G", "B"].iter().enumerate() {
                out.push((
                    format!("{LIGHT_GROUP_PREFIX}{name}.{n}"),
                    self.pixels.iter().map(|p| p.group_mean(g, c)).collect(),
                ));
            }
        }
        out
    }

    /// Mean over all pixels of each beauty channel (for summaries and
    /// tests).
    pub fn mean_rgb(&self) -> [f64; 3] {
        let mut m = [0.0f64; 3];
        for p in &self.pixels {
            for (c, mc) in m.iter_mut().enumerate() {
                *mc += p.mean(c) as f64;
            }
        }
        m.map(|v| v / self.pixels.len().max(1) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rgb;

    fn sample(l: Rgb) -> PathSample {
        PathSample { l, ..PathSample::default() }
    }

    #[test]
    fn variance_of_the_mean_is_the_textbook_estimator() {
        let mut p = Pixel::default();
        assert_eq!(p.variance_of_mean(0), None);
        for v in [1.0f32, 2.0, 3.0, 6.0] {
            p.add(&sample(Rgb::new(v, 2.0 * v, 0.5)));
        }
        // mean 3, sample variance ((4 + 1 + 0 + 9) / 3) = 14/3; of the mean: 14/12.
        assert!((p.variance_of_mean(0).unwrap() - 14.0 / 12.0).abs() < 1e-12);
        assert!((p.variance_of_mean(1).unwrap() - 4.0 * 14.0 / 12.0).abs() < 1e-12);
        assert_eq!(p.variance_of_mean(2), Some(0.0));
        let e = p.stderr_rgb();
        assert!((e[0] as f64 - (14.0f64 / 12.0).sqrt()).abs() < 1e-6);
        // Luminance is linear: var(Y) = var(0.2126 R + 0.7152 G) with G = 2R.
        let k = 0.2126 + 2.0 * 0.7152;
        assert!((p.variance_of_mean(3).unwrap() - k * k * 14.0 / 12.0).abs() < 1e-4);
    }

    #[test]
    fn relative_error_uses_the_floor_for_black_pixels() {
        let mut p = Pixel::default();
        p.add(&sample(Rgb::ZERO));
        p.add(&sample(Rgb::ZERO));
        assert_eq!(p.relative_error2(), Some(0.0));
        let mut q = Pixel::default();
        q.add(&sample(Rgb::splat(0.0)));
        q.add(&sample(Rgb::splat(2e-3)));
        // mean 1e-3, var of mean = (2 * 1e-6) / 2 = 1e-6, over (1e-6 + 1e-6).
        assert!((q.relative_error2().unwrap() - 0.5).abs() < 1e-3, "{:?}", q.relative_error2());
    }

    #[test]
    fn error_channels_are_in_the_exr_layout() {
        let mut f = Film::new(2, 1);
        f.pixel_mut(0, 0).add(&sample(Rgb::splat(1.0)));
        f.pixel_mut(0, 0).add(&sample(Rgb::splat(3.0)));
        let ch = f.channels();
        let names: Vec<&str> = ch.iter().map(|c| c.0.as_str()).collect();
        assert_eq!(&names[16..], &["error.R", "error.G", "error.B", "sample_count"]);
        assert!((ch[16].1[0] - 1.0).abs() < 1e-6);
        assert_eq!(ch[16].1[1], 0.0);
        assert!((f.relative_rmse().unwrap() - 0.5).abs() < 1e-3);
    }

    /// A 4x4 film whose pixel i gets the samples k (1 + i/8) (1 -+ 0.3):
    /// mean k (1 + i/8), standard error of the mean 0.3 k (1 + i/8), so
    /// every pixel's relative error is 0.3.
    fn noisy_film(k: f32) -> Film {
        let mut f = Film::new(4, 4);
        for i in 0..16u32 {
            let m = k * (1.0 + i as f32 / 8.0);
            let p = f.pixel_mut(i % 4, i / 4);
            p.add(&sample(Rgb::splat(m * 0.7)));
            p.add(&sample(Rgb::splat(m * 1.3)));
        }
        f
    }

    #[test]
    fn relative_rmse_is_invariant_to_the_image_brightness() {
        let base = noisy_film(1.0).relative_rmse().unwrap();
        // Each pixel: 0.3^2 / (1 + (1e-3 mean / pixel)^2), mean 1.9375.
        assert!((base - 0.3).abs() < 1e-5, "{base}");
        for k in [1e-9f32, 1e-6, 1e-3, 1e3, 1e6, 1e9] {
            let e = noisy_film(k).relative_rmse().unwrap();
            // f32 rounding of the scaled samples only.
            assert!((e - base).abs() <= 1e-5 * base, "scale {k:e}: {e} vs {base}");
        }
        // The absolute floor would have called the 1e-6 image noiseless:
        // its per-pixel errors are 3e-4 of the 1e-3 floor.
        let f = noisy_film(1e-6);
        let abs: f64 = f.pixels().iter().map(|p| p.relative_error2().unwrap()).sum::<f64>() / 16.0;
        assert!(abs.sqrt() < 1e-3, "{}", abs.sqrt());
    }

    #[test]
    fn dark_pixels_of_a_bright_image_are_floored_and_a_black_image_is_zero() {
        // 15 pixels of exactly 1 (no variance) and one of samples {0, 2e-4}
        // (mean 1e-4, variance of the mean 1e-8): that pixel's error is
        // measured against eps = 1e-3 * the image mean.
        let mut f = Film::new(4, 4);
        for i in 0..16u32 {
            let p = f.pixel_mut(i % 4, i / 4);
            let (a, b) = if i == 5 { (0.0, 2e-4) } else { (1.0, 1.0) };
            p.add(&sample(Rgb::splat(a)));
            p.add(&sample(Rgb::splat(b)));
        }
        let mean = (15.0 + 1e-4) / 16.0;
        let eps = RELATIVE_FLOOR * mean;
        // Luminance of a grey is the grey (the weights sum to 1).
        let want = (1e-8 / (1e-8 + eps * eps) / 16.0f64).sqrt();
        let e = f.relative_rmse().unwrap();
        assert!((e - want).abs() < 1e-3 * want, "{e} vs {want}");
        // Unfloored, the dark pixel alone would give sqrt(1 / 16).
        assert!(e < 0.05, "{e}");

        let mut black = Film::new(2, 2);
        for i in 0..4 {
            for _ in 0..3 {
                black.pixel_mut(i % 2, i / 2).add(&sample(Rgb::ZERO));
            }
        }
        assert_eq!(black.relative_rmse(), Some(0.0));
    }

    #[test]
    fn progress_sum_by_tiles_matches_the_film_for_even_tiles() {
        let f = noisy_film(1e-6);
        let mut e = ErrorSum::default();
        for y0 in [0, 2] {
            e.add_tile(&f.get_tile(0, y0, 4, 2));
        }
        let (a, b) = (e.rmse().unwrap(), f.relative_rmse().unwrap());
        assert!((a - b).abs() < 1e-5 * b, "{a} vs {b}");
    }
}
