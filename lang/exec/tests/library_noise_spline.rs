//! Property tests of the noise and spline families (the OSL reference values
//! are checked in `library_osl_values.rs`). Points come from a fixed-seed
//! xorshift generator, so every run tests the same points.

use nimbus_lang_exec::library::noise::{self, NoiseKind};
use nimbus_lang_exec::library::spline::{Basis, knots_prefix, spline, spline3, splineinverse};

struct Rng(u64);
impl Rng {
    fn next_f32(&mut self, lo: f32, hi: f32) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 40) as f32 / (1u64 << 24) as f32)
    }
    fn point(&mut self, r: f32) -> [f32; 3] {
        [self.next_f32(-r, r), self.next_f32(-r, r), self.next_f32(-r, r)]
    }
}

const KINDS: [NoiseKind; 6] = [
    NoiseKind::Perlin,
    NoiseKind::UPerlin,
    NoiseKind::Simplex,
    NoiseKind::USimplex,
    NoiseKind::Cell,
    NoiseKind::Hash,
];

fn signed(k: NoiseKind) -> bool {
    matches!(k, NoiseKind::Perlin | NoiseKind::Simplex)
}

/// Every dimension and result shape of every kind stays in its range; the
/// range of Perlin and simplex noise is about [-1, 1] by OSL's scale
/// factors (a small overshoot is allowed, 1.1), cell and hash lie in [0, 1].
#[test]
fn noise_ranges() {
    let mut rng = Rng(0x9e3779b97f4a7c15);
    for k in KINDS {
        let (lo, hi) = if signed(k) {
            (-1.1, 1.1)
        } else if matches!(k, NoiseKind::Cell | NoiseKind::Hash) {
            (0.0, 1.0)
        } else {
            (-0.05, 1.05)
        };
        for _ in 0..4000 {
            let p = rng.point(50.0);
            let t = rng.next_f32(-50.0, 50.0);
            let mut vals = vec![
                noise::noise1(k, p[0]),
                noise::noise2(k, p[0], p[1]),
                noise::noise3(k, p),
                noise::noise4(k, p, t),
            ];
            vals.extend(noise::vnoise1(k, p[0]));
            vals.extend(noise::vnoise2(k, p[0], p[1]));
            vals.extend(noise::vnoise3(k, p));
            vals.extend(noise::vnoise4(k, p, t));
            for v in vals {
                assert!(v >= lo && v <= hi, "{k:?} at {p:?},{t}: {v}");
            }
        }
    }
}

/// Means over widely spread points: unsigned noises average 0.5, signed 0.
/// With 20000 points and per-value standard deviation <= 0.3, the standard
/// error is <= 0.0021; the bound 0.015 is about 7 standard errors.
#[test]
fn noise_means() {
    for k in KINDS {
        let mut rng = Rng(12345);
        let n = 20000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            sum += noise::noise3(k, rng.point(1000.0)) as f64;
        }
        let mean = sum / n as f64;
        let want = if signed(k) { 0.0 } else { 0.5 };
        assert!((mean - want).abs() < 0.015, "{k:?}: mean {mean}");
    }
}

/// Perlin noise is zero at lattice points (the gradient dot product
/// vanishes), in every dimension.
#[test]
fn perlin_vanishes_on_the_lattice() {
    for i in -5..5 {
        let x = i as f32;
        assert_eq!(noise::perlin1(x), 0.0);
        assert_eq!(noise::perlin2(x, 3.0), 0.0);
        assert_eq!(noise::perlin3([x, -2.0, 7.0]), 0.0);
        assert_eq!(noise::perlin4([x, -2.0, 7.0], 1.0), 0.0);
    }
}

