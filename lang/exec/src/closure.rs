//! Closure values and their algebra.
//!
//! A `closure color` value is a weighted sum of closure primitives. For
//! volumes the sum collapses to a fixed-size record of coefficients, because
//! every volume closure is linear in its weight: emission adds emitted
//! radiance, absorption adds sigma_a, and phase closures add scattering
//! lobes (sigma_s, phase function). [`ClosureValue`] is that record; it is
//! both the interpreter's closure value and the `#[repr(C)]` block the JIT
//! writes, so the two agree by construction. Its layout is part of the
//! shader ABI.
//!
//! A lobe's phase function is a [`Lobe::kind`] ([`phase`]) and at most two
//! parameters, `g` and `param`, stored as the shader gave them after the
//! clamps of their constructor (so the record stays what the shader
//! computed; the runtime derives what evaluation needs):
//!
//! | kind | closure | `g` | `param` |
//! |---|---|---|---|
//! | `HG` | `henyey_greenstein(g)`, `isotropic()`, `anisotropic_vdf`, `medium_vdf` | g in [-0.999, 0.999] | 0 |
//! | `RAYLEIGH` | `rayleigh()` | 0 | 0 |
//! | `DRAINE` | `draine(g, alpha)` | g in [-0.999, 0.999] | alpha in [0, 1000] |
//! | `FOURNIER_FORAND` | `fournier_forand(B, IOR)` | B in [0.001, 0.499] | IOR in [1.001, 10] |
//!
//! Invariants:
//! - `lobe_count <= MAX_LOBES`; lobes `lobe_count..` are all zero (kind 0
//!   is `HG`, so a zero lobe is an HG lobe with no scattering).
//! - Lobes have distinct phase functions: adding a lobe whose `(kind, g,
//!   param)` equals an existing lobe's (bit for bit) adds its sigma_s to
//!   that lobe.
//! - When more than [`MAX_LOBES`] distinct lobes occur, the extra lobe is
//!   merged into the last lobe and sigma_s adds. Two HG lobes merge into
//!   the `g` that is the mean of both `g` weighted by the average of their
//!   sigma_s channels (keeping the total scattering exact and the mean
//!   cosine of the pair); otherwise the merged lobe keeps the phase
//!   function of the heavier of the two (the existing one on a tie).
//!   Deterministic, and documented for TDs; real shaders use one or two
//!   lobes (Cycles' Mie approximation is two).

/// Number of phase lobes a closure value holds.
pub const MAX_LOBES: usize = 4;

/// The phase-function kinds of [`Lobe::kind`] (see the module docs).
pub mod phase {
    /// Henyey-Greenstein with anisotropy `g`.
    pub const HG: u32 = 0;
    /// Rayleigh, `3 / (16 pi) (1 + cos^2)`.
    pub const RAYLEIGH: u32 = 1;
    /// Draine (2003) with anisotropy `g` and `param` = alpha.
    pub const DRAINE: u32 = 2;
    /// Fournier-Forand with `g` = backscatter fraction B, `param` = IOR.
    pub const FOURNIER_FORAND: u32 = 3;
}

/// One scattering lobe: sigma_s and a phase function.
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Lobe {
    /// Scattering coefficient per channel (1/unit).
    pub sigma_s: [f32; 3],
    /// First phase parameter: the anisotropy of HG and Draine, B of
    /// Fournier-Forand.
    pub g: f32,
    /// The phase function, one of [`phase`].
    pub kind: u32,
    /// Second phase parameter: Draine's alpha, Fournier-Forand's IOR.
    pub param: f32,
}

impl Lobe {
    /// An HG lobe.
    pub fn hg(sigma_s: [f32; 3], g: f32) -> Lobe {
        Lobe { sigma_s, g, kind: phase::HG, param: 0.0 }
    }

    fn same_phase(&self, o: &Lobe) -> bool {
        self.kind == o.kind && self.g.to_bits() == o.g.to_bits() && self.param.to_bits() == o.param.to_bits()
    }
}

/// `x` clamped to `[lo, hi]` with `f32::clamp`'s comparisons, and `nan`
/// for NaN: the clamp every closure parameter takes (the JIT emits the same
/// two ordered comparisons and a NaN test).
pub fn clamp_param(x: f32, lo: f32, hi: f32, nan: f32) -> f32 {
    if x.is_nan() { nan } else { x.clamp(lo, hi) }
}

