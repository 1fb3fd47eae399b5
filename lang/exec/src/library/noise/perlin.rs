//! Perlin gradient noise (oslnoise.h `perlin`, `grad`, `fade`, `scaleN`).
//! Plain and periodic lattices, in 1-4 D, float and triple results.

use super::hash::*;

/// Lattice hash of integer corner coordinates. `Periodic` wraps each
/// coordinate with `imod` first (oslnoise.h `HashScalarPeriodic`).
pub(super) trait Lattice {
    /// The hash of corner `c` (1 to 4 coordinates).
    fn h<const N: usize>(&self, c: [i32; N]) -> u32;
    /// The hashes of the 4-D corners `(c, w[0])` and `(c, w[1])`.
    fn h_w(&self, c: [i32; 3], w: [i32; 2]) -> [u32; 2];
}

pub(super) struct Plain;

impl Lattice for Plain {
    #[inline(always)]
    fn h<const N: usize>(&self, c: [i32; N]) -> u32 {
        inthash(&each(c, |x| x as u32))
    }
    #[inline(always)]
    fn h_w(&self, c: [i32; 3], w: [i32; 2]) -> [u32; 2] {
        inthash_last(&each(c, |x| x as u32), each(w, |x| x as u32))
    }
}

pub(super) struct Periodic([i32; 4]);

impl Periodic {
    /// oslnoise.h: `m_px = ifloor(px); if (m_px < 1) m_px = 1;`
    pub(super) fn new(periods: [f32; 4]) -> Periodic {
        Periodic(each(periods, |p| ifloor(p).max(1)))
    }

    /// Corner `c` wrapped into the periods: the lattice's hash keys.
    #[inline(always)]
    fn keys<const N: usize>(&self, c: [i32; N]) -> [u32; N] {
        let mut k = [0u32; N];
        for (i, k) in k.iter_mut().enumerate() {
            *k = imod(c[i], self.0[i]);
        }
        k
    }
}

/// oslnoise.h `imod`: the remainder in [0, b) even for negative a.
#[inline(always)]
pub(super) fn imod(a: i32, b: i32) -> u32 {
    // b >= 1 by construction, so rem_euclid cannot divide by zero or
    // overflow (i32::MIN % 1 is 0 with wrapping_rem_euclid).
    a.wrapping_rem_euclid(b) as u32
}

impl Lattice for Periodic {
    #[inline(always)]
    fn h<const N: usize>(&self, c: [i32; N]) -> u32 {
        inthash(&self.keys(c))
    }
    #[inline(always)]
    fn h_w(&self, c: [i32; 3], w: [i32; 2]) -> [u32; 2] {
        inthash_last(&self.keys(c), each(w, |x| imod(x, self.0[3])))
    }
}

#[inline(always)]
pub(super) fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// OIIO `lerp`: `v0*(1-x) + v1*x` (not `v0 + x*(v1-v0)`; rounding differs).
#[inline(always)]
pub(super) fn lerp(v0: f32, v1: f32, x: f32) -> f32 {
    v0 * (1.0 - x) + v1 * x
}

#[inline(always)]
pub(super) fn negate_if(v: f32, cond: bool) -> f32 {
    if cond { -v } else { v }
}

#[inline(always)]
pub(super) fn grad1(hash: u32, x: f32) -> f32 {
    let h = hash & 15;
    let g = (1 + (h & 7)) as f32;
    negate_if(g, h & 8 != 0) * x
}

#[inline(always)]
pub(super) fn grad2(hash: u32, x: f32, y: f32) -> f32 {
    let h = hash & 7;
    let u = if h < 4 { x } else { y };
    let v = 2.0 * if h < 4 { y } else { x };
    negate_if(u, h & 1 != 0) + negate_if(v, h & 2 != 0)
}

#[inline(always)]
pub(super) fn grad3(hash: u32, x: f32, y: f32, z: f32) -> f32 {
    let h = hash & 15;
    let u = if h < 8 { x } else { y };
    let v = if h < 4 {
        y
    } else if h == 12 || h == 14 {
        x
    } else {
        z
    };
    negate_if(u, h & 1 != 0) + negate_if(v, h & 2 != 0)
}