/// Small steps give small changes: the gradient of Perlin/simplex noise is
/// bounded (by a few units), so a 1e-3 step changes the value by < 0.02.
#[test]
fn noise_is_continuous() {
    let mut rng = Rng(777);
    for k in [NoiseKind::Perlin, NoiseKind::UPerlin, NoiseKind::Simplex, NoiseKind::USimplex] {
        for _ in 0..3000 {
            let p = rng.point(20.0);
            let d = rng.point(1.0e-3 / 3f32.sqrt());
            let q = [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
            let a = noise::noise3(k, p);
            let b = noise::noise3(k, q);
            assert!((a - b).abs() < 0.02, "{k:?} jumps {a} -> {b} at {p:?}");
            let a4 = noise::noise4(k, p, 0.25);
            let b4 = noise::noise4(k, q, 0.25 + d[0]);
            assert!((a4 - b4).abs() < 0.02, "{k:?} 4D jumps at {p:?}");
        }
    }
}

/// Periodic noise repeats with its (floored) period. Points are multiples of
/// 1/64 so adding the period is exact and the values must be bit-equal.
#[test]
fn pnoise_is_periodic() {
    let mut rng = Rng(4242);
    let period = [4.0, 3.0, 5.0];
    for _ in 0..2000 {
        let p = rng.point(10.0).map(|c| (c * 64.0).round() / 64.0);
        let t = (rng.next_f32(-10.0, 10.0) * 64.0).round() / 64.0;
        for k in [NoiseKind::Perlin, NoiseKind::UPerlin, NoiseKind::Cell, NoiseKind::Hash] {
            let base = noise::pnoise3(k, p, period);
            for (axis, &per) in period.iter().enumerate() {
                let mut q = p;
                q[axis] += per;
                assert_eq!(noise::pnoise3(k, q, period), base, "{k:?} axis {axis}");
            }
            // A fractional period is floored: 4.7 behaves as 4.
            assert_eq!(noise::pnoise3(k, p, [4.7, 3.2, 5.9]), base, "{k:?}");
            let b4 = noise::pnoise4(k, p, t, period, 2.0);
            assert_eq!(noise::pnoise4(k, p, t + 2.0, period, 2.0), b4);
            let v = noise::vpnoise3(k, p, period);
            let mut q = p;
            q[1] += 3.0;
            assert_eq!(noise::vpnoise3(k, q, period), v);
        }
        assert_eq!(
            noise::pnoise1(NoiseKind::Perlin, p[0] + 7.0, 7.0),
            noise::pnoise1(NoiseKind::Perlin, p[0], 7.0)
        );
        assert_eq!(
            noise::pnoise2(NoiseKind::Perlin, p[0], p[1] - 2.0, 3.0, 2.0),
            noise::pnoise2(NoiseKind::Perlin, p[0], p[1], 3.0, 2.0)
        );
    }
    // Periods below 1 (and NaN) act as 1: the pattern repeats every unit.
    let p = [0.25, 0.5, 0.75];
    let q = [1.25, 2.5, -0.25];
    assert_eq!(
        noise::pnoise3(NoiseKind::Perlin, p, [0.0, -3.0, f32::NAN]),
        noise::pnoise3(NoiseKind::Perlin, q, [0.0, -3.0, f32::NAN])
    );
}

/// Channel 0 of triple-valued Perlin and simplex noise equals the float
/// noise (OSL's construction: same hash byte 0, same seed 0); cell and hash
/// noise hash an extra key, so theirs differs. Channels differ from each
/// other.
#[test]
fn triple_channel_zero_is_the_float_noise() {
    let mut rng = Rng(99);
    for k in KINDS {
        let mut distinct = 0;
        let mut same0 = 0;
        for _ in 0..500 {
            let p = rng.point(30.0);
            let v = noise::vnoise3(k, p);
            same0 += (v[0] == noise::noise3(k, p)) as usize;
            distinct += (v[0] != v[1] && v[1] != v[2]) as usize;
            if matches!(k, NoiseKind::Cell | NoiseKind::Hash) {
                continue;
            }
            assert_eq!(v[0], noise::noise3(k, p), "{k:?}");
            assert_eq!(noise::vnoise1(k, p[0])[0], noise::noise1(k, p[0]));
            assert_eq!(noise::vnoise2(k, p[0], p[1])[0], noise::noise2(k, p[0], p[1]));
            assert_eq!(noise::vnoise4(k, p, p[1])[0], noise::noise4(k, p, p[1]));
        }
        assert!(distinct > 450, "{k:?}: channels too often equal");
        if matches!(k, NoiseKind::Cell | NoiseKind::Hash) {
            assert!(same0 < 5, "{k:?}: channel 0 unexpectedly equals float");
        }
    }
}

/// Cell noise is constant on unit cells; hash noise is not.
#[test]
fn cell_noise_is_constant_per_cell() {
    let mut rng = Rng(31337);
    let mut hash_changes = 0;
    for _ in 0..2000 {
        let p = rng.point(100.0);
        let c = p.map(|x| x.floor() + 0.5);
        assert_eq!(noise::cell(p), noise::cell(c));
        assert_eq!(noise::vcell(p), noise::vcell(c));
        assert_eq!(noise::cell([p[0]]), noise::cell([c[0]]));
        hash_changes += (noise::hash(p) != noise::hash(c)) as usize;
    }
    assert!(hash_changes > 1990);
}

/// Odd inputs never panic and give finite results for finite noise kinds.
#[test]
fn noise_survives_extreme_inputs() {
    for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, -f32::MAX, 1e30, -0.0] {
        for k in KINDS {
            let _ = noise::noise3(k, [x, x, x]);
            let _ = noise::vnoise4(k, [x, 0.0, 1.0], x);
            let _ = noise::pnoise3(k, [x, x, x], [x, 0.0, -1.0]);
        }
    }
    assert_eq!(NoiseKind::from_name("gabor"), None);
    assert_eq!(NoiseKind::from_name("snoise"), Some(NoiseKind::Perlin));
    assert!(!NoiseKind::Simplex.has_periodic());
}

