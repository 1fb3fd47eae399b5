//! Colour functions: `blackbody`, `wavelength_color`, `luminance` and the
//! colour-space conversions of `color(space, ...)` / `transformc`.
//!
//! Sources followed (OpenShadingLanguage): `src/liboslexec/opcolor_impl.h`
//! (Planck spectrum, CIE 1931 table, blackbody table and lookup, HSV/HSL/
//! YIQ/xyY conversions) and `src/liboslexec/opcolor.cpp`
//! (`ColorSystem::set_colorspace`: the XYZ->RGB matrix from primaries and
//! white point, the luminance weights, the blackbody table build).
//!
//! The working RGB space is Rec.709 primaries with a D65 white (Cycles'
//! default scene-linear space), as OSL's "Rec709" colour system.
//!
//! `blackbody(T)` is OSL's: below 800 K it is `(1e-6, 0, 0)`; from 800 K to
//! 12000 K it interpolates a 317-entry table of `rgb^(1/5)` at temperatures
//! `800 + 2 i^1.5` and raises the result to the 5th power; above, it
//! integrates Planck's law against the CIE table (81 samples, 5 nm). The
//! values are in OSL's absolute units (4000 K gives about 1.6e6), not
//! normalized. Like OSL 1.15 it evaluates Planck's law in f32 with
//! OpenImageIO's polynomial `fast_expm1` and looks the table up with
//! `fast_cbrt`, reproduced here operation for operation; the table's
//! `x^(1/5)` uses the platform's `powf`. Result: all OSL reference values
//! over 800-12000 K are bit-exact on x86-64 Linux (glibc `powf`); the
//! test's stated tolerance (1e-6 relative) covers a libm that rounds
//! `powf` differently.
//!
//! Invariants: all functions are pure and never panic; the blackbody table
//! and matrices are computed once (lazily, thread-safe) and then only read.

use std::sync::OnceLock;

/// CIE 1931 2-degree colour matching functions, 380..=780 nm every 5 nm
/// (OSL's `cie_colour_match`, from John Walker's specrend.c).
#[rustfmt::skip]
const CIE: [[f32; 3]; 81] = [
    [0.0014,0.0000,0.0065], [0.0022,0.0001,0.0105], [0.0042,0.0001,0.0201],
    [0.0076,0.0002,0.0362], [0.0143,0.0004,0.0679], [0.0232,0.0006,0.1102],
    [0.0435,0.0012,0.2074], [0.0776,0.0022,0.3713], [0.1344,0.0040,0.6456],
    [0.2148,0.0073,1.0391], [0.2839,0.0116,1.3856], [0.3285,0.0168,1.6230],
    [0.3483,0.0230,1.7471], [0.3481,0.0298,1.7826], [0.3362,0.0380,1.7721],
    [0.3187,0.0480,1.7441], [0.2908,0.0600,1.6692], [0.2511,0.0739,1.5281],
    [0.1954,0.0910,1.2876], [0.1421,0.1126,1.0419], [0.0956,0.1390,0.8130],
    [0.0580,0.1693,0.6162], [0.0320,0.2080,0.4652], [0.0147,0.2586,0.3533],
    [0.0049,0.3230,0.2720], [0.0024,0.4073,0.2123], [0.0093,0.5030,0.1582],
    [0.0291,0.6082,0.1117], [0.0633,0.7100,0.0782], [0.1096,0.7932,0.0573],
    [0.1655,0.8620,0.0422], [0.2257,0.9149,0.0298], [0.2904,0.9540,0.0203],
    [0.3597,0.9803,0.0134], [0.4334,0.9950,0.0087], [0.5121,1.0000,0.0057],
    [0.5945,0.9950,0.0039], [0.6784,0.9786,0.0027], [0.7621,0.9520,0.0021],
    [0.8425,0.9154,0.0018], [0.9163,0.8700,0.0017], [0.9786,0.8163,0.0014],
    [1.0263,0.7570,0.0011], [1.0567,0.6949,0.0010], [1.0622,0.6310,0.0008],
    [1.0456,0.5668,0.0006], [1.0026,0.5030,0.0003], [0.9384,0.4412,0.0002],
    [0.8544,0.3810,0.0002], [0.7514,0.3210,0.0001], [0.6424,0.2650,0.0000],
    [0.5419,0.2170,0.0000], [0.4479,0.1750,0.0000], [0.3608,0.1382,0.0000],
    [0.2835,0.1070,0.0000], [0.2187,0.0816,0.0000], [0.1649,0.0610,0.0000],
    [0.1212,0.0446,0.0000], [0.0874,0.0320,0.0000], [0.0636,0.0232,0.0000],
    [0.0468,0.0170,0.0000], [0.0329,0.0119,0.0000], [0.0227,0.0082,0.0000],
    [0.0158,0.0057,0.0000], [0.0114,0.0041,0.0000], [0.0081,0.0029,0.0000],
    [0.0058,0.0021,0.0000], [0.0041,0.0015,0.0000], [0.0029,0.0010,0.0000],
    [0.0020,0.0007,0.0000], [0.0014,0.0005,0.0000], [0.0010,0.0004,0.0000],
    [0.0007,0.0002,0.0000], [0.0005,0.0002,0.0000], [0.0003,0.0001,0.0000],
    [0.0002,0.0001,0.0000], [0.0002,0.0001,0.0000], [0.0001,0.0000,0.0000],
    [0.0001,0.0000,0.0000], [0.0001,0.0000,0.0000], [0.0000,0.0000,0.0000],
];

