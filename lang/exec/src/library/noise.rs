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

pub mod deriv;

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
// Bob Jenkins' lookup3 mixing (OpenImageIO `hash.h`, `bjhash::bjmix/bjfinal`).

#[inline(always)]
fn bjmix(a: &mut u32, b: &mut u32, c: &mut u32) {
    *a = a.wrapping_sub(*c);
    *a ^= c.rotate_left(4);
    *c = c.wrapping_add(*b);
    *b = b.wrapping_sub(*a);
    *b ^= a.rotate_left(6);
    *a = a.wrapping_add(*c);
    *c = c.wrapping_sub(*b);
    *c ^= b.rotate_left(8);
    *b = b.wrapping_add(*a);
    *a = a.wrapping_sub(*c);
    *a ^= c.rotate_left(16);
    *c = c.wrapping_add(*b);
    *b = b.wrapping_sub(*a);
    *b ^= a.rotate_left(19);
    *a = a.wrapping_add(*c);
    *c = c.wrapping_sub(*b);
    *c ^= b.rotate_left(4);
    *b = b.wrapping_add(*a);
}

#[inline(always)]
fn bjfinal(mut a: u32, mut b: u32, mut c: u32) -> u32 {
    c ^= b;
    c = c.wrapping_sub(b.rotate_left(14));
    a ^= c;
    a = a.wrapping_sub(c.rotate_left(11));
    b ^= a;
    b = b.wrapping_sub(a.rotate_left(25));
    c ^= b;
    c = c.wrapping_sub(b.rotate_left(16));
    a ^= c;
    a = a.wrapping_sub(c.rotate_left(4));
    b ^= a;
    b = b.wrapping_sub(a.rotate_left(14));
    c ^= b;
    c = c.wrapping_sub(b.rotate_left(24));
    c
}

/// lookup3's initial value for a key of `len` words.
#[inline(always)]
const fn start(len: u32) -> u32 {
    0xdead_beef_u32.wrapping_add(len << 2).wrapping_add(13)
}

/// oslnoise.h `inthash` of 1 to 5 keys: lookup3 `hashword`. Keys go in
/// three at a time, with a `bjmix` between groups; the last 1-3 keys are
/// added to `c`, `b`, `a` (lookup3's fall-through switch) before `bjfinal`.
/// Inlined with a constant key count, the loop unrolls to OSL's
/// hand-unrolled sequence.
#[inline(always)]
fn inthash(keys: &[u32]) -> u32 {
    let s = start(keys.len() as u32);
    let (mut a, mut b, mut c) = (s, s, s);
    let mut rest = keys;
    while rest.len() > 3 {
        a = a.wrapping_add(rest[0]);
        b = b.wrapping_add(rest[1]);
        c = c.wrapping_add(rest[2]);
        bjmix(&mut a, &mut b, &mut c);
        rest = &rest[3..];
    }
    if let Some(&k) = rest.get(2) {
        c = c.wrapping_add(k);
    }
    if let Some(&k) = rest.get(1) {
        b = b.wrapping_add(k);
    }
    bjfinal(a.wrapping_add(rest[0]), b, c)
}

/// `inthash(keys ++ [l])` for every `l` of `lasts`, mixing the shared
/// groups once: the last key always falls in lookup3's final group (1 to 3
/// keys), so every full group before it is common to all of them.
#[inline(always)]
fn inthash_last<const M: usize>(keys: &[u32], lasts: [u32; M]) -> [u32; M] {
    let s = start(keys.len() as u32 + 1);
    let (mut a, mut b, mut c) = (s, s, s);
    let mut rest = keys;
    while rest.len() >= 3 {
        a = a.wrapping_add(rest[0]);
        b = b.wrapping_add(rest[1]);
        c = c.wrapping_add(rest[2]);
        bjmix(&mut a, &mut b, &mut c);
        rest = &rest[3..];
    }
    // The final group: the rest (0 to 2 keys), then `l`.
    let n = rest.len();
    let (r0, r1) = (rest.first().copied().unwrap_or(0), rest.get(1).copied().unwrap_or(0));
    // A loop rather than `each`: LLVM kept a closure holding `bjfinal` out
    // of line (15% of a Worley-heavy shader's time).
    let mut out = [0u32; M];
    for (o, &l) in out.iter_mut().zip(&lasts) {
        *o = match n {
            0 => bjfinal(a.wrapping_add(l), b, c),
            1 => bjfinal(a.wrapping_add(r0), b.wrapping_add(l), c),
            _ => bjfinal(a.wrapping_add(r0), b.wrapping_add(r1), c.wrapping_add(l)),
        };
    }
    out
}

