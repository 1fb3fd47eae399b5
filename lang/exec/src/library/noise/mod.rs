//! OSL's noise family, reimplemented from OSL's published algorithms so the
//! values match a real OSL (1.15, as embedded in Blender's Cycles, CPU).
//!
//! Sources followed (AcademySoftwareFoundation/OpenShadingLanguage):
//! `src/include/OSL/oslnoise.h` (hashes, Perlin gradient noise, cell and
//! hash noise, periodic variants) and `src/liboslnoise/simplexnoise.cpp`
//! (simplex noise, adapted by OSL from Stefan Gustavson's sdnoise1234).
//!
//! Invariants:
//! - Every function is a pure function of its arguments' bits: no tables
//!   built at run time, no allocation, deterministic on every platform
//!   (Rust never contracts `a*b+c` into an FMA, and we never use `mul_add`,
//!   so the float operation sequence is exactly the one written here).
//! - The order of floating-point operations reproduces OSL's CPU build,
//!   which takes the SIMD (`OIIO_SIMD`) branches of `oslnoise.h` for 2-4D
//!   Perlin noise: the trilinear interpolation blends along z first, then x,
//!   then y (4-D: w last). This ordering matters for bit-equality.
//! - Signed noises ("perlin", "simplex", `snoise`) lie in about [-1, 1];
//!   unsigned ones are `0.5 * (signed + 1)`; cell and hash noise lie in
//!   [0, 1].
//! - Triple-valued results: Perlin noise takes the three channels from bytes
//!   0, 1, 2 of one corner hash; simplex noise reruns with seeds 0, 1, 2;
//!   cell and hash noise hash one extra key 0, 1, 2. So channel 0 of a
//!   triple Perlin or simplex result equals the float result, while cell
//!   and hash triples are independent of the float value (as in OSL).
//! - Periods of the periodic variants are `max(floor(period), 1)` per
//!   dimension, as in OSL.

mod hash;
mod cell;
mod perlin;
mod simplex;
pub mod deriv;

use hash::{each, unsigned, wrap, wrap_each};

pub use cell::{cell, hash, hash_int, hash_int_f, vcell, vhash, xyzt};
pub use perlin::{
    perlin1, perlin2, perlin3, perlin4, pperlin1, pperlin2, pperlin3, pperlin4, uperlin1, uperlin2, uperlin3,
    uperlin4, vperlin1, vperlin2, vperlin3, vperlin4, vpperlin1, vpperlin2, vpperlin3, vpperlin4, vuperlin1,
    vuperlin2, vuperlin3, vuperlin4,
};
pub use simplex::{
    simplex1, simplex1_seed, simplex2, simplex2_seed, simplex3, simplex3_seed, simplex4, simplex4_seed,
    vsimplex1, vsimplex2, vsimplex3, vsimplex4,
};

/// The noise kinds of OSL's generic `noise(name, ...)` and `pnoise(name, ...)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NoiseKind {
    /// Signed Perlin gradient noise ("perlin", "snoise"), about [-1, 1].
    Perlin,
    /// Unsigned Perlin noise ("uperlin", "noise"), about [0, 1].
    UPerlin,
    /// Signed simplex noise ("simplex").
    Simplex,
    /// Unsigned simplex noise ("usimplex").
    USimplex,
    /// Cell noise ("cell", "cellnoise"): constant on unit cells, [0, 1].
    Cell,
    /// Hash noise ("hash", "hashnoise"): a hash of the float bits, [0, 1].
    Hash,
}

impl NoiseKind {
    /// The kind named by OSL's noise-name string, or `None` for a name OSL
    /// does not know or Nimbus does not support (e.g. "gabor").
    pub fn from_name(name: &str) -> Option<NoiseKind> {
        Some(match name {
            "perlin" | "snoise" => NoiseKind::Perlin,
            "uperlin" | "noise" => NoiseKind::UPerlin,
            "simplex" => NoiseKind::Simplex,
            "usimplex" => NoiseKind::USimplex,
            "cell" | "cellnoise" => NoiseKind::Cell,
            "hash" | "hashnoise" => NoiseKind::Hash,
            _ => return None,
        })
    }