const BB_DRAPER: f32 = 800.0;
const BB_MAX_TABLE_RANGE: f32 = 12000.0;
const BB_TABLE_SPACING: f32 = 2.0;
/// Entries `i = 0..=316`: the first `i` with `800 + 2 i^1.5 > 12000` is
/// 316, and OSL's build loop includes it.
const BB_TABLE_SIZE: usize = 317;

struct ColorSystem {
    /// Row-vector matrices (`rgb = xyz * M`), as Imath's `Matrix33`.
    xyz_to_rgb: [[f32; 3]; 3],
    rgb_to_xyz: [[f32; 3]; 3],
    luminance: [f32; 3],
    blackbody: [[f32; 3]; BB_TABLE_SIZE],
}

fn cross_pair(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - b[1] * a[2], b[0] * a[2] - a[0] * b[2], a[0] * b[1] - b[0] * a[1]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Row vector times matrix, Imath's order: `x*m00 + y*m10 + z*m20`.
#[inline]
fn vec_mat(v: [f32; 3], m: &[[f32; 3]; 3]) -> [f32; 3] {
    [0, 1, 2].map(|j| v[0] * m[0][j] + v[1] * m[1][j] + v[2] * m[2][j])
}

/// 3x3 inverse by cofactors; the zero matrix for a singular input (never
/// the case for the fixed Rec.709 matrix).
fn inverse3(m: &[[f32; 3]; 3]) -> [[f32; 3]; 3] {
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
    if det == 0.0 || !det.is_finite() {
        return [[0.0; 3]; 3];
    }
    adj.map(|row| row.map(|v| v / det))
}

/// OSL's `bb_spectrum`: Planck's law, emittance per unit wavelength at
/// `wavelength_nm` for temperature `t` (computed in f32 as OSL 1.15 does).
fn planck(t: f32, wavelength_nm: f32) -> f32 {
    let wlm = wavelength_nm * 1e-9;
    const C1: f32 = 3.74183e-16; // 2*pi*h*c^2, W*m^2
    const C2: f32 = 1.4388e-2; // h*c/k, m*K
    let wlm2 = wlm * wlm;
    let wlm5 = wlm2 * wlm2 * wlm;
    (C1 * (1.0 / wlm5)) / fast_expm1(C2 / (wlm * t))
}

/// OIIO `madd` as OSL's CPU build compiles it: a separate multiply and add
/// (no fused multiply-add; with FMA one of the 7 reference values differs
/// in its last bit).
#[inline]
fn madd(a: f32, b: f32, c: f32) -> f32 {
    a * b + c
}

/// OpenImageIO `fast_exp2`: range reduction plus a degree-5 polynomial,
/// the exponent added into the float's bits (max 232 ulp from exp2).
#[allow(clippy::excessive_precision)] // OIIO's literal coefficients, verbatim
fn fast_exp2(xval: f32) -> f32 {
    let mut x = xval.clamp(-126.0, 126.0);
    let m = x as i32;
    x -= m as f32;
    x = 1.0 - (1.0 - x);
    let mut r = 1.33336498402e-3f32;
    r = madd(x, r, 9.810352697968e-3);
    r = madd(x, r, 5.551834031939e-2);
    r = madd(x, r, 0.2401793301105);
    r = madd(x, r, 0.693144857883);
    r = madd(x, r, 1.0);
    f32::from_bits(r.to_bits().wrapping_add((m as u32) << 23))
}

/// OpenImageIO `fast_expm1`.
fn fast_expm1(x: f32) -> f32 {
    if x.abs() < 0.03 {
        let y = 1.0 - (1.0 - x);
        madd(0.5, y * y, y).copysign(x)
    } else {
        fast_exp2(x * (1.0 / std::f64::consts::LN_2) as f32) - 1.0
    }
}

/// OpenImageIO `fast_cbrt`.
#[allow(clippy::excessive_precision)] // OIIO's literal constant, verbatim
fn fast_cbrt(x: f32) -> f32 {
    let x0 = x.abs();
    let mut a = f32::from_bits((0x2a5137a0i32.wrapping_add(x0.to_bits() as i32 / 3)) as u32);
    a = 0.333333333 * (2.0 * a + x0 / (a * a));
    a = 0.333333333 * (2.0 * a + x0 / (a * a));
    if x0 == 0.0 {
        a = 0.0;
    }
    a.copysign(x)
}

fn spectrum_to_xyz(t: f32) -> [f32; 3] {
    let (mut x, mut y, mut z) = (0.0f32, 0.0f32, 0.0f32);
    let dlambda = 5.0f32 * 1e-9;
    for (i, cmf) in CIE.iter().enumerate() {
        let lambda = 380.0 + 5.0 * i as f32;
        let me = planck(t, lambda) * dlambda;
        x += me * cmf[0];
        y += me * cmf[1];
        z += me * cmf[2];
    }
    [x, y, z]
}

fn clamp_zero(c: [f32; 3]) -> [f32; 3] {
    // `!(v >= 0)` would also zero NaN; OSL's `v < 0` keeps NaN. Keep OSL's.
    c.map(|v| if v < 0.0 { 0.0 } else { v })
}

fn bb_table_map(i: f32) -> f32 {
    let is = i.sqrt();
    is * is * is * BB_TABLE_SPACING + BB_DRAPER
}

fn bb_table_unmap(t: f32) -> f32 {
    let ic = fast_cbrt((t - BB_DRAPER) / BB_TABLE_SPACING);
    ic * ic
}

impl ColorSystem {
    /// opcolor.cpp `set_colorspace("Rec709")`.
    fn rec709() -> ColorSystem {
        let chroma = |x: f32, y: f32| [x, y, 1.0 - (x + y)];
        let r = chroma(0.64, 0.33);
        let g = chroma(0.30, 0.60);
        let b = chroma(0.15, 0.06);
        let w = chroma(0.3127, 0.3291);
        let mut cr = cross_pair(g, b);
        let mut cg = cross_pair(b, r);
        let mut cb = cross_pair(r, g);
        let mut ws = [dot(cr, w), dot(cg, w), dot(cb, w)];
        if w[1] != 0.0 {
            let s = 1.0 / w[1];
            ws = ws.map(|v| v * s);
        }
        cr = cr.map(|v| v / ws[0]);
        cg = cg.map(|v| v / ws[1]);
        cb = cb.map(|v| v / ws[2]);
        let xyz_to_rgb = [[cr[0], cg[0], cb[0]], [cr[1], cg[1], cb[1]], [cr[2], cg[2], cb[2]]];
        let rgb_to_xyz = inverse3(&xyz_to_rgb);
        let mut luminance = [rgb_to_xyz[0][1], rgb_to_xyz[1][1], rgb_to_xyz[2][1]];
        let lum2 = 1.0 - luminance[0] - luminance[1];
        if (lum2 - luminance[2]).abs() < 0.001 {
            luminance[2] = lum2;
        }
        let mut cs = ColorSystem { xyz_to_rgb, rgb_to_xyz, luminance, blackbody: [[0.0; 3]; BB_TABLE_SIZE] };
        for i in 0..BB_TABLE_SIZE {
            let t = bb_table_map(i as f32);
            let rgb = cs.compute_blackbody(t);
            cs.blackbody[i] = rgb.map(|v| v.powf(1.0 / 5.0));
        }
        cs
    }

    fn compute_blackbody(&self, t: f32) -> [f32; 3] {
        clamp_zero(vec_mat(spectrum_to_xyz(t), &self.xyz_to_rgb))
    }
}

fn system() -> &'static ColorSystem {
    static CS: OnceLock<ColorSystem> = OnceLock::new();
    CS.get_or_init(ColorSystem::rec709)
}

