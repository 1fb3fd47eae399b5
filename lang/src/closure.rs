//! Closure values and their algebra.
//!
//! A `closure color` value is a weighted sum of closure primitives. For
//! volumes the sum collapses to a fixed-size record of coefficients, because
//! every volume closure is linear in its weight: emission adds emitted
//! radiance, absorption adds sigma_a, and phase closures add scattering
//! lobes (sigma_s, g). [`ClosureValue`] is that record; it is both the
//! interpreter's closure value and the `#[repr(C)]` block the JIT writes, so
//! the two agree by construction. Its layout is part of the shader ABI.
//!
//! Invariants:
//! - `lobe_count <= MAX_LOBES`; lobes `lobe_count..` are all zero.
//! - Lobes have distinct `g`: adding a lobe whose `g` equals an existing
//!   lobe's (bit for bit) adds its sigma_s to that lobe.
//! - When more than [`MAX_LOBES`] distinct `g` occur, the extra lobe is merged
//!   into the last lobe: sigma_s adds, and `g` becomes the mean of both `g`
//!   weighted by the average of their sigma_s channels (keeping the total
//!   scattering exact and the mean cosine of the pair). Deterministic, and
//!   documented for TDs; real shaders use one or two lobes.

/// Number of phase lobes a closure value holds.
pub const MAX_LOBES: usize = 4;

/// One Henyey-Greenstein scattering lobe.
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Lobe {
    /// Scattering coefficient per channel (1/unit).
    pub sigma_s: [f32; 3],
    /// HG anisotropy in (-1, 1).
    pub g: f32,
}

/// The value of a `closure color` expression (see the module docs).
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct ClosureValue {
    /// Emitted radiance per unit length (volumes) or emitted radiance
    /// (surfaces).
    pub emission: [f32; 3],
    /// Absorption coefficient (1/unit).
    pub sigma_a: [f32; 3],
    /// Lambertian albedo of `diffuse()` (simple surfaces).
    pub diffuse: [f32; 3],
    pub lobe_count: u32,
    pub lobes: [Lobe; MAX_LOBES],
}

fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn mul3(a: [f32; 3], w: [f32; 3]) -> [f32; 3] {
    [a[0] * w[0], a[1] * w[1], a[2] * w[2]]
}

impl ClosureValue {
    /// The empty closure (`0`).
    pub const NULL: ClosureValue = ClosureValue {
        emission: [0.0; 3],
        sigma_a: [0.0; 3],
        diffuse: [0.0; 3],
        lobe_count: 0,
        lobes: [Lobe { sigma_s: [0.0; 3], g: 0.0 }; MAX_LOBES],
    };

    /// `emission()` with weight 1.
    pub fn emission() -> ClosureValue {
        ClosureValue { emission: [1.0; 3], ..ClosureValue::NULL }
    }

    /// `absorption()` with weight 1.
    pub fn absorption() -> ClosureValue {
        ClosureValue { sigma_a: [1.0; 3], ..ClosureValue::NULL }
    }

    /// `henyey_greenstein(g)` with weight 1 (`isotropic()` is g = 0).
    /// `g` is clamped to [-0.999, 0.999]; NaN becomes 0.
    pub fn henyey_greenstein(g: f32) -> ClosureValue {
        let g = if g.is_nan() { 0.0 } else { g.clamp(-0.999, 0.999) };
        let mut c = ClosureValue::NULL;
        c.add_lobe(Lobe { sigma_s: [1.0; 3], g });
        c
    }

    /// `anisotropic_vdf(albedo, extinction, g)`: sigma_s = albedo *
    /// extinction, sigma_a = extinction - sigma_s.
    pub fn anisotropic_vdf(albedo: [f32; 3], extinction: [f32; 3], g: f32) -> ClosureValue {
        let sigma_s = mul3(albedo, extinction);
        let mut c = ClosureValue::henyey_greenstein(g);
        c.lobes[0].sigma_s = sigma_s;
        c.sigma_a = [extinction[0] - sigma_s[0], extinction[1] - sigma_s[1], extinction[2] - sigma_s[2]];
        c
    }

