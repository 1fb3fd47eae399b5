//! The skydome: radiance from every direction at infinity, either a
//! constant colour or a lat-long (equirectangular) texture, with a rotation
//! about +Y and an intensity multiplier.
//!
//! Units: sky radiance (W / (m^2 sr) in the scene's linear RGB);
//! `radiance * intensity * texel`.
//!
//! Lat-long convention: for a direction `w` in the sky's frame (world
//! rotated by `-rotation` degrees about +Y), `theta = acos(w.y)` (0 = up),
//! `phi = atan2(w.x, -w.z)` in `[0, 2 pi)` (0 = towards -Z, increasing
//! towards +X); column `= phi / (2 pi) * W`, row `= theta / pi * H` (row 0 at
//! the top = the zenith). Texels are piecewise constant (nearest lookup), so
//! the sampling pdf matches the radiance exactly.
//!
//! Importance sampling: a 2D piecewise-constant distribution over the texels
//! with weight `luminance(texel) * sin(theta_row_centre)`; the solid-angle
//! pdf is `pdf_uv / (2 pi^2 sin theta)`. A constant sky samples the sphere
//! uniformly.

// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;

use glam::Vec3;

use crate::math::{INV_4PI, PI, Rgb, luminance, sample_uniform_sphere};

/// A 1D piecewise-constant distribution on [0, 1) (pbrt-v4's
/// `PiecewiseConstant1D`).
#[derive(Clone, Debug)]
pub struct Distribution1D {
    func: Vec<f32>,
    cdf: Vec<f32>,
    integral: f32,
}

impl Distribution1D {
    /// `f` must be non-empty and non-negative. An all-zero `f` becomes
    /// uniform (and `integral` is 0).
    pub fn new(f: &[f32]) -> Distribution1D {
        let n = f.len();
        let mut cdf = vec![0.0f32; n + 1];
        // Accumulate in f64 so long rows keep their small entries.
        let mut acc = 0.0f64;
        for i in 0..n {
            acc += f[i].max(0.0) as f64 / n as f64;
            cdf[i + 1] = acc as f32;
        }
        let integral = acc as f32;
        if acc > 0.0 {
            for c in &mut cdf[1..] {
                *c = (*c as f64 / acc) as f32;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f32 / n as f32;
            }
        }
        cdf[n] = 1.0;
        Distribution1D { func: f.iter().map(|v| v.max(0.0)).collect(), cdf, integral }
    }

    pub fn integral(&self) -> f32 {
        self.integral
    }

    pub fn len(&self) -> usize {
        self.func.len()
    }

    pub fn is_empty(&self) -> bool {
        self.func.is_empty()
    }

    /// `(x in [0,1), pdf(x), cell index)`.
    pub fn sample(&self, u: f32) -> (f32, f32, usize) {
        // Largest i with cdf[i] <= u.
        let i = self.cdf.partition_point(|&c| c <= u).saturating_sub(1).min(self.func.len() - 1);
        let width = self.cdf[i + 1] - self.cdf[i];
        let du = if width > 0.0 { (u - self.cdf[i]) / width } else { 0.0 };
        let x = ((i as f32 + du.clamp(0.0, 1.0)) / self.func.len() as f32).min(1.0 - f32::EPSILON / 2.0);
        (x, self.pdf_cell(i), i)
    }

    pub fn pdf_cell(&self, i: usize) -> f32 {
        if self.integral > 0.0 { self.func[i] / self.integral } else { 1.0 }
    }
}

/// A 2D piecewise-constant distribution over `[0,1)^2` (rows = v).
#[derive(Clone, Debug)]
pub struct Distribution2D {
    rows: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// `f` is row-major, `w * h` entries.
    pub fn new(f: &[f32], w: usize, h: usize) -> Distribution2D {
        let rows: Vec<Distribution1D> = (0..h).map(|r| Distribution1D::new(&f[r * w..(r + 1) * w])).collect();
        let marginal = Distribution1D::new(&rows.iter().map(|r| r.integral()).collect::<Vec<_>>());
        Distribution2D { rows, marginal }
    }

    /// `((u, v), pdf_uv)`.
    pub fn sample(&self, u: [f32; 2]) -> ([f32; 2], f32) {
        let (v, pv, r) = self.marginal.sample(u[1]);
        let (x, pu, _) = self.rows[r].sample(u[0]);
        ([x, v], pv * pu)
    }

    pub fn pdf(&self, uv: [f32; 2]) -> f32 {
        let h = self.rows.len();
        let w = self.rows[0].len();
        let r = ((uv[1] * h as f32) as usize).min(h - 1);
        let c = ((uv[0] * w as f32) as usize).min(w - 1);
        if self.marginal.integral() > 0.0 { self.rows[r].func[c] / self.marginal.integral() } else { 1.0 }
    }
}

#[derive(Clone, Debug)]
pub struct SkyTexture {
    pub width: usize,
    pub height: usize,
    /// Row-major linear RGB, negative values clamped to 0 on load.
    pub texels: Vec<Rgb>,
    dist: Distribution2D,
}