/// `blackbody(T)`: the colour (scene-linear Rec.709, OSL's absolute units)
/// of a black body at `T` kelvin.
pub fn blackbody(t: f32) -> [f32; 3] {
    let cs = system();
    if t < BB_DRAPER {
        return [1.0e-6, 0.0, 0.0]; // OSL: "very very dim red"
    }
    if t < BB_MAX_TABLE_RANGE {
        let u = bb_table_unmap(t);
        // 0 <= u < 315.6 here, so the index and index+1 are in the table.
        let ti = (u as usize).min(BB_TABLE_SIZE - 2);
        let rem = u - ti as f32;
        let (a, b) = (cs.blackbody[ti], cs.blackbody[ti + 1]);
        let rgb = [0, 1, 2].map(|c| a[c] * (1.0 - rem) + b[c] * rem);
        return rgb.map(|v| {
            let v2 = v * v;
            v2 * v2 * v
        });
    }
    // Above the table (and for NaN, which fails both comparisons above).
    cs.compute_blackbody(t)
}

/// `luminance(c)`: Rec.709 luminance, weights from the Rec.709 RGB->XYZ
/// matrix's Y column as OSL derives them from its chromaticities (white
/// y = 0.3291): 0.2125073, 0.7153500, 0.0721427.
pub fn luminance(c: [f32; 3]) -> f32 {
    let w = system().luminance;
    c[0] * w[0] + c[1] * w[1] + c[2] * w[2]
}

