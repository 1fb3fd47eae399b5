//! The film: per-pixel sums of path samples with a box filter (a pixel's
//! value is the mean of the samples drawn uniformly over its square).
//!
//! Sums are f64 so that 2^16 samples per pixel keep full f32 precision in
//! the mean. Samples with a NaN or infinite component are not added; the
//! caller counts them. A pixel with no accepted sample reads as 0 (its
//! `sample_count` AOV says 0).
//!
//! Every pixel is written by exactly one tile, and samples within a pixel
//! are added in sample-index order, so the film is independent of the
//! thread count.

use crate::integrator::PathSample;

/// Channel layout of [`Film::channels`], in EXR order of presentation.
pub const AOV_NAMES: [&str; 4] = ["surfaces", "volume_direct", "volume_indirect", "emission"];

const N: usize = 16;

#[derive(Copy, Clone, Debug, Default)]
pub struct Pixel {
    /// beauty rgb, alpha, then the four AOVs' rgb in [`AOV_NAMES`] order.
    sums: [f64; N],
    pub count: u32,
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
        self.count += 1;
    }

    fn mean(&self, i: usize) -> f32 {
        if self.count == 0 { 0.0 } else { (self.sums[i] / self.count as f64) as f32 }
    }
}

#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pixels: Vec<Pixel>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        Film { width, height, pixels: vec![Pixel::default(); width as usize * height as usize] }
    }

    pub fn pixel_mut(&mut self, x: u32, y: u32) -> &mut Pixel {
        &mut self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Copies a tile's pixels (row-major, `w x h`) in at (`x0`, `y0`).
    pub fn put_tile(&mut self, x0: u32, y0: u32, w: u32, h: u32, px: &[Pixel]) {
        for y in 0..h {
            for x in 0..w {
                *self.pixel_mut(x0 + x, y0 + y) = px[(y * w + x) as usize];
            }
        }
    }

    /// Beauty RGB mean of a pixel.
    pub fn rgb(&self, x: u32, y: u32) -> [f32; 3] {
        let p = &self.pixels[y as usize * self.width as usize + x as usize];
        [p.mean(0), p.mean(1), p.mean(2)]
    }

    /// All output channels, named as in the EXR: `R G B A`, then
    /// `<aov>.R/G/B` for each of [`AOV_NAMES`], then `sample_count`;
    /// row-major, row 0 at the top.
    pub fn channels(&self) -> Vec<(String, Vec<f32>)> {
        let mut out = Vec::new();
        let col = |i: usize| self.pixels.iter().map(|p| p.mean(i)).collect::<Vec<f32>>();
        for (i, n) in ["R", "G", "B", "A"].iter().enumerate() {
            out.push((n.to_string(), col(i)));
        }
        for (k, aov) in AOV_NAMES.iter().enumerate() {
            for (c, n) in ["R", "G", "B"].iter().enumerate() {
                out.push((format!("{aov}.{n}"), col(4 + 3 * k + c)));
            }
        }
        out.push(("sample_count".to_string(), self.pixels.iter().map(|p| p.count as f32).collect()));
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