#[inline(always)]
pub(super) fn grad4(hash: u32, x: f32, y: f32, z: f32, w: f32) -> f32 {
    let h = hash & 31;
    let u = if h < 24 { x } else { y };
    let v = if h < 16 { y } else { z };
    let s = if h < 8 { z } else { w };
    negate_if(u, h & 1 != 0) + negate_if(v, h & 2 != 0) + negate_if(s, h & 4 != 0)
}

// Scale factors that bring each dimension's range to about [-1, 1].
pub(super) const SCALE1: f32 = 0.2500;
pub(super) const SCALE2: f32 = 0.6616;
pub(super) const SCALE3: f32 = 0.9820;
pub(super) const SCALE4: f32 = 0.8344;

/// Byte `channel` of a corner hash: channel 0 of float noise uses the whole
/// hash (only its low bits matter), triple noise uses bytes 0, 1, 2
/// (oslnoise.h `sliceup`).
#[inline(always)]
pub(super) fn byte(h: u32, channel: u32) -> u32 {
    (h >> (8 * channel)) & 0xFF
}

#[inline]
pub(super) fn perlin1_ch<L: Lattice>(l: &L, x: f32, ch: u32) -> f32 {
    let (xi, fx) = floorfrac(x);
    let u = fade(fx);
    let r = lerp(grad1(byte(l.h([xi]), ch), fx), grad1(byte(l.h([xi.wrapping_add(1)]), ch), fx - 1.0), u);
    SCALE1 * r
}

#[inline]
pub(super) fn perlin2_ch<L: Lattice>(l: &L, x: f32, y: f32, ch: u32) -> f32 {
    let (xi, fx) = floorfrac(x);
    let (yi, fy) = floorfrac(y);
    let (u, v) = (fade(fx), fade(fy));
    let x1 = xi.wrapping_add(1);
    let y1 = yi.wrapping_add(1);
    let g00 = grad2(byte(l.h([xi, yi]), ch), fx, fy);
    let g10 = grad2(byte(l.h([x1, yi]), ch), fx - 1.0, fy);
    let g01 = grad2(byte(l.h([xi, y1]), ch), fx, fy - 1.0);
    let g11 = grad2(byte(l.h([x1, y1]), ch), fx - 1.0, fy - 1.0);
    SCALE2 * lerp(lerp(g00, g10, u), lerp(g01, g11, u), v)
}

/// The eight corner gradients of one 3-D cell, corner order (x, y) =
/// 00, 10, 01, 11 for z and then for z+1 (OSL's SIMD lanes).
#[inline(always)]
pub(super) fn corners3<L: Lattice>(
    l: &L,
    xi: i32,
    yi: i32,
    zi: i32,
    f: [f32; 3],
    ch: u32,
) -> ([f32; 4], [f32; 4]) {
    let x1 = xi.wrapping_add(1);
    let y1 = yi.wrapping_add(1);
    let cx = [xi, x1, xi, x1];
    let cy = [yi, yi, y1, y1];
    let rx = [f[0], f[0] - 1.0, f[0], f[0] - 1.0];
    let ry = [f[1], f[1], f[1] - 1.0, f[1] - 1.0];
    let z1 = zi.wrapping_add(1);
    let mut g0 = [0.0; 4];
    let mut g1 = [0.0; 4];
    for i in 0..4 {
        g0[i] = grad3(byte(l.h([cx[i], cy[i], zi]), ch), rx[i], ry[i], f[2]);
        g1[i] = grad3(byte(l.h([cx[i], cy[i], z1]), ch), rx[i], ry[i], f[2] - 1.0);
    }
    (g0, g1)
}

/// OSL's SIMD `trilerp(abcd, efgh, uvw)`: blend along z, then x, then y.
#[inline(always)]
pub(super) fn trilerp_simd(g0: [f32; 4], g1: [f32; 4], u: f32, v: f32, w: f32) -> f32 {
    let xy = each([0, 1, 2, 3], |i| lerp(g0[i], g1[i], w));
    let xx0 = lerp(xy[0], xy[1], u);
    let xx2 = lerp(xy[2], xy[3], u);
    lerp(xx0, xx2, v)
}