/// The luminance weights used by [`luminance`].
pub fn luminance_weights() -> [f32; 3] {
    system().luminance
}

/// `wavelength_color(lambda_nm)`: the RGB colour of monochromatic light,
/// OSL's empirical scale 1/2.52, negative components clamped to 0; zero
/// outside 380..780 nm.
pub fn wavelength_color(lambda_nm: f32) -> [f32; 3] {
    let ii = (lambda_nm - 380.0) / 5.0;
    // OSL truncates toward zero and rejects `i < 0 || i >= 80`, so
    // -1 < ii < 0 (378-380 nm) extrapolates from the first interval, as in
    // OSL. NaN is rejected too (black).
    if !(ii > -1.0 && ii < 80.0) {
        return [0.0; 3];
    }
    let i = ii.trunc() as usize;
    let rem = ii - i as f32;
    let (a, b) = (CIE[i], CIE[i + 1]);
    let xyz = [0, 1, 2].map(|c| a[c] * (1.0 - rem) + b[c] * rem);
    let rgb = vec_mat(xyz, &system().xyz_to_rgb);
    const SCALE: f32 = (1.0 / 2.52) as f32;
    clamp_zero(rgb.map(|v| v * SCALE))
}

/// XYZ to (Rec.709) RGB.
pub fn xyz_to_rgb(xyz: [f32; 3]) -> [f32; 3] {
    vec_mat(xyz, &system().xyz_to_rgb)
}

/// (Rec.709) RGB to XYZ.
pub fn rgb_to_xyz(rgb: [f32; 3]) -> [f32; 3] {
    vec_mat(rgb, &system().rgb_to_xyz)
}

/// OSL `hsv_to_rgb` (Foley & van Dam); hue wraps, saturation < 1e-4 is grey.
pub fn hsv_to_rgb(hsv: [f32; 3]) -> [f32; 3] {
    let [h, s, v] = hsv;
    if s < 0.0001 {
        return [v, v, v];
    }
    let h = 6.0 * (h - h.floor());
    let hi = h.floor() as i32;
    let f = h - hi as f32;
    let p = v * (1.0 - s);
    let q = v * (1.0 - s * f);
    let t = v * (1.0 - s * (1.0 - f));
    match hi {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    }
}

