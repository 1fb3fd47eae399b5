//! Colour functions: analytic values, round trips, and blackbody properties
//! (OSL's own blackbody values are checked in `library_osl_values.rs`).

use nimbus_lang_exec::library::color::{self, ColorSpace};

fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
}

#[test]
fn luminance_uses_rec709_weights() {
    let w = color::luminance_weights();
    // OSL derives the weights from the Rec.709 primaries and its D65 white
    // (0.3127, 0.3291); solved exactly in rationals that gives
    // 0.2125073, 0.7153500, 0.0721427 (not the 0.2126/0.7152/0.0722 of
    // white y = 0.3290).
    assert!(close(w, [0.2125073, 0.71535, 0.0721427], 2e-6), "{w:?}");
    assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-6);
    assert!((color::luminance([1.0, 1.0, 1.0]) - 1.0).abs() < 1e-6);
    assert_eq!(color::luminance([0.0; 3]), 0.0);
}

#[test]
fn xyz_matrices_are_rec709_d65() {
    // RGB white maps to the D65 white point with Y = 1.
    let white = color::rgb_to_xyz([1.0, 1.0, 1.0]);
    assert!(close(white, [0.9505, 1.0, 1.089], 1e-3), "{white:?}");
    // Red primary's chromaticity is (0.64, 0.33).
    let red = color::xyz_to_xyy(color::rgb_to_xyz([1.0, 0.0, 0.0]));
    assert!(close([red[0], red[1], 0.0], [0.64, 0.33, 0.0], 1e-5), "{red:?}");
    // The two matrices are inverses.
    for c in [[0.2, 0.5, 0.9], [1.0, 0.0, 0.0], [3.0, 2.0, 1.0]] {
        let back = color::xyz_to_rgb(color::rgb_to_xyz(c));
        assert!(close(back, c, 1e-5), "{c:?} -> {back:?}");
    }
}

#[test]
fn hsv_and_hsl_known_values() {
    assert_eq!(color::hsv_to_rgb([0.0, 1.0, 1.0]), [1.0, 0.0, 0.0]);
    assert!(close(color::hsv_to_rgb([1.0 / 3.0, 1.0, 1.0]), [0.0, 1.0, 0.0], 1e-6));
    assert!(close(color::hsv_to_rgb([2.0 / 3.0, 1.0, 0.5]), [0.0, 0.0, 0.5], 1e-6));
    // Hue wraps; tiny saturation is grey.
    assert_eq!(color::hsv_to_rgb([1.0, 1.0, 1.0]), [1.0, 0.0, 0.0]);
    assert_eq!(color::hsv_to_rgb([0.3, 0.00001, 0.7]), [0.7, 0.7, 0.7]);
    assert_eq!(color::rgb_to_hsv([0.0, 0.0, 1.0]), [2.0 / 3.0, 1.0, 1.0]);
    assert_eq!(color::rgb_to_hsv([0.0; 3]), [0.0, 0.0, 0.0]);
    assert_eq!(color::rgb_to_hsl([1.0, 0.0, 0.0]), [0.0, 1.0, 0.5]);
    assert_eq!(color::hsl_to_rgb([0.5, 1.0, 0.0]), [0.0, 0.0, 0.0]);
    assert!(close(color::hsl_to_rgb([0.0, 1.0, 0.5]), [1.0, 0.0, 0.0], 1e-6));
}

#[test]
fn conversions_round_trip() {
    let spaces = [
        ColorSpace::Rgb,
        ColorSpace::Srgb,
        ColorSpace::Hsv,
        ColorSpace::Hsl,
        ColorSpace::Yiq,
        ColorSpace::Xyz,
        ColorSpace::XyY,
    ];
    let mut s = 1u32;
    let mut next = || {
        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
        (s >> 8) as f32 / (1u32 << 24) as f32
    };
    for _ in 0..500 {
        let c = [next(), next(), next()];
        for sp in spaces {
            let there = color::from_rgb(sp, c);
            let back = color::to_rgb(sp, there);
            // YIQ's published 4-digit matrices are only approximately
            // inverse (about 1e-3); the others are exact up to rounding.
            let tol = if sp == ColorSpace::Yiq { 2e-3 } else { 2e-5 };
            assert!(close(back, c, tol), "{sp:?}: {c:?} -> {there:?} -> {back:?}");
            assert_eq!(color::transformc(sp, sp, c).len(), 3);
            let via = color::transformc(ColorSpace::Rgb, sp, c);
            assert_eq!(via, there);
        }
    }
    assert_eq!(ColorSpace::from_name("hsv"), Some(ColorSpace::Hsv));
    assert_eq!(ColorSpace::from_name("sRGB-ish"), None);
}