/// `a.map(f)` as a plain loop. `[T; N]::map` goes through core's
/// `try_map`, which LLVM did not inline around the closures here once
/// hashing made them large (profiled: a third of `perlin4`'s time in
/// non-inlined `try_map` calls, and a `memmove` per hash).
#[inline(always)]
fn each<const N: usize, T: Copy, U: Copy + Default>(a: [T; N], f: impl Fn(T) -> U) -> [U; N] {
    let mut out = [U::default(); N];
    for i in 0..N {
        out[i] = f(a[i]);
    }
    out
}

/// oslnoise.h `bits_to_01`: the u32 is first rounded to float, then scaled
/// by the float nearest 1/(2^32-1), so the result is in [0, 1].
#[inline(always)]
fn bits_to_01(bits: u32) -> f32 {
    const FACTOR: f32 = (1.0f64 / u32::MAX as f64) as f32;
    bits as f32 * FACTOR
}

/// OpenImageIO `ifloor`: `(int)floorf(x)`. Rust's saturating cast makes
/// out-of-range and NaN inputs well defined (C leaves them undefined).
/// Computed from the truncating cast, not `f32::floor`: on baseline x86-64
/// (no SSE4.1) `floor` is a library call, 7% of a noise-heavy shader's
/// time. Equal to `x.floor() as i32` for every input, NaN and the
/// saturated ends included (a test sweeps them).
#[inline(always)]
fn ifloor(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x { i.saturating_sub(1) } else { i }
}

#[inline(always)]
fn floorfrac(x: f32) -> (i32, f32) {
    let i = ifloor(x);
    (i, x - i as f32)
}

// ---------------------------------------------------------------------------
// Cell and hash noise (oslnoise.h `CellNoise`, `HashNoise`).

#[inline(always)]
fn cell_key(x: f32) -> u32 {
    ifloor(x) as u32
}

#[inline(always)]
fn hash_key(x: f32) -> u32 {
    x.to_bits()
}

/// oslnoise.h `inthashVec`: the keys hashed with one more key, the seed
/// 0, 1 or 2, per channel. (OSL unrolls the 3-key case as one `bjmix` and
/// three `bjfinal`s with the seed added to `a`; that equals this.)
#[inline(always)]
fn hashvec(keys: &[u32]) -> [f32; 3] {
    each(inthash_last(keys, [0, 1, 2]), bits_to_01)
}

/// `(p, t)` as the four coordinates of 4-D cell and hash noise.
#[inline(always)]
pub fn xyzt(p: [f32; 3], t: f32) -> [f32; 4] {
    [p[0], p[1], p[2], t]
}

/// `cellnoise` of 1 to 4 coordinates (`x`; `x, y`; `p`; `p, t` as
/// [`xyzt`] orders them): constant on each unit cell, in [0, 1].
#[inline]
pub fn cell<const N: usize>(x: [f32; N]) -> f32 {
    bits_to_01(inthash(&each(x, cell_key)))
}
/// Triple-valued `cellnoise` of 1 to 4 coordinates.
#[inline]
pub fn vcell<const N: usize>(x: [f32; N]) -> [f32; 3] {
    hashvec(&each(x, cell_key))
}
/// `hashnoise` of 1 to 4 coordinates: an uncorrelated hash of the floats'
/// bits, in [0, 1].
#[inline]
pub fn hash<const N: usize>(x: [f32; N]) -> f32 {
    bits_to_01(inthash(&each(x, hash_key)))
}
/// Triple-valued `hashnoise` of 1 to 4 coordinates.
#[inline]
pub fn vhash<const N: usize>(x: [f32; N]) -> [f32; 3] {
    hashvec(&each(x, hash_key))
}