/// OSL `rgb_to_hsv` (OSL 1.15's form with the 1/6 folded into constants).
pub fn rgb_to_hsv(rgb: [f32; 3]) -> [f32; 3] {
    let [r, g, b] = rgb;
    let mincomp = r.min(g.min(b));
    let maxcomp = r.max(g.max(b));
    let delta = maxcomp - mincomp;
    let v = maxcomp;
    let s = if maxcomp > 0.0 { delta / maxcomp } else { 0.0 };
    let mut h = 0.0;
    if s > 0.0 {
        let (k, x, y) = if r >= maxcomp {
            (0.0 / 6.0, g, b)
        } else if g >= maxcomp {
            (2.0 / 6.0, b, r)
        } else {
            (4.0 / 6.0, r, g)
        };
        h = k + (x - y) / (6.0 * delta);
        if h < 0.0 {
            h += 1.0;
        }
    }
    [h, s, v]
}

/// OSL `hsl_to_rgb` (through HSV).
pub fn hsl_to_rgb(hsl: [f32; 3]) -> [f32; 3] {
    let [h, s, l] = hsl;
    let v = if l <= 0.5 { l * (1.0 + s) } else { l * (1.0 - s) + s };
    if v <= 0.0 {
        return [0.0; 3];
    }
    let min = 2.0 * l - v;
    hsv_to_rgb([h, (v - min) / v, v])
}

/// OSL `rgb_to_hsl`.
pub fn rgb_to_hsl(rgb: [f32; 3]) -> [f32; 3] {
    let minval = rgb[0].min(rgb[1].min(rgb[2]));
    let hsv = rgb_to_hsv(rgb);
    let maxval = hsv[2];
    let h = hsv[0];
    let l = (minval + maxval) / 2.0;
    let s = if minval == maxval {
        0.0
    } else {
        let divisor = if l <= 0.5 { maxval + minval } else { 2.0 - maxval - minval };
        (maxval - minval) / divisor
    };
    [h, s, l]
}

const YIQ_TO_RGB: [[f32; 3]; 3] =
    [[1.0000, 1.0000, 1.0000], [0.9557, -0.2716, -1.1082], [0.6199, -0.6469, 1.7051]];
const RGB_TO_YIQ: [[f32; 3]; 3] = [[0.299, 0.596, 0.212], [0.587, -0.275, -0.523], [0.114, -0.321, 0.311]];

/// OSL `YIQ_to_rgb`.
pub fn yiq_to_rgb(yiq: [f32; 3]) -> [f32; 3] {
    vec_mat(yiq, &YIQ_TO_RGB)
}

/// OSL `rgb_to_YIQ`.
pub fn rgb_to_yiq(rgb: [f32; 3]) -> [f32; 3] {
    vec_mat(rgb, &RGB_TO_YIQ)
}

/// OSL `XYZ_to_xyY`; black (X+Y+Z < 1e-6) gives x = y = 0.
pub fn xyz_to_xyy(xyz: [f32; 3]) -> [f32; 3] {
    let n = xyz[0] + xyz[1] + xyz[2];
    let n_inv = if n >= 1.0e-6 { 1.0 / n } else { 0.0 };
    [xyz[0] * n_inv, xyz[1] * n_inv, xyz[1]]
}

/// OSL `xyY_to_XYZ`; y <= 1e-6 gives X = Z = 0.
pub fn xyy_to_xyz(xyy: [f32; 3]) -> [f32; 3] {
    let y = xyy[2];
    let y_y = if xyy[1] > 1.0e-6 { y / xyy[1] } else { 0.0 };
    [y_y * xyy[0], y, y_y * (1.0 - xyy[0] - xyy[1])]
}

/// OSL `sRGB_to_linear` (opcolor_impl.h): the sRGB transfer curve.
pub fn srgb_to_linear(c: [f32; 3]) -> [f32; 3] {
    c.map(
        |x| {
            if x <= 0.04045 { x * (1.0 / 12.92) } else { super::math::pow((x + 0.055) * (1.0 / 1.055), 2.4) }
        },
    )
}