    /// Whether OSL's `pnoise(name, ...)` accepts this kind. OSL has no
    /// periodic simplex noise; the checker should reject it. (The periodic
    /// functions below evaluate the non-periodic simplex noise for it.)
    pub fn has_periodic(self) -> bool {
        !matches!(self, NoiseKind::Simplex | NoiseKind::USimplex)
    }
}

// ---------------------------------------------------------------------------
// Dispatch by kind: what the interpreter calls for `noise(name, ...)`.

/// Float-valued `noise(kind, x)`.
pub fn noise1(kind: NoiseKind, x: f32) -> f32 {
    match kind {
        NoiseKind::Perlin => perlin1(x),
        NoiseKind::UPerlin => uperlin1(x),
        NoiseKind::Simplex => simplex1(x),
        NoiseKind::USimplex => unsigned(simplex1(x)),
        NoiseKind::Cell => cell([x]),
        NoiseKind::Hash => hash([x]),
    }
}
/// Float-valued `noise(kind, x, y)`.
pub fn noise2(kind: NoiseKind, x: f32, y: f32) -> f32 {
    match kind {
        NoiseKind::Perlin => perlin2(x, y),
        NoiseKind::UPerlin => uperlin2(x, y),
        NoiseKind::Simplex => simplex2(x, y),
        NoiseKind::USimplex => unsigned(simplex2(x, y)),
        NoiseKind::Cell => cell([x, y]),
        NoiseKind::Hash => hash([x, y]),
    }
}
/// Float-valued `noise(kind, p)`.
pub fn noise3(kind: NoiseKind, p: [f32; 3]) -> f32 {
    match kind {
        NoiseKind::Perlin => perlin3(p),
        NoiseKind::UPerlin => uperlin3(p),
        NoiseKind::Simplex => simplex3(p),
        NoiseKind::USimplex => unsigned(simplex3(p)),
        NoiseKind::Cell => cell(p),
        NoiseKind::Hash => hash(p),
    }
}
/// Float-valued `noise(kind, p, t)`.
pub fn noise4(kind: NoiseKind, p: [f32; 3], t: f32) -> f32 {
    match kind {
        NoiseKind::Perlin => perlin4(p, t),
        NoiseKind::UPerlin => uperlin4(p, t),
        NoiseKind::Simplex => simplex4(p, t),
        NoiseKind::USimplex => unsigned(simplex4(p, t)),
        NoiseKind::Cell => cell(xyzt(p, t)),
        NoiseKind::Hash => hash(xyzt(p, t)),
    }
}
/// Triple-valued `noise(kind, x)`.
pub fn vnoise1(kind: NoiseKind, x: f32) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vperlin1(x),
        NoiseKind::UPerlin => vuperlin1(x),
        NoiseKind::Simplex => vsimplex1(x),
        NoiseKind::USimplex => each(vsimplex1(x), unsigned),
        NoiseKind::Cell => vcell([x]),
        NoiseKind::Hash => vhash([x]),
    }
}
/// Triple-valued `noise(kind, x, y)`.
pub fn vnoise2(kind: NoiseKind, x: f32, y: f32) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vperlin2(x, y),
        NoiseKind::UPerlin => vuperlin2(x, y),
        NoiseKind::Simplex => vsimplex2(x, y),
        NoiseKind::USimplex => each(vsimplex2(x, y), unsigned),
        NoiseKind::Cell => vcell([x, y]),
        NoiseKind::Hash => vhash([x, y]),
    }
}
/// Triple-valued `noise(kind, p)`.
pub fn vnoise3(kind: NoiseKind, p: [f32; 3]) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vperlin3(p),
        NoiseKind::UPerlin => vuperlin3(p),
        NoiseKind::Simplex => vsimplex3(p),
        NoiseKind::USimplex => each(vsimplex3(p), unsigned),
        NoiseKind::Cell => vcell(p),
        NoiseKind::Hash => vhash(p),
    }
}
/// Triple-valued `noise(kind, p, t)`.
pub fn vnoise4(kind: NoiseKind, p: [f32; 3], t: f32) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vperlin4(p, t),
        NoiseKind::UPerlin => vuperlin4(p, t),
        NoiseKind::Simplex => vsimplex4(p, t),
        NoiseKind::USimplex => each(vsimplex4(p, t), unsigned),
        NoiseKind::Cell => vcell(xyzt(p, t)),
        NoiseKind::Hash => vhash(xyzt(p, t)),
    }
}