/// The clamps of the closure parameters (see the module docs), one place
/// for the interpreter's constructors and the JIT's inline sequences.
pub mod limits {
    /// HG and Draine anisotropy: |g| <= 0.999 (Cycles' 1 - 1e-3); NaN -> 0.
    pub const G: (f32, f32, f32) = (-0.999, 0.999, 0.0);
    /// Draine's alpha: 0 (HG) to 1000 (Cycles' Mie fit uses 250); NaN -> 0.
    pub const ALPHA: (f32, f32, f32) = (0.0, 1000.0, 0.0);
    /// Fournier-Forand's backscatter fraction, after `abs` as Cycles takes
    /// it: below 0.5 (0.5 is a singular limit) and above 0.001 (towards 0
    /// the function tends to a forward delta); NaN -> 0.1 (Cycles' default).
    pub const FF_B: (f32, f32, f32) = (0.001, 0.499, 0.1);
    /// Fournier-Forand's particle IOR (relative to the medium); NaN -> 1.33.
    pub const FF_IOR: (f32, f32, f32) = (1.001, 10.0, 1.33);
    /// `medium_vdf`'s albedo per channel; NaN -> 0.
    pub const ALBEDO: (f32, f32, f32) = (0.0, 1.0, 0.0);
    /// `medium_vdf`'s transmission colour per channel (1 = clear; the lower
    /// bound keeps the extinction finite); NaN -> 1.
    pub const TRANSMISSION: (f32, f32, f32) = (1e-6, 1.0, 1.0);
    /// `medium_vdf`'s transmission depth (scene units); NaN -> 1.
    pub const DEPTH: (f32, f32, f32) = (1e-6, 1e30, 1.0);
}

