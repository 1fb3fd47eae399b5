//! Simplex noise (simplexnoise.cpp).
//! Float and triple results (seeds 0, 1, 2), 1-4 D.

use super::hash::*;

/// simplexnoise.cpp `scramble`: `bjfinal(v0, v1, v2 ^ 0xdeadbeef)`.
#[inline(always)]
pub(super) fn scramble(v0: u32, v1: u32, v2: u32) -> u32 {
    bjfinal(v0, v1, v2 ^ 0xdead_beef)
}

pub(super) const GRAD2LUT: [[f32; 2]; 8] =
    [[-1.0, -1.0], [1.0, 0.0], [-1.0, 0.0], [1.0, 1.0], [-1.0, 1.0], [0.0, -1.0], [0.0, 1.0], [1.0, -1.0]];

// Midpoints of the 12 cube edges plus 4 repeats (simplexnoise.cpp).
pub(super) const GRAD3LUT: [[f32; 3]; 16] = [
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
pub(super) const fn grad4lut() -> [[f32; 4]; 32] {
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
pub(super) const GRAD4LUT: [[f32; 4]; 32] = grad4lut();

// Simplex traversal table for 4-D (simplexnoise.cpp `simplex[64][4]`).
pub(super) const SIMPLEX4: [[u8; 4]; 64] = [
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
pub(super) fn sgrad1(i: i32, seed: u32) -> f32 {
    let h = scramble(i as u32, seed, 0);
    let g = 1.0 + (h & 7) as f32;
    if h & 8 != 0 { -g } else { g }
}

#[inline(always)]
pub(super) fn sgrad2(i: i32, j: i32, seed: u32) -> [f32; 2] {
    GRAD2LUT[(scramble(i as u32, j as u32, seed) & 7) as usize]
}

#[inline(always)]
pub(super) fn sgrad3(i: i32, j: i32, k: i32, seed: u32) -> [f32; 3] {
    let h = scramble(i as u32, j as u32, scramble(k as u32, seed, 0));
    GRAD3LUT[(h & 15) as usize]
}

#[inline(always)]
pub(super) fn sgrad4(i: i32, j: i32, k: i32, l: i32, seed: u32) -> [f32; 4] {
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