/// Float-valued `pnoise(kind, x, px)`. Cell and hash noise wrap the input
/// (oslnoise.h `PeriodicAdaptionOf`); simplex has no periodic form (see
/// [`NoiseKind::has_periodic`]) and ignores the period.
pub fn pnoise1(kind: NoiseKind, x: f32, px: f32) -> f32 {
    match kind {
        NoiseKind::Perlin => pperlin1(x, px),
        NoiseKind::UPerlin => unsigned(pperlin1(x, px)),
        NoiseKind::Cell => cell([wrap(x, px)]),
        NoiseKind::Hash => hash([wrap(x, px)]),
        NoiseKind::Simplex | NoiseKind::USimplex => noise1(kind, x),
    }
}
/// Float-valued `pnoise(kind, x, y, px, py)`.
pub fn pnoise2(kind: NoiseKind, x: f32, y: f32, px: f32, py: f32) -> f32 {
    match kind {
        NoiseKind::Perlin => pperlin2(x, y, px, py),
        NoiseKind::UPerlin => unsigned(pperlin2(x, y, px, py)),
        NoiseKind::Cell => cell([wrap(x, px), wrap(y, py)]),
        NoiseKind::Hash => hash([wrap(x, px), wrap(y, py)]),
        NoiseKind::Simplex | NoiseKind::USimplex => noise2(kind, x, y),
    }
}
/// Float-valued `pnoise(kind, p, pp)`.
pub fn pnoise3(kind: NoiseKind, p: [f32; 3], pp: [f32; 3]) -> f32 {
    match kind {
        NoiseKind::Perlin => pperlin3(p, pp),
        NoiseKind::UPerlin => unsigned(pperlin3(p, pp)),
        NoiseKind::Cell => cell(wrap_each(p, pp)),
        NoiseKind::Hash => hash(wrap_each(p, pp)),
        NoiseKind::Simplex | NoiseKind::USimplex => noise3(kind, p),
    }
}
/// Float-valued `pnoise(kind, p, t, pp, pt)`.
pub fn pnoise4(kind: NoiseKind, p: [f32; 3], t: f32, pp: [f32; 3], pt: f32) -> f32 {
    match kind {
        NoiseKind::Perlin => pperlin4(p, t, pp, pt),
        NoiseKind::UPerlin => unsigned(pperlin4(p, t, pp, pt)),
        NoiseKind::Cell => cell(wrap_each(xyzt(p, t), xyzt(pp, pt))),
        NoiseKind::Hash => hash(wrap_each(xyzt(p, t), xyzt(pp, pt))),
        NoiseKind::Simplex | NoiseKind::USimplex => noise4(kind, p, t),
    }
}
/// Triple-valued `pnoise(kind, x, px)`.
pub fn vpnoise1(kind: NoiseKind, x: f32, px: f32) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vpperlin1(x, px),
        NoiseKind::UPerlin => each(vpperlin1(x, px), unsigned),
        NoiseKind::Cell => vcell([wrap(x, px)]),
        NoiseKind::Hash => vhash([wrap(x, px)]),
        NoiseKind::Simplex | NoiseKind::USimplex => vnoise1(kind, x),
    }
}
/// Triple-valued `pnoise(kind, x, y, px, py)`.
pub fn vpnoise2(kind: NoiseKind, x: f32, y: f32, px: f32, py: f32) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vpperlin2(x, y, px, py),
        NoiseKind::UPerlin => each(vpperlin2(x, y, px, py), unsigned),
        NoiseKind::Cell => vcell([wrap(x, px), wrap(y, py)]),
        NoiseKind::Hash => vhash([wrap(x, px), wrap(y, py)]),
        NoiseKind::Simplex | NoiseKind::USimplex => vnoise2(kind, x, y),
    }
}
/// Triple-valued `pnoise(kind, p, pp)`.
pub fn vpnoise3(kind: NoiseKind, p: [f32; 3], pp: [f32; 3]) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vpperlin3(p, pp),
        NoiseKind::UPerlin => each(vpperlin3(p, pp), unsigned),
        NoiseKind::Cell => vcell(wrap_each(p, pp)),
        NoiseKind::Hash => vhash(wrap_each(p, pp)),
        NoiseKind::Simplex | NoiseKind::USimplex => vnoise3(kind, p),
    }
}
/// Triple-valued `pnoise(kind, p, t, pp, pt)`.
pub fn vpnoise4(kind: NoiseKind, p: [f32; 3], t: f32, pp: [f32; 3], pt: f32) -> [f32; 3] {
    match kind {
        NoiseKind::Perlin => vpperlin4(p, t, pp, pt),
        NoiseKind::UPerlin => each(vpperlin4(p, t, pp, pt), unsigned),
        NoiseKind::Cell => vcell(wrap_each(xyzt(p, t), xyzt(pp, pt))),
        NoiseKind::Hash => vhash(wrap_each(xyzt(p, t), xyzt(pp, pt))),
        NoiseKind::Simplex | NoiseKind::USimplex => vnoise4(kind, p, t),
    }
}