fn clamp_by(x: f32, l: (f32, f32, f32)) -> f32 {
    clamp_param(x, l.0, l.1, l.2)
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
        lobes: [Lobe { sigma_s: [0.0; 3], g: 0.0, kind: phase::HG, param: 0.0 }; MAX_LOBES],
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
        ClosureValue::phase_lobe(phase::HG, clamp_by(g, limits::G), 0.0)
    }

    /// `rayleigh()` with weight 1.
    pub fn rayleigh() -> ClosureValue {
        ClosureValue::phase_lobe(phase::RAYLEIGH, 0.0, 0.0)
    }

    /// `draine(g, alpha)` with weight 1 ([`limits::G`], [`limits::ALPHA`]).
    pub fn draine(g: f32, alpha: f32) -> ClosureValue {
        ClosureValue::phase_lobe(phase::DRAINE, clamp_by(g, limits::G), clamp_by(alpha, limits::ALPHA))
    }

    /// `fournier_forand(B, IOR)` with weight 1: B is taken as `|B|`, as
    /// Cycles does ([`limits::FF_B`], [`limits::FF_IOR`]).
    pub fn fournier_forand(b: f32, ior: f32) -> ClosureValue {
        ClosureValue::phase_lobe(
            phase::FOURNIER_FORAND,
            clamp_by(b.abs(), limits::FF_B),
            clamp_by(ior, limits::FF_IOR),
        )
    }

    fn phase_lobe(kind: u32, g: f32, param: f32) -> ClosureValue {
        let mut c = ClosureValue::NULL;
        c.add_lobe(Lobe { sigma_s: [1.0; 3], g, kind, param });
        c
    }

    /// MaterialX's `medium_vdf(albedo, transmission_depth,
    /// transmission_color, anisotropy, ior, priority)` as a volume: white
    /// light that travels `transmission_depth` becomes
    /// `transmission_color` (Beer's law), so sigma_t = -ln(color) / depth
    /// per channel; sigma_s = albedo * sigma_t with an HG lobe of
    /// `anisotropy`, and sigma_a the rest. `ior` and `priority` describe
    /// the interface of a nested dielectric, which a Nimbus volume has
    /// none of: they are accepted and ignored (the caller drops them).
    /// Every input is clamped ([`limits`]); `ln` is the language's own
    /// (`library::math::log`), which the JIT calls too.
    pub fn medium_vdf(albedo: [f32; 3], depth: f32, transmission: [f32; 3], g: f32) -> ClosureValue {
        let depth = clamp_by(depth, limits::DEPTH);
        let mut sigma_s = [0.0; 3];
        let mut sigma_a = [0.0; 3];
        for k in 0..3 {
            let a = clamp_by(albedo[k], limits::ALBEDO);
            let t = clamp_by(transmission[k], limits::TRANSMISSION);
            let sigma_t = (0.0 - crate::library::math::log(t)) / depth;
            sigma_s[k] = a * sigma_t;
            sigma_a[k] = sigma_t - sigma_s[k];
        }
        let mut c = ClosureValue::henyey_greenstein(g);
        c.lobes[0].sigma_s = sigma_s;
        c.sigma_a = sigma_a;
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
        if let Some(l) = self.lobes[..n].iter_mut().find(|l| l.same_phase(&lobe)) {
            l.sigma_s = add3(l.sigma_s, lobe.sigma_s);
        } else if n < MAX_LOBES {
            self.lobes[n] = lobe;
            self.lobe_count += 1;
        } else {
            let last = &mut self.lobes[MAX_LOBES - 1];
            let wa = (last.sigma_s[0] + last.sigma_s[1] + last.sigma_s[2]) / 3.0;
            let wb = (lobe.sigma_s[0] + lobe.sigma_s[1] + lobe.sigma_s[2]) / 3.0;
            let w = wa + wb;
            if last.kind == phase::HG && lobe.kind == phase::HG {
                if w != 0.0 && w.is_finite() {
                    last.g = (wa * last.g + wb * lobe.g) / w;
                }
            } else if wb > wa {
                (last.kind, last.g, last.param) = (lobe.kind, lobe.g, lobe.param);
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
    fn phase_lobes_merge_only_with_the_same_phase_function() {
        let c = ClosureValue::draine(0.3, 2.0)
            .added(&ClosureValue::henyey_greenstein(0.3))
            .added(&ClosureValue::draine(0.3, 2.0).scaled([2.0; 3]))
            .added(&ClosureValue::rayleigh())
            .added(&ClosureValue::fournier_forand(-0.2, 1.2));
        assert_eq!(c.lobe_count, 4);
        assert_eq!((c.lobes[0].kind, c.lobes[0].sigma_s), (phase::DRAINE, [3.0; 3]));
        assert_eq!((c.lobes[1].kind, c.lobes[1].g), (phase::HG, 0.3));
        assert_eq!(c.lobes[2].kind, phase::RAYLEIGH);
        // |B| as Cycles takes it.
        assert_eq!((c.lobes[3].kind, c.lobes[3].g, c.lobes[3].param), (phase::FOURNIER_FORAND, 0.2, 1.2));
        // A fifth, heavier lobe of another kind lends the last lobe its phase.
        let d = c.added(&ClosureValue::rayleigh().added(&ClosureValue::absorption()).scaled([5.0; 3]));
        assert_eq!(d.lobe_count, 4);
        assert_eq!(d.lobes[2].sigma_s, [6.0; 3]);
        let e = c.added(&ClosureValue::henyey_greenstein(0.9).scaled([5.0; 3]));
        assert_eq!((e.lobes[3].kind, e.lobes[3].g, e.lobes[3].sigma_s), (phase::HG, 0.9, [6.0; 3]));
    }

    #[test]
    fn bad_phase_parameters_are_clamped_never_nan() {
        let d = ClosureValue::draine(f32::NAN, -3.0).lobes[0];
        assert_eq!((d.g, d.param), (0.0, 0.0));
        let d = ClosureValue::draine(2.0, f32::INFINITY).lobes[0];
        assert_eq!((d.g, d.param), (0.999, 1000.0));
        let f = ClosureValue::fournier_forand(0.9, 0.5).lobes[0];
        assert_eq!((f.g, f.param), (0.499, 1.001));
        let f = ClosureValue::fournier_forand(f32::NAN, f32::NAN).lobes[0];
        assert_eq!((f.g, f.param), (0.1, 1.33));
    }

    #[test]
    fn medium_vdf_follows_beers_law() {
        // After depth 2, white light is (0.5, 0.25, 1): sigma_t = -ln(c) / 2.
        let c = ClosureValue::medium_vdf([0.8, 0.5, 2.0], 2.0, [0.5, 0.25, 1.0], 0.4);
        let want = [0.5f32.ln() / -2.0, 0.25f32.ln() / -2.0, 0.0];
        let st = c.sigma_t();
        for k in 0..3 {
            assert!((st[k] - want[k]).abs() < 1e-6, "{st:?}");
        }
        // Albedo clamped to [0, 1]: channel 2 has no extinction anyway.
        assert!((c.sigma_s()[0] - 0.8 * want[0]).abs() < 1e-6);
        assert_eq!((c.lobes[0].kind, c.lobes[0].g), (phase::HG, 0.4));
        // Degenerate inputs stay finite.
        let z = ClosureValue::medium_vdf([f32::NAN; 3], 0.0, [0.0, -1.0, f32::NAN], f32::NAN);
        assert!(z.sigma_t().iter().all(|x| x.is_finite()), "{z:?}");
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