/// OSL `int hash(int)` (oslnoise.h `inthashi`): lookup3 of the int's bits.
#[inline]
pub fn hash_int(x: i32) -> i32 {
    inthash(&[x as u32]) as i32
}
/// OSL `int hash(...)` of 1 to 4 float coordinates (`inthashf`): lookup3
/// of the floats' bits.
#[inline]
pub fn hash_int_f<const N: usize>(x: [f32; N]) -> i32 {
    inthash(&each(x, hash_key)) as i32
}

/// oslnoise.h `PeriodicAdaptionOf::wrap`: `s - p*floor(s/p)` with
/// `p = max(floor(period), 1)`.
#[inline(always)]
fn wrap(s: f32, period: f32) -> f32 {
    let mut p = period.floor();
    // A NaN period also becomes 1 (C's `p < 1` would keep NaN and poison
    // the result); a defined answer is better than NaN here.
    if p.is_nan() || p < 1.0 {
        p = 1.0;
    }
    s - p * (s / p).floor()
}

/// [`wrap`] per coordinate.
#[inline(always)]
fn wrap_each<const N: usize>(s: [f32; N], periods: [f32; N]) -> [f32; N] {
    std::array::from_fn(|i| wrap(s[i], periods[i]))
}

// ---------------------------------------------------------------------------
// Perlin gradient noise (oslnoise.h `perlin`, `grad`, `fade`, `scaleN`).

/// Lattice hash of integer corner coordinates. `Periodic` wraps each
/// coordinate with `imod` first (oslnoise.h `HashScalarPeriodic`).
trait Lattice {
    /// The hash of corner `c` (1 to 4 coordinates).
    fn h<const N: usize>(&self, c: [i32; N]) -> u32;
    /// The hashes of the 4-D corners `(c, w[0])` and `(c, w[1])`.
    fn h_w(&self, c: [i32; 3], w: [i32; 2]) -> [u32; 2];
}

struct Plain;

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

struct Periodic([i32; 4]);