#[inline]
pub(super) fn perlin3_ch<L: Lattice>(l: &L, p: [f32; 3], ch: u32) -> f32 {
    let (xi, fx) = floorfrac(p[0]);
    let (yi, fy) = floorfrac(p[1]);
    let (zi, fz) = floorfrac(p[2]);
    let (g0, g1) = corners3(l, xi, yi, zi, [fx, fy, fz], ch);
    SCALE3 * trilerp_simd(g0, g1, fade(fx), fade(fy), fade(fz))
}

#[inline]
pub(super) fn perlin4_ch<L: Lattice>(l: &L, p: [f32; 3], t: f32, ch: u32) -> f32 {
    let (xi, fx) = floorfrac(p[0]);
    let (yi, fy) = floorfrac(p[1]);
    let (zi, fz) = floorfrac(p[2]);
    let (wi, fw) = floorfrac(t);
    let (u, v, s, q) = (fade(fx), fade(fy), fade(fz), fade(fw));
    let x1 = xi.wrapping_add(1);
    let y1 = yi.wrapping_add(1);
    let z1 = zi.wrapping_add(1);
    let w1 = wi.wrapping_add(1);
    let cx = [xi, x1, xi, x1];
    let cy = [yi, yi, y1, y1];
    let rx = [fx, fx - 1.0, fx, fx - 1.0];
    let ry = [fy, fy, fy - 1.0, fy - 1.0];
    let mut g = [[0.0f32; 4]; 4];
    for i in 0..4 {
        let (x, y) = (cx[i], cy[i]);
        // The two w corners of each (x, y, z) share their hash's mixing.
        let [h00, h01] = l.h_w([x, y, zi], [wi, w1]);
        let [h10, h11] = l.h_w([x, y, z1], [wi, w1]);
        g[0][i] = grad4(byte(h00, ch), rx[i], ry[i], fz, fw);
        g[1][i] = grad4(byte(h10, ch), rx[i], ry[i], fz - 1.0, fw);
        g[2][i] = grad4(byte(h01, ch), rx[i], ry[i], fz, fw - 1.0);
        g[3][i] = grad4(byte(h11, ch), rx[i], ry[i], fz - 1.0, fw - 1.0);
    }
    let a = trilerp_simd(g[0], g[1], u, v, s);
    let b = trilerp_simd(g[2], g[3], u, v, s);
    SCALE4 * lerp(a, b, q)
}

// Channel 0 of the float variants uses the full hash; `byte(h, 0)` keeps
// bits 0-7, a superset of what every `gradN` reads, so one code path serves.

/// Signed Perlin noise `snoise(x)` / `noise("perlin", x)`.
#[inline]
pub fn perlin1(x: f32) -> f32 {
    perlin1_ch(&Plain, x, 0)
}
/// Signed Perlin noise `snoise(x, y)`.
#[inline]
pub fn perlin2(x: f32, y: f32) -> f32 {
    perlin2_ch(&Plain, x, y, 0)
}
/// Signed Perlin noise `snoise(p)`.
#[inline]
pub fn perlin3(p: [f32; 3]) -> f32 {
    perlin3_ch(&Plain, p, 0)
}
/// Signed Perlin noise `snoise(p, t)`.
#[inline]
pub fn perlin4(p: [f32; 3], t: f32) -> f32 {
    perlin4_ch(&Plain, p, t, 0)
}
/// Triple-valued signed Perlin noise of `x`.
#[inline]
pub fn vperlin1(x: f32) -> [f32; 3] {
    each([0, 1, 2], |c| perlin1_ch(&Plain, x, c))
}
/// Triple-valued signed Perlin noise of `(x, y)`.
#[inline]
pub fn vperlin2(x: f32, y: f32) -> [f32; 3] {
    each([0, 1, 2], |c| perlin2_ch(&Plain, x, y, c))
}
/// Triple-valued signed Perlin noise of `p`.
#[inline]
pub fn vperlin3(p: [f32; 3]) -> [f32; 3] {
    each([0, 1, 2], |c| perlin3_ch(&Plain, p, c))
}
/// Triple-valued signed Perlin noise of `(p, t)`.
#[inline]
pub fn vperlin4(p: [f32; 3], t: f32) -> [f32; 3] {
    each([0, 1, 2], |c| perlin4_ch(&Plain, p, t, c))
}