#[test]
fn wavelength_color_properties() {
    assert_eq!(color::wavelength_color(300.0), [0.0; 3]);
    assert_eq!(color::wavelength_color(800.0), [0.0; 3]);
    assert_eq!(color::wavelength_color(f32::NAN), [0.0; 3]);
    // 610 nm is orange-red, 530 nm green, 460 nm blue: the dominant
    // component says so; all components are >= 0 and modest (<= ~1).
    let dominant = |c: [f32; 3]| (0..3).max_by(|&a, &b| c[a].total_cmp(&c[b])).unwrap();
    assert_eq!(dominant(color::wavelength_color(610.0)), 0);
    assert_eq!(dominant(color::wavelength_color(530.0)), 1);
    assert_eq!(dominant(color::wavelength_color(460.0)), 2);
    for nm in 380..780 {
        let c = color::wavelength_color(nm as f32);
        assert!(c.iter().all(|&v| (0.0..=1.2).contains(&v)), "{nm}: {c:?}");
    }
}

#[test]
fn blackbody_properties() {
    assert_eq!(color::blackbody(500.0), [1.0e-6, 0.0, 0.0]);
    assert_eq!(color::blackbody(-5.0), [1.0e-6, 0.0, 0.0]);
    // Brightness grows with temperature (Stefan-Boltzmann-like), and the
    // colour shifts from red towards blue: b/r increases.
    let mut last = color::blackbody(800.0);
    for t in (900..20000).step_by(100) {
        let c = color::blackbody(t as f32);
        assert!(color::luminance(c) > color::luminance(last), "{t}");
        if last[0] > 0.0 && c[2] > 0.0 && last[2] > 0.0 {
            assert!(c[2] / c[0] >= last[2] / last[0] * 0.999, "{t}");
        }
        last = c;
    }
    // The table (T < 12000) and the direct integral (T >= 12000) agree at
    // the seam to OSL's stated table accuracy, 0.1%.
    let below = color::blackbody(11999.0);
    let above = color::blackbody(12000.0);
    for i in 0..3 {
        assert!((below[i] - above[i]).abs() / above[i] < 2e-3, "{below:?} {above:?}");
    }
    // 6500 K is close to white in Rec.709 (D65 is about 6504 K).
    let c = color::blackbody(6504.0);
    let n = c.map(|v| v / c[1]);
    // (5 nm CIE table and Planck vs the D65 spectrum: within 8%.)
    assert!(close(n, [1.0, 1.0, 1.0], 0.08), "{n:?}");
}

#[test]
fn srgb_transfer_curve() {
    // Known points: 0 -> 0, 1 -> 1, 0.5 sRGB -> 0.2140 linear.
    assert_eq!(color::srgb_to_linear([0.0; 3]), [0.0; 3]);
    let one = color::srgb_to_linear([1.0; 3]);
    assert!(close(one, [1.0; 3], 1e-6));
    let half = color::srgb_to_linear([0.5; 3]);
    assert!(close(half, [0.21404; 3], 1e-5), "{half:?}");
    // The linear toe: below 0.04045 it is x / 12.92.
    assert_eq!(color::srgb_to_linear([0.02; 3])[0], 0.02 / 12.92);
    assert_eq!(color::linear_to_srgb([0.001; 3])[0], 12.92 * 0.001);
    // Negative inputs stay finite (no NaN from pow).
    assert!(color::linear_to_srgb([-1.0; 3])[0].is_finite());
}