#[cfg(test)]
mod tests {
    use super::hash::{ifloor, inthash, inthash_last};
    use super::simplex::GRAD4LUT;

    #[test]
    fn inthash_last_is_inthash_of_the_extended_keys() {
        let keys = [0x1234_5678u32, 0xdead_beef, 7, u32::MAX, 0];
        for n in 0..5 {
            let lasts = [0u32, 1, 2, 0x8000_0000, u32::MAX];
            let got = inthash_last(&keys[..n], lasts);
            for (l, g) in lasts.iter().zip(got) {
                let mut all = keys[..n].to_vec();
                all.push(*l);
                assert_eq!(g, inthash(&all), "{n} keys, last {l}");
            }
        }
    }

    #[test]
    fn ifloor_is_floor_then_saturating_cast() {
        let mut xs =
            vec![0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0, 2.5, -2.5, 1e-30, -1e-30, 8388607.5, -8388607.5];
        xs.extend([16777217.0, -16777217.0, 2147483520.0, -2147483648.0, -2147483904.0, 3e9, -3e9]);
        xs.extend([f32::MAX, f32::MIN, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::EPSILON]);
        // And a sweep of every 4099th bit pattern (all signs and exponents).
        xs.extend((0..=u32::MAX).step_by(4099).map(f32::from_bits));
        for x in xs {
            assert_eq!(ifloor(x), x.floor() as i32, "{x:e} ({:#x})", x.to_bits());
        }
    }

    #[test]
    fn grad4_table_matches_osl_rows() {
        // Spot rows copied from simplexnoise.cpp's literal table.
        assert_eq!(GRAD4LUT[0], [0.0, 1.0, 1.0, 1.0]);
        assert_eq!(GRAD4LUT[7], [0.0, -1.0, -1.0, -1.0]);
        assert_eq!(GRAD4LUT[9], [1.0, 0.0, 1.0, -1.0]);
        assert_eq!(GRAD4LUT[18], [1.0, -1.0, 0.0, 1.0]);
        assert_eq!(GRAD4LUT[29], [-1.0, 1.0, -1.0, 0.0]);
        assert_eq!(GRAD4LUT[31], [-1.0, -1.0, -1.0, 0.0]);
    }
}