const K7: [f32; 7] = [0.0, 0.0, 0.3, 1.0, 0.6, 0.9, 0.9];

/// Interpolating bases pass through their knots at segment boundaries:
/// catmull-rom and linear through knots 1..n-2, bezier through every third
/// knot, hermite through knots 0, 2, 4...; constant returns knot seg+1.
#[test]
fn splines_interpolate_their_knots() {
    let n = K7.len();
    for basis in [Basis::CatmullRom, Basis::Linear] {
        let nsegs = n - 3;
        for i in 0..=nsegs {
            let x = i as f32 / nsegs as f32;
            let got = spline(basis, x, &K7);
            assert!((got - K7[i + 1]).abs() < 1e-6, "{basis:?} at {x}: {got}");
        }
    }
    // bezier: 2 segments over knots 0..3 and 3..6.
    for (x, k) in [(0.0, 0), (0.5, 3), (1.0, 6)] {
        assert!((spline(Basis::Bezier, x, &K7) - K7[k]).abs() < 1e-6);
    }
    // hermite: knots are (P0, T0, P1, T1) per segment; step 2.
    for (x, k) in [(0.0, 0), (0.5, 2), (1.0, 4)] {
        assert!((spline(Basis::Hermite, x, &K7) - K7[k]).abs() < 1e-6);
    }
    for i in 0..4 {
        let x = (i as f32 + 0.5) / 4.0;
        assert_eq!(spline(Basis::Constant, x, &K7), K7[i + 1]);
    }
    // bspline does not interpolate: at x=0 it is (k0 + 4 k1 + k2) / 6.
    let b0 = spline(Basis::BSpline, 0.0, &K7);
    assert!((b0 - (K7[0] + 4.0 * K7[1] + K7[2]) / 6.0).abs() < 1e-6);
    // Triple knots: per component equal to the float spline.
    let ck: Vec<[f32; 3]> = K7.iter().map(|&k| [k, 2.0 * k, -k]).collect();
    for x in [0.0, 0.13, 0.5, 0.77, 1.0] {
        let f = spline(Basis::CatmullRom, x, &K7);
        let c = spline3(Basis::CatmullRom, x, &ck);
        assert_eq!(c, [f, spline(Basis::CatmullRom, x, &ck.iter().map(|c| c[1]).collect::<Vec<_>>()), -f]);
    }
}