impl SkyTexture {
    pub fn new(width: usize, height: usize, texels: Vec<Rgb>) -> SkyTexture {
        let mut f = vec![0.0f32; width * height];
        for r in 0..height {
            let sin_t = (PI * (r as f32 + 0.5) / height as f32).sin();
            for c in 0..width {
                f[r * width + c] = luminance(texels[r * width + c]) * sin_t;
            }
        }
        SkyTexture { width, height, dist: Distribution2D::new(&f, width, height), texels }
    }

    /// Loads the first RGB(A) layer of an EXR file.
    pub fn load_exr(path: &Path) -> Result<SkyTexture, String> {
        use exr::prelude::*;
        let img = read_first_rgba_layer_from_file(
            path,
            |res, _| (res.width(), res.height(), vec![Rgb::ZERO; res.width() * res.height()]),
            |px: &mut (usize, usize, Vec<Rgb>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                let w = px.0;
                px.2[pos.y() * w + pos.x()] = Rgb::new(r, g, b);
            },
        )
        .map_err(|e| format!("{}: cannot read sky texture: {e}", path.display()))?;
        let (w, h, mut texels) = img.layer_data.channel_data.pixels;
        if w == 0 || h == 0 {
            return Err(format!("{}: sky texture is empty", path.display()));
        }
        for t in &mut texels {
            *t = if t.is_finite() { t.max(Rgb::ZERO) } else { Rgb::ZERO };
        }
        Ok(SkyTexture::new(w, h, texels))
    }
}

#[derive(Clone, Debug)]
pub struct Sky {
    pub radiance: Rgb,
    pub intensity: f32,
    /// Rotation about +Y, radians.
    pub rotation: f32,
    pub texture: Option<SkyTexture>,
}

impl Sky {
    pub fn constant(radiance: Rgb) -> Sky {
        Sky { radiance, intensity: 1.0, rotation: 0.0, texture: None }
    }

    fn to_local(&self, w: Vec3) -> Vec3 {
        let (s, c) = (-self.rotation).sin_cos();
        Vec3::new(c * w.x + s * w.z, w.y, -s * w.x + c * w.z)
    }

    fn to_world(&self, w: Vec3) -> Vec3 {
        let (s, c) = self.rotation.sin_cos();
        Vec3::new(c * w.x + s * w.z, w.y, -s * w.x + c * w.z)
    }

    /// `(u, v, sin theta)` of a local direction.
    fn uv(w: Vec3) -> ([f32; 2], f32) {
        let theta = w.y.clamp(-1.0, 1.0).acos();
        let mut phi = w.x.atan2(-w.z);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        (
            [(phi / (2.0 * PI)).min(1.0 - f32::EPSILON / 2.0), (theta / PI).min(1.0 - f32::EPSILON / 2.0)],
            theta.sin(),
        )
    }

    fn dir(uv: [f32; 2]) -> (Vec3, f32) {
        let phi = uv[0] * 2.0 * PI;
        let theta = uv[1] * PI;
        let (st, ct) = theta.sin_cos();
        (Vec3::new(st * phi.sin(), ct, -st * phi.cos()), st)
    }

    /// Radiance arriving from world direction `w` (unit).
    pub fn le(&self, w: Vec3) -> Rgb {
        let base = self.radiance * self.intensity;
        match &self.texture {
            None => base,
            Some(t) => {
                let (uv, _) = Sky::uv(self.to_local(w));
                let c = ((uv[0] * t.width as f32) as usize).min(t.width - 1);
                let r = ((uv[1] * t.height as f32) as usize).min(t.height - 1);
                base * t.texels[r * t.width + c]
            }
        }
    }

    /// The radiance averaged over the sphere of directions (texels
    /// weighted by their solid angle, `sin theta` per lat-long row).
    pub fn mean_radiance(&self) -> Rgb {
        let base = self.radiance * self.intensity;
        let Some(t) = &self.texture else { return base };
        let (mut sum, mut wsum) = (Rgb::ZERO, 0.0f32);
        for r in 0..t.height {
            let w = (PI * (r as f32 + 0.5) / t.height as f32).sin();
            for c in 0..t.width {
                sum += t.texels[r * t.width + c] * w;
            }
            wsum += w * t.width as f32;
        }
        if wsum > 0.0 { base * sum / wsum } else { Rgb::ZERO }
    }

    /// Samples a direction: `(w, solid-angle pdf)`.
    pub fn sample(&self, u: [f32; 2]) -> Option<(Vec3, f32)> {
        match &self.texture {
            None => Some((sample_uniform_sphere(u), INV_4PI)),
            Some(t) => {
                let (uv, pdf_uv) = t.dist.sample(u);
                let (w, st) = Sky::dir(uv);
                if !(pdf_uv > 0.0) || !(st > 0.0) {
                    return None;
                }
                Some((self.to_world(w), pdf_uv / (2.0 * PI * PI * st)))
            }
        }
    }

    /// Solid-angle pdf of [`Self::sample`] for world direction `w`.
    pub fn pdf(&self, w: Vec3) -> f32 {
        match &self.texture {
            None => INV_4PI,
            Some(t) => {
                let (uv, st) = Sky::uv(self.to_local(w));
                if !(st > 0.0) {
                    return 0.0;
                }
                t.dist.pdf(uv) / (2.0 * PI * PI * st)
            }
        }
    }
}