/// Unsigned Perlin noise `noise(x)` / `noise("uperlin", x)`.
#[inline]
pub fn uperlin1(x: f32) -> f32 {
    unsigned(perlin1(x))
}
/// Unsigned Perlin noise `noise(x, y)`.
#[inline]
pub fn uperlin2(x: f32, y: f32) -> f32 {
    unsigned(perlin2(x, y))
}
/// Unsigned Perlin noise `noise(p)`.
#[inline]
pub fn uperlin3(p: [f32; 3]) -> f32 {
    unsigned(perlin3(p))
}
/// Unsigned Perlin noise `noise(p, t)`.
#[inline]
pub fn uperlin4(p: [f32; 3], t: f32) -> f32 {
    unsigned(perlin4(p, t))
}
/// Triple-valued unsigned Perlin noise of `x`.
#[inline]
pub fn vuperlin1(x: f32) -> [f32; 3] {
    each(vperlin1(x), unsigned)
}
/// Triple-valued unsigned Perlin noise of `(x, y)`.
#[inline]
pub fn vuperlin2(x: f32, y: f32) -> [f32; 3] {
    each(vperlin2(x, y), unsigned)
}
/// Triple-valued unsigned Perlin noise of `p`.
#[inline]
pub fn vuperlin3(p: [f32; 3]) -> [f32; 3] {
    each(vperlin3(p), unsigned)
}
/// Triple-valued unsigned Perlin noise of `(p, t)`.
#[inline]
pub fn vuperlin4(p: [f32; 3], t: f32) -> [f32; 3] {
    each(vperlin4(p, t), unsigned)
}

/// Periodic signed Perlin noise `psnoise(x, px)`.
#[inline]
pub fn pperlin1(x: f32, px: f32) -> f32 {
    perlin1_ch(&Periodic::new([px, 1.0, 1.0, 1.0]), x, 0)
}
/// Periodic signed Perlin noise `psnoise(x, y, px, py)`.
#[inline]
pub fn pperlin2(x: f32, y: f32, px: f32, py: f32) -> f32 {
    perlin2_ch(&Periodic::new([px, py, 1.0, 1.0]), x, y, 0)
}
/// Periodic signed Perlin noise `psnoise(p, pp)`.
#[inline]
pub fn pperlin3(p: [f32; 3], pp: [f32; 3]) -> f32 {
    perlin3_ch(&Periodic::new([pp[0], pp[1], pp[2], 1.0]), p, 0)
}
/// Periodic signed Perlin noise `psnoise(p, t, pp, pt)`.
#[inline]
pub fn pperlin4(p: [f32; 3], t: f32, pp: [f32; 3], pt: f32) -> f32 {
    perlin4_ch(&Periodic::new([pp[0], pp[1], pp[2], pt]), p, t, 0)
}
/// Triple-valued periodic signed Perlin noise of `x`.
#[inline]
pub fn vpperlin1(x: f32, px: f32) -> [f32; 3] {
    let l = Periodic::new([px, 1.0, 1.0, 1.0]);
    each([0, 1, 2], |c| perlin1_ch(&l, x, c))
}
/// Triple-valued periodic signed Perlin noise of `(x, y)`.
#[inline]
pub fn vpperlin2(x: f32, y: f32, px: f32, py: f32) -> [f32; 3] {
    let l = Periodic::new([px, py, 1.0, 1.0]);
    each([0, 1, 2], |c| perlin2_ch(&l, x, y, c))
}
/// Triple-valued periodic signed Perlin noise of `p`.
#[inline]
pub fn vpperlin3(p: [f32; 3], pp: [f32; 3]) -> [f32; 3] {
    let l = Periodic::new([pp[0], pp[1], pp[2], 1.0]);
    each([0, 1, 2], |c| perlin3_ch(&l, p, c))
}
/// Triple-valued periodic signed Perlin noise of `(p, t)`.
#[inline]
pub fn vpperlin4(p: [f32; 3], t: f32, pp: [f32; 3], pt: f32) -> [f32; 3] {
    let l = Periodic::new([pp[0], pp[1], pp[2], pt]);
    each([0, 1, 2], |c| perlin4_ch(&l, p, t, c))
}