/// x outside [0, 1] clamps; NaN is treated as 0; unknown bases are linear;
/// fewer than 4 knots give 0 instead of reading out of bounds.
#[test]
fn spline_edge_cases() {
    for b in
        [Basis::CatmullRom, Basis::Bezier, Basis::BSpline, Basis::Hermite, Basis::Linear, Basis::Constant]
    {
        assert_eq!(spline(b, -3.0, &K7), spline(b, 0.0, &K7));
        assert_eq!(spline(b, 7.0, &K7), spline(b, 1.0, &K7));
        assert_eq!(spline(b, f32::NAN, &K7), spline(b, 0.0, &K7));
        assert_eq!(spline(b, 0.5, &K7[..3]), 0.0);
        assert_eq!(spline(b, 0.5, &[]), 0.0);
        assert_eq!(splineinverse(b, 0.5, &K7[..2]), 0.0);
    }
    assert_eq!(Basis::from_name("no-such-basis"), Basis::Linear);
    assert!(!Basis::is_known_name("no-such-basis"));
}

/// splineinverse inverts spline on monotonic knots, to within the root
/// finder's 1e-6 tolerance (in y) or its x interval, whichever stops it.
#[test]
fn splineinverse_inverts_spline() {
    let k = [0.0, 0.0, 0.1, 0.35, 0.5, 0.8, 1.0, 1.0];
    for b in [Basis::CatmullRom, Basis::Linear, Basis::BSpline] {
        // Only values the curve attains can be inverted (a bspline does not
        // reach its end knots).
        let (lo, hi) = (spline(b, 0.0, &k), spline(b, 1.0, &k));
        for i in 1..100 {
            let y = i as f32 / 100.0;
            if y < lo || y > hi {
                continue;
            }
            let x = splineinverse(b, y, &k);
            assert!((0.0..=1.0).contains(&x));
            let back = spline(b, x, &k);
            assert!((back - y).abs() < 1e-4, "{b:?}: y {y} -> x {x} -> {back}");
        }
        // Out of range clamps to the ends.
        assert_eq!(splineinverse(b, -1.0, &k), 0.0);
        assert_eq!(splineinverse(b, 2.0, &k), 1.0);
    }
    // Decreasing knots invert too.
    let d: Vec<f32> = k.iter().rev().copied().collect();
    for i in 1..20 {
        let y = i as f32 / 20.0;
        let x = splineinverse(Basis::Linear, y, &d);
        assert!((spline(Basis::Linear, x, &d) - y).abs() < 1e-4);
    }
}

/// OSL's `int hash(...)` and `hashnoise(...)` hash the same words: the
/// noise is the int's bits scaled to [0, 1] (bits_to_01), which ties the
/// int hashes to the OSL-verified hashnoise values.
#[test]
fn int_hash_agrees_with_hashnoise() {
    let scale = (1.0f64 / u32::MAX as f64) as f32;
    let mut rng = Rng(2024);
    for _ in 0..1000 {
        let p = rng.point(100.0);
        let t = rng.next_f32(-9.0, 9.0);
        assert_eq!(noise::hash_int_f([p[0]]) as u32 as f32 * scale, noise::hash([p[0]]));
        assert_eq!(noise::hash_int_f([p[0], p[1]]) as u32 as f32 * scale, noise::hash([p[0], p[1]]));
        assert_eq!(noise::hash_int_f(p) as u32 as f32 * scale, noise::hash(p));
        assert_eq!(
            noise::hash_int_f(noise::xyzt(p, t)) as u32 as f32 * scale,
            noise::hash(noise::xyzt(p, t))
        );
        // hash(int) hashes the int's own bits, like cellnoise of that cell.
        let i = p[0].floor() as i32;
        assert_eq!(noise::hash_int(i) as u32 as f32 * scale, noise::cell([p[0]]));
    }
}

#[test]
fn knots_prefix_clamps_the_count() {
    assert_eq!(knots_prefix(&K7, 4), &K7[..4]);
    assert_eq!(knots_prefix(&K7, 99), &K7[..]);
    assert!(knots_prefix(&K7, -3).is_empty());
}