    /// `diffuse(N)` with weight 1.
    pub fn diffuse() -> ClosureValue {
        ClosureValue { diffuse: [1.0; 3], ..ClosureValue::NULL }
    }

    /// `self * weight`.
    pub fn scaled(&self, weight: [f32; 3]) -> ClosureValue {
        let mut c = *self;
        c.emission = mul3(c.emission, weight);
        c.sigma_a = mul3(c.sigma_a, weight);
        c.diffuse = mul3(c.diffuse, weight);
        for l in &mut c.lobes[..c.lobe_count as usize] {
            l.sigma_s = mul3(l.sigma_s, weight);
        }
        c
    }

    /// `self + other`.
    pub fn added(&self, other: &ClosureValue) -> ClosureValue {
        let mut c = *self;
        c.emission = add3(c.emission, other.emission);
        c.sigma_a = add3(c.sigma_a, other.sigma_a);
        c.diffuse = add3(c.diffuse, other.diffuse);
        for l in &other.lobes[..other.lobe_count as usize] {
            c.add_lobe(*l);
        }
        c
    }

    fn add_lobe(&mut self, lobe: Lobe) {
        let n = self.lobe_count as usize;
        if let Some(l) = self.lobes[..n].iter_mut().find(|l| l.g.to_bits() == lobe.g.to_bits()) {
            l.sigma_s = add3(l.sigma_s, lobe.sigma_s);
        } else if n < MAX_LOBES {
            self.lobes[n] = lobe;
            self.lobe_count += 1;
        } else {
            let last = &mut self.lobes[MAX_LOBES - 1];
            let wa = (last.sigma_s[0] + last.sigma_s[1] + last.sigma_s[2]) / 3.0;
            let wb = (lobe.sigma_s[0] + lobe.sigma_s[1] + lobe.sigma_s[2]) / 3.0;
            let w = wa + wb;
            if w != 0.0 && w.is_finite() {
                last.g = (wa * last.g + wb * lobe.g) / w;
            }
            last.sigma_s = add3(last.sigma_s, lobe.sigma_s);
        }
    }

    /// Total scattering coefficient, summed over lobes.
    pub fn sigma_s(&self) -> [f32; 3] {
        self.lobes[..self.lobe_count as usize].iter().fold([0.0; 3], |acc, l| add3(acc, l.sigma_s))
    }

    /// Extinction sigma_t = sigma_a + sum of sigma_s.
    pub fn sigma_t(&self) -> [f32; 3] {
        add3(self.sigma_a, self.sigma_s())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algebra_is_linear_and_merges_equal_lobes() {
        let hg = ClosureValue::henyey_greenstein(0.5).scaled([2.0, 3.0, 4.0]);
        let sum = hg.added(&hg).added(&ClosureValue::absorption().scaled([0.5; 3]));
        assert_eq!(sum.lobe_count, 1);
        assert_eq!(sum.lobes[0].sigma_s, [4.0, 6.0, 8.0]);
        assert_eq!(sum.sigma_t(), [4.5, 6.5, 8.5]);
    }

    #[test]
    fn anisotropic_vdf_splits_extinction() {
        let c = ClosureValue::anisotropic_vdf([0.9; 3], [20.0; 3], 0.5);
        assert_eq!(c.sigma_s(), [18.0; 3]);
        assert!((c.sigma_a[0] - 2.0).abs() < 1e-6);
    }

    #[test]
    fn overflowing_lobes_keep_total_scattering() {
        let mut c = ClosureValue::NULL;
        for i in 0..6 {
            c = c.added(&ClosureValue::henyey_greenstein(i as f32 * 0.1));
        }
        assert_eq!(c.lobe_count as usize, MAX_LOBES);
        assert_eq!(c.sigma_s(), [6.0; 3]);
        assert!((c.lobes[3].g - 0.4).abs() < 1e-6);
    }
}