/// OSL `linear_to_sRGB` (opcolor_impl.h).
pub fn linear_to_srgb(c: [f32; 3]) -> [f32; 3] {
    c.map(|x| if x <= 0.0031308 { 12.92 * x } else { 1.055 * super::math::pow(x, 1.0 / 2.4) - 0.055 })
}

/// The colour spaces `color(space, ...)` and `transformc` accept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ColorSpace {
    /// "rgb", "RGB", "linear" and the renderer's own space name.
    Rgb,
    /// "sRGB": Rec.709 primaries with the sRGB transfer curve (OSL 1.15).
    Srgb,
    Hsv,
    Hsl,
    Yiq,
    Xyz,
    XyY,
}

impl ColorSpace {
    /// The space named `name`, or `None` (OSL would then ask OCIO; Nimbus
    /// has no OCIO, so the checker or interpreter reports an error).
    pub fn from_name(name: &str) -> Option<ColorSpace> {
        Some(match name {
            "rgb" | "RGB" | "linear" | "Rec709" | "scene_linear" => ColorSpace::Rgb,
            "sRGB" => ColorSpace::Srgb,
            "hsv" => ColorSpace::Hsv,
            "hsl" => ColorSpace::Hsl,
            "YIQ" => ColorSpace::Yiq,
            "XYZ" => ColorSpace::Xyz,
            "xyY" => ColorSpace::XyY,
            _ => return None,
        })
    }
}

/// A colour in `space` converted to RGB (`color(space, a, b, c)`).
pub fn to_rgb(space: ColorSpace, c: [f32; 3]) -> [f32; 3] {
    match space {
        ColorSpace::Rgb => c,
        ColorSpace::Srgb => srgb_to_linear(c),
        ColorSpace::Hsv => hsv_to_rgb(c),
        ColorSpace::Hsl => hsl_to_rgb(c),
        ColorSpace::Yiq => yiq_to_rgb(c),
        ColorSpace::Xyz => xyz_to_rgb(c),
        ColorSpace::XyY => xyz_to_rgb(xyy_to_xyz(c)),
    }
}

/// An RGB colour converted to `space`.
pub fn from_rgb(space: ColorSpace, c: [f32; 3]) -> [f32; 3] {
    match space {
        ColorSpace::Rgb => c,
        ColorSpace::Srgb => linear_to_srgb(c),
        ColorSpace::Hsv => rgb_to_hsv(c),
        ColorSpace::Hsl => rgb_to_hsl(c),
        ColorSpace::Yiq => rgb_to_yiq(c),
        ColorSpace::Xyz => rgb_to_xyz(c),
        ColorSpace::XyY => xyz_to_xyy(rgb_to_xyz(c)),
    }
}

/// `transformc(from, to, c)`: through RGB, as OSL does.
pub fn transformc(from: ColorSpace, to: ColorSpace, c: [f32; 3]) -> [f32; 3] {
    from_rgb(to, to_rgb(from, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The OIIO approximations stay close to the exact functions (OIIO
    /// documents 232 ulp for exp2 and 12 ulp for cbrt; we check a looser
    /// relative bound that still catches a wrong constant or bit shift).
    #[test]
    fn fast_approximations_are_accurate() {
        let mut x = -60.0f32;
        while x < 60.0 {
            let (f, e) = (fast_expm1(x), x.exp_m1());
            // Below |x| = 0.03 OIIO uses y + y^2/2 with y = 1 - (1 - x):
            // off by about |x|^3/6 plus the rounding of 1 - x (6e-8).
            let tol = if x.abs() < 0.03 { x.abs().powi(3) / 6.0 * 1.05 + 6e-8 } else { 3e-5 * e.abs() };
            assert!((f - e).abs() <= tol, "expm1({x}): {f} vs {e}");
            x += 0.0137;
        }
        for v in [1e-30f32, 1e-5, 0.5, 1.0, 27.0, 5600.0, 1e30] {
            let (f, e) = (fast_cbrt(v), v.cbrt());
            assert!((f - e).abs() <= 2e-6 * e, "cbrt({v}): {f} vs {e}");
            assert_eq!(fast_cbrt(-v), -f);
        }
        assert_eq!(fast_cbrt(0.0), 0.0);
    }
}