impl Periodic {
    /// oslnoise.h: `m_px = ifloor(px); if (m_px < 1) m_px = 1;`
    fn new(periods: [f32; 4]) -> Periodic {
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
fn imod(a: i32, b: i32) -> u32 {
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
fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// OIIO `lerp`: `v0*(1-x) + v1*x` (not `v0 + x*(v1-v0)`; rounding differs).
#[inline(always)]
fn lerp(v0: f32, v1: f32, x: f32) -> f32 {
    v0 * (1.0 - x) + v1 * x
}

#[inline(always)]
fn negate_if(v: f32, cond: bool) -> f32 {
    if cond { -v } else { v }
}

#[inline(always)]
fn grad1(hash: u32, x: f32) -> f32 {
    let h = hash & 15;
    let g = (1 + (h & 7)) as f32;
    negate_if(g, h & 8 != 0) * x
}

#[inline(always)]
fn grad2(hash: u32, x: f32, y: f32) -> f32 {
    let h = hash & 7;
    let u = if h < 4 { x } else { y };
    let v = 2.0 * if h < 4 { y } else { x };
    negate_if(u, h & 1 != 0) + negate_if(v, h & 2 != 0)
}

#[inline(always)]
fn grad3(hash: u32, x: f32, y: f32, z: f32) -> f32 {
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
fn grad4(hash: u32, x: f32, y: f32, z: f32, w: f32) -> f32 {
    let h = hash & 31;
    let u = if h < 24 { x } else { y };
    let v = if h < 16 { y } else { z };
    let s = if h < 8 { z } else { w };
    negate_if(u, h & 1 != 0) + negate_if(v, h & 2 != 0) + negate_if(s, h & 4 != 0)
}

// Scale factors that bring each dimension's range to about [-1, 1].
const SCALE1: f32 = 0.2500;
const SCALE2: f32 = 0.6616;
const SCALE3: f32 = 0.9820;
const SCALE4: f32 = 0.8344;

/// Byte `channel` of a corner hash: channel 0 of float noise uses the whole
/// hash (only its low bits matter), triple noise uses bytes 0, 1, 2
/// (oslnoise.h `sliceup`).
#[inline(always)]
fn byte(h: u32, channel: u32) -> u32 {
    (h >> (8 * channel)) & 0xFF
}

#[inline]
fn perlin1_ch<L: Lattice>(l: &L, x: f32, ch: u32) -> f32 {
    let (xi, fx) = floorfrac(x);
    let u = fade(fx);
    let r = lerp(grad1(byte(l.h([xi]), ch), fx), grad1(byte(l.h([xi.wrapping_add(1)]), ch), fx - 1.0), u);
    SCALE1 * r
}

#[inline]
fn perlin2_ch<L: Lattice>(l: &L, x: f32, y: f32, ch: u32) -> f32 {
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
fn corners3<L: Lattice>(l: &L, xi: i32, yi: i32, zi: i32, f: [f32; 3], ch: u32) -> ([f32; 4], [f32; 4]) {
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
fn trilerp_simd(g0: [f32; 4], g1: [f32; 4], u: f32, v: f32, w: f32) -> f32 {
    let xy = each([0, 1, 2, 3], |i| lerp(g0[i], g1[i], w));
    let xx0 = lerp(xy[0], xy[1], u);
    let xx2 = lerp(xy[2], xy[3], u);
    lerp(xx0, xx2, v)
}

#[inline]
fn perlin3_ch<L: Lattice>(l: &L, p: [f32; 3], ch: u32) -> f32 {
    let (xi, fx) = floorfrac(p[0]);
    let (yi, fy) = floorfrac(p[1]);
    let (zi, fz) = floorfrac(p[2]);
    let (g0, g1) = corners3(l, xi, yi, zi, [fx, fy, fz], ch);
    SCALE3 * trilerp_simd(g0, g1, fade(fx), fade(fy), fade(fz))
}

#[inline]
fn perlin4_ch<L: Lattice>(l: &L, p: [f32; 3], t: f32, ch: u32) -> f32 {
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

/// OSL's unsigned mapping `0.5 * (n + 1)`.
#[inline(always)]
fn unsigned(n: f32) -> f32 {
    0.5 * (n + 1.0)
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

// ---------------------------------------------------------------------------
// Simplex noise (simplexnoise.cpp).

/// simplexnoise.cpp `scramble`: `bjfinal(v0, v1, v2 ^ 0xdeadbeef)`.
#[inline(always)]
fn scramble(v0: u32, v1: u32, v2: u32) -> u32 {
    bjfinal(v0, v1, v2 ^ 0xdead_beef)
}

const GRAD2LUT: [[f32; 2]; 8] =
    [[-1.0, -1.0], [1.0, 0.0], [-1.0, 0.0], [1.0, 1.0], [-1.0, 1.0], [0.0, -1.0], [0.0, 1.0], [1.0, -1.0]];

// Midpoints of the 12 cube edges plus 4 repeats (simplexnoise.cpp).
const GRAD3LUT: [[f32; 3]; 16] = [
    [1.0, 0.0, 1.0],
    [0.0, 1.0, 1.0],
    [-1.0, 0.0, 1.0],
    [0.0, -1.0, 1.0],
    [1.0, 0.0, -1.0],
    [0.0, 1.0, -1.0],
    [-1.0, 0.0, -1.0],
    [0.0, -1.0, -1.0],
    [1.0, -1.0, 0.0],
    [1.0, 1.0, 0.0],
    [-1.0, 1.0, 0.0],
    [-1.0, -1.0, 0.0],
    [1.0, 0.0, 1.0],
    [-1.0, 0.0, 1.0],
    [0.0, 1.0, -1.0],
    [0.0, -1.0, -1.0],
];

/// The 32 edges of the tesseract, in simplexnoise.cpp's order: index bits
/// 4-3 choose the zero coordinate (x, y, z, w), bits 2-0 the signs of the
/// other three (set bit = negative, most significant first).
const fn grad4lut() -> [[f32; 4]; 32] {
    let mut t = [[0.0f32; 4]; 32];
    let mut i = 0;
    while i < 32 {
        let zero = i / 8;
        let signs = i % 8;
        let mut k = 0; // which of the three non-zero coordinates
        let mut d = 0;
        while d < 4 {
            if d != zero {
                let neg = (signs >> (2 - k)) & 1 == 1;
                t[i][d] = if neg { -1.0 } else { 1.0 };
                k += 1;
            }
            d += 1;
        }
        i += 1;
    }
    t
}
const GRAD4LUT: [[f32; 4]; 32] = grad4lut();

// Simplex traversal table for 4-D (simplexnoise.cpp `simplex[64][4]`).
const SIMPLEX4: [[u8; 4]; 64] = [
    [0, 1, 2, 3],
    [0, 1, 3, 2],
    [0, 0, 0, 0],
    [0, 2, 3, 1],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [1, 2, 3, 0],
    [0, 2, 1, 3],
    [0, 0, 0, 0],
    [0, 3, 1, 2],
    [0, 3, 2, 1],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [1, 3, 2, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [1, 2, 0, 3],
    [0, 0, 0, 0],
    [1, 3, 0, 2],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [2, 3, 0, 1],
    [2, 3, 1, 0],
    [1, 0, 2, 3],
    [1, 0, 3, 2],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [2, 0, 3, 1],
    [0, 0, 0, 0],
    [2, 1, 3, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [2, 0, 1, 3],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [3, 0, 1, 2],
    [3, 0, 2, 1],
    [0, 0, 0, 0],
    [3, 1, 2, 0],
    [2, 1, 0, 3],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [3, 1, 0, 2],
    [0, 0, 0, 0],
    [3, 2, 0, 1],
    [3, 2, 1, 0],
];

#[inline(always)]
fn sgrad1(i: i32, seed: u32) -> f32 {
    let h = scramble(i as u32, seed, 0);
    let g = 1.0 + (h & 7) as f32;
    if h & 8 != 0 { -g } else { g }
}

#[inline(always)]
fn sgrad2(i: i32, j: i32, seed: u32) -> [f32; 2] {
    GRAD2LUT[(scramble(i as u32, j as u32, seed) & 7) as usize]
}

#[inline(always)]
fn sgrad3(i: i32, j: i32, k: i32, seed: u32) -> [f32; 3] {
    let h = scramble(i as u32, j as u32, scramble(k as u32, seed, 0));
    GRAD3LUT[(h & 15) as usize]
}

#[inline(always)]
fn sgrad4(i: i32, j: i32, k: i32, l: i32, seed: u32) -> [f32; 4] {
    let h = scramble(i as u32, j as u32, scramble(k as u32, l as u32, seed));
    GRAD4LUT[(h & 31) as usize]
}

/// simplexnoise.cpp `simplexnoise1` (value only), signed.
pub fn simplex1_seed(x: f32, seed: u32) -> f32 {
    let i0 = ifloor(x);
    let i1 = i0.wrapping_add(1);
    let x0 = x - i0 as f32;
    let x1 = x0 - 1.0;

    let t0 = 1.0 - x0 * x0;
    let t20 = t0 * t0;
    let t40 = t20 * t20;
    let n0 = t40 * sgrad1(i0, seed) * x0;

    let t1 = 1.0 - x1 * x1;
    let t21 = t1 * t1;
    let t41 = t21 * t21;
    let n1 = t41 * sgrad1(i1, seed) * x1;

    0.36 * (n0 + n1)
}

/// simplexnoise.cpp `simplexnoise2` (value only), signed.
pub fn simplex2_seed(x: f32, y: f32, seed: u32) -> f32 {
    #[allow(clippy::excessive_precision)] // OSL's literal digits, verbatim
    const F2: f32 = 0.366025403; // 0.5*(sqrt(3)-1)
    #[allow(clippy::excessive_precision)] // OSL's literal digits, verbatim
    const G2: f32 = 0.211324865; // (3-sqrt(3))/6
    let s = (x + y) * F2;
    let i = ifloor(x + s);
    let j = ifloor(y + s);
    let t = i.wrapping_add(j) as f32 * G2;
    let x0 = x - (i as f32 - t);
    let y0 = y - (j as f32 - t);
    let (i1, j1) = if x0 > y0 { (1, 0) } else { (0, 1) };
    let x1 = x0 - i1 as f32 + G2;
    let y1 = y0 - j1 as f32 + G2;
    let x2 = x0 - 1.0 + 2.0 * G2;
    let y2 = y0 - 1.0 + 2.0 * G2;

    let corner = |t: f32, g: &dyn Fn() -> [f32; 2], x: f32, y: f32| {
        if t >= 0.0 {
            let g = g();
            let t2 = t * t;
            t2 * t2 * (g[0] * x + g[1] * y)
        } else {
            0.0
        }
    };
    let n0 = corner(0.5 - x0 * x0 - y0 * y0, &|| sgrad2(i, j, seed), x0, y0);
    let n1 =
        corner(0.5 - x1 * x1 - y1 * y1, &|| sgrad2(i.wrapping_add(i1), j.wrapping_add(j1), seed), x1, y1);
    let n2 = corner(0.5 - x2 * x2 - y2 * y2, &|| sgrad2(i.wrapping_add(1), j.wrapping_add(1), seed), x2, y2);
    64.0 * (n0 + n1 + n2)
}

/// simplexnoise.cpp `simplexnoise3` (value only), signed.
pub fn simplex3_seed(p: [f32; 3], seed: u32) -> f32 {
    #[allow(clippy::excessive_precision)] // OSL's literal digits, verbatim
    const F3: f32 = 0.333333333;
    #[allow(clippy::excessive_precision)] // OSL's literal digits, verbatim
    const G3: f32 = 0.166666667;
    let [x, y, z] = p;
    let s = (x + y + z) * F3;
    let i = ifloor(x + s);
    let j = ifloor(y + s);
    let k = ifloor(z + s);
    let t = i.wrapping_add(j).wrapping_add(k) as f32 * G3;
    let x0 = x - (i as f32 - t);
    let y0 = y - (j as f32 - t);
    let z0 = z - (k as f32 - t);

    let (o1, o2): ([i32; 3], [i32; 3]) = if x0 >= y0 {
        if y0 >= z0 {
            ([1, 0, 0], [1, 1, 0])
        } else if x0 >= z0 {
            ([1, 0, 0], [1, 0, 1])
        } else {
            ([0, 0, 1], [1, 0, 1])
        }
    } else if y0 < z0 {
        ([0, 0, 1], [0, 1, 1])
    } else if x0 < z0 {
        ([0, 1, 0], [0, 1, 1])
    } else {
        ([0, 1, 0], [1, 1, 0])
    };

    let d0 = [x0, y0, z0];
    let d1 = each([0, 1, 2], |a| d0[a] - o1[a] as f32 + G3);
    let d2 = each([0, 1, 2], |a| d0[a] - o2[a] as f32 + 2.0 * G3);
    let d3 = each([0, 1, 2], |a| d0[a] - 1.0 + 3.0 * G3);

    let corner = |d: [f32; 3], o: [i32; 3]| {
        let t = 0.5 - d[0] * d[0] - d[1] * d[1] - d[2] * d[2];
        if t >= 0.0 {
            let g = sgrad3(i.wrapping_add(o[0]), j.wrapping_add(o[1]), k.wrapping_add(o[2]), seed);
            let t2 = t * t;
            t2 * t2 * (g[0] * d[0] + g[1] * d[1] + g[2] * d[2])
        } else {
            0.0
        }
    };
    let n0 = corner(d0, [0, 0, 0]);
    let n1 = corner(d1, o1);
    let n2 = corner(d2, o2);
    let n3 = corner(d3, [1, 1, 1]);
    68.0 * (n0 + n1 + n2 + n3)
}

/// simplexnoise.cpp `simplexnoise4` (value only), signed.
pub fn simplex4_seed(p: [f32; 3], w: f32, seed: u32) -> f32 {
    #[allow(clippy::excessive_precision)] // OSL's literal digits, verbatim
    const F4: f32 = 0.309016994; // (sqrt(5)-1)/4
    #[allow(clippy::excessive_precision)] // OSL's literal digits, verbatim
    const G4: f32 = 0.138196601; // (5-sqrt(5))/20
    let [x, y, z] = p;
    let s = (x + y + z + w) * F4;
    let i = ifloor(x + s);
    let j = ifloor(y + s);
    let k = ifloor(z + s);
    let l = ifloor(w + s);
    let t = i.wrapping_add(j).wrapping_add(k).wrapping_add(l) as f32 * G4;
    let d0 = [x - (i as f32 - t), y - (j as f32 - t), z - (k as f32 - t), w - (l as f32 - t)];
    let [x0, y0, z0, w0] = d0;
    let c = ((x0 > y0) as usize) << 5
        | ((x0 > z0) as usize) << 4
        | ((y0 > z0) as usize) << 3
        | ((x0 > w0) as usize) << 2
        | ((y0 > w0) as usize) << 1
        | (z0 > w0) as usize;
    let sc = SIMPLEX4[c];
    let o1 = each(sc, |v| (v >= 3) as i32);
    let o2 = each(sc, |v| (v >= 2) as i32);
    let o3 = each(sc, |v| (v >= 1) as i32);
    let d1 = each([0, 1, 2, 3], |a| d0[a] - o1[a] as f32 + G4);
    let d2 = each([0, 1, 2, 3], |a| d0[a] - o2[a] as f32 + 2.0 * G4);
    let d3 = each([0, 1, 2, 3], |a| d0[a] - o3[a] as f32 + 3.0 * G4);
    let d4 = each([0, 1, 2, 3], |a| d0[a] - 1.0 + 4.0 * G4);

    let corner = |d: [f32; 4], o: [i32; 4]| {
        let t = 0.5 - d[0] * d[0] - d[1] * d[1] - d[2] * d[2] - d[3] * d[3];
        if t >= 0.0 {
            let t2 = t * t;
            let t4 = t2 * t2;
            let g = sgrad4(
                i.wrapping_add(o[0]),
                j.wrapping_add(o[1]),
                k.wrapping_add(o[2]),
                l.wrapping_add(o[3]),
                seed,
            );
            t4 * (g[0] * d[0] + g[1] * d[1] + g[2] * d[2] + g[3] * d[3])
        } else {
            0.0
        }
    };
    let n0 = corner(d0, [0; 4]);
    let n1 = corner(d1, o1);
    let n2 = corner(d2, o2);
    let n3 = corner(d3, o3);
    let n4 = corner(d4, [1; 4]);
    54.0 * (n0 + n1 + n2 + n3 + n4)
}

/// Signed simplex noise `noise("simplex", x)`.
#[inline]
pub fn simplex1(x: f32) -> f32 {
    simplex1_seed(x, 0)
}
/// Signed simplex noise of `(x, y)`.
#[inline]
pub fn simplex2(x: f32, y: f32) -> f32 {
    simplex2_seed(x, y, 0)
}
/// Signed simplex noise of `p`.
#[inline]
pub fn simplex3(p: [f32; 3]) -> f32 {
    simplex3_seed(p, 0)
}
/// Signed simplex noise of `(p, t)`.
#[inline]
pub fn simplex4(p: [f32; 3], t: f32) -> f32 {
    simplex4_seed(p, t, 0)
}
/// Triple-valued signed simplex noise of `x` (seeds 0, 1, 2).
#[inline]
pub fn vsimplex1(x: f32) -> [f32; 3] {
    each([0, 1, 2], |s| simplex1_seed(x, s))
}
/// Triple-valued signed simplex noise of `(x, y)`.
#[inline]
pub fn vsimplex2(x: f32, y: f32) -> [f32; 3] {
    each([0, 1, 2], |s| simplex2_seed(x, y, s))
}
/// Triple-valued signed simplex noise of `p`.
#[inline]
pub fn vsimplex3(p: [f32; 3]) -> [f32; 3] {
    each([0, 1, 2], |s| simplex3_seed(p, s))
}
/// Triple-valued signed simplex noise of `(p, t)`.
#[inline]
pub fn vsimplex4(p: [f32; 3], t: f32) -> [f32; 3] {
    each([0, 1, 2], |s| simplex4_seed(p, t, s))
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
    use super::*;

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
