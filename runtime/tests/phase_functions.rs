//! The phase functions of Cycles' volume closures (issue 17) against their
//! closed forms: Rayleigh, Draine, Fournier-Forand and the Mie
//! approximation (an HG + Draine mixture), with HG alongside.
//!
//! For each: it integrates to 1 over the sphere (composite Simpson,
//! tolerance per test), matches its closed form (written here again, in
//! f64, from the papers' formulas) at several angles, its sampler's pdf
//! equals its evaluation at the sampled direction, and sampled directions
//! follow the density: a chi-square test over bins in cos theta (or in
//! `ln sin^2(theta/2)` for peaked ones), 100,000 samples from a fixed
//! seed, at the 99.9% quantile of the chi-square law (a correct sampler
//! fails one configuration in 1000 seeds; with the fixed seed the test is
//! deterministic). The mean cosine is checked against Draine's closed
//! form and HG's g, and against 4.5 standard errors of the sample mean.

use std::f64::consts::PI;

use glam::Vec3;
use nimbus_lang::closure::phase as kind;
use nimbus_runtime::math::Rgb;
use nimbus_runtime::media::{Lobe, MediumCoefficients};
use nimbus_runtime::phase::{FF_S_MIN, FfCoeffs, Phase, mie_fit};

// -- the closed forms, independently --------------------------------------

fn rayleigh_ref(mu: f64) -> f64 {
    3.0 / (16.0 * PI) * (1.0 + mu * mu)
}

fn hg_ref(g: f64, mu: f64) -> f64 {
    (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
}

/// Draine 2003, Eq. 4.
fn draine_ref(g: f64, alpha: f64, mu: f64) -> f64 {
    hg_ref(g, mu) * (1.0 + alpha * mu * mu) / (1.0 + alpha * (1.0 + 2.0 * g * g) / 3.0)
}

/// Draine's mean cosine in closed form.
fn draine_g_ref(g: f64, alpha: f64) -> f64 {
    g * (1.0 + alpha * (3.0 + 2.0 * g * g) / 5.0) / (1.0 + alpha * (1.0 + 2.0 * g * g) / 3.0)
}

/// Fournier and Jonasz 1999, Eq. 1, with nu from the backscatter fraction
/// B: `B = 1 - (1 - d90^(nu+1) - (1 - d90^nu) / 2) / ((1 - d90) d90^nu)`
/// solved for nu.
fn ff_ref(b: f64, n: f64, mu: f64) -> f64 {
    let delta_at = |s: f64| 4.0 * s / (3.0 * (n - 1.0) * (n - 1.0));
    let d90 = delta_at(0.5);
    let nu = -(1.0 + 2.0 * b * (d90 - 1.0)).ln() / d90.ln();
    let s = 0.5 * (1.0 - mu);
    let d = delta_at(s);
    let d180 = delta_at(1.0);
    let dn = d.powf(nu);
    let main = (nu * (1.0 - d) - (1.0 - dn) + (d * (1.0 - dn) - nu * (1.0 - d)) / s)
        / (4.0 * PI * (1.0 - d) * (1.0 - d) * dn);
    main + (1.0 - d180.powf(nu)) / (16.0 * PI * (d180 - 1.0) * d180.powf(nu)) * (3.0 * mu * mu - 1.0)
}

/// Fournier and Jonasz 1999, Eq. 2: the scattered fraction within angle
/// theta, at `s = sin^2(theta/2)` (`nu` from B as in [`ff_ref`]).
fn ff_cdf_ref(b: f64, n: f64, s: f64) -> f64 {
    let delta_at = |s: f64| 4.0 * s / (3.0 * (n - 1.0) * (n - 1.0));
    let d90 = delta_at(0.5);
    let nu = -(1.0 + 2.0 * b * (d90 - 1.0)).ln() / d90.ln();
    let (d, d180) = (delta_at(s), delta_at(1.0));
    let mu = 1.0 - 2.0 * s;
    (1.0 - d.powf(nu + 1.0) - (1.0 - d.powf(nu)) * s) / ((1.0 - d) * d.powf(nu))
        + (1.0 - d180.powf(nu)) / (8.0 * (d180 - 1.0) * d180.powf(nu)) * mu * (1.0 - mu * mu)
}

// -- helpers ----------------------------------------------------------------

/// `2 pi int_{-1}^{1} f(mu) dmu` by composite Simpson on `n` intervals.
fn sphere_integral(f: impl Fn(f64) -> f64, n: usize) -> f64 {
    let h = 2.0 / n as f64;
    let mut s = f(-1.0) + f(1.0);
    for i in 1..n {
        s += f(-1.0 + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    2.0 * PI * s * h / 3.0
}

/// `4 pi int_{s_a}^{s_b} f(s) ds` (`s = sin^2(theta/2)`, so `dmu = 2 ds`)
/// by Simpson in `ln s` (peaked densities have their mass at small s).
fn s_integral(f: impl Fn(f64) -> f64, s_a: f64, s_b: f64, n: usize) -> f64 {
    let (ya, yb) = (s_a.ln(), s_b.ln());
    let h = (yb - ya) / n as f64;
    let g = |y: f64| {
        let s = y.exp();
        f(s) * s
    };
    let mut t = g(ya) + g(yb);
    for i in 1..n {
        t += g(ya + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    4.0 * PI * t * h / 3.0
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        ((z >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// The 99.9% quantile of the chi-square law with `k` degrees of freedom
/// (Wilson-Hilferty; within 0.5% for k >= 10).
fn chi2_999(k: usize) -> f64 {
    let k = k as f64;
    let z = 3.090_232;
    k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
}

/// How a sampler is checked: bins over `s = sin^2(theta/2)` with edges
/// `edges` (the first bin is everything below `edges[0]`, whose expected
/// mass is 1 minus the rest), the reference density of `s`.
fn chi_square(
    name: &str,
    sample: impl Fn(Vec3, [f32; 3]) -> (Vec3, f32, f32),
    density_s: impl Fn(f64) -> f64,
    edges: &[f64],
) {
    let n = 100_000usize;
    let d = Vec3::new(0.36, -0.48, 0.8).normalize();
    let mut rng = Rng(0x5eed ^ name.len() as u64);
    let mut counts = vec![0u64; edges.len()];
    for _ in 0..n {
        let u = [rng.next(), rng.next(), rng.next()];
        let (w, pdf, eval) = sample(d, u);
        assert_eq!(pdf, eval, "{name}: the sampled pdf is the evaluation at the sample");
        assert!((w.length() - 1.0).abs() < 1e-5 && pdf.is_finite() && pdf > 0.0, "{name}: {w} {pdf}");
        let s = 0.25 * (w - d).length_squared() as f64;
        let bin = edges.iter().rposition(|e| s >= *e).map_or(0, |i| i);
        counts[bin] += 1;
    }
    let mut expected: Vec<f64> = (0..edges.len())
        .map(|i| {
            let hi = edges.get(i + 1).copied().unwrap_or(1.0);
            if i == 0 { 0.0 } else { s_integral(&density_s, edges[i], hi, 400) }
        })
        .collect();
    expected[0] = 1.0 - expected.iter().sum::<f64>();
    let mut chi2 = 0.0;
    let mut dof = 0;
    for (o, e) in counts.iter().zip(&expected) {
        let e = e * n as f64;
        assert!(e >= 5.0 || (*o as f64) < 20.0, "{name}: a bin expects {e} and has {o}");
        if e >= 5.0 {
            chi2 += (*o as f64 - e).powi(2) / e;
            dof += 1;
        }
    }
    let limit = chi2_999(dof - 1);
    assert!(chi2 < limit, "{name}: chi-square {chi2:.1} over {dof} bins (limit {limit:.1})\n{counts:?}");
}

/// The sample mean cosine and its standard error for `ph` (100,000
/// samples, the seed of the chi-square test).
fn sampled_mean(ph: &Phase) -> (f64, f64) {
    let n = 100_000;
    let d = Vec3::Y;
    let mut rng = Rng(77);
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let mu = ph.sample(d, [rng.next(), rng.next()]).0.dot(d) as f64;
        s1 += mu;
        s2 += mu * mu;
    }
    let m = s1 / n as f64;
    (m, ((s2 / n as f64 - m * m) / n as f64).sqrt())
}

/// Bins in `s`: 40 equal steps of cos theta, refined logarithmically
/// towards the forward direction for peaked densities.
fn edges(peaked: bool) -> Vec<f64> {
    let mut e: Vec<f64> = (0..40).map(|i| i as f64 / 40.0).collect();
    if peaked {
        e.remove(0);
        let mut small: Vec<f64> = (0..24).map(|i| 10f64.powf(-8.0 + i as f64 * 7.0 / 24.0)).collect();
        small.retain(|s| *s < e[0]);
        small.extend(e);
        e = small;
    } else {
        e[0] = 1e-6;
    }
    e
}

fn phase_sampler(ph: Phase) -> impl Fn(Vec3, [f32; 3]) -> (Vec3, f32, f32) {
    move |d, u| {
        let (w, pdf) = ph.sample(d, [u[0], u[1]]);
        (w, pdf, ph.eval_dirs(d, w, d.dot(w)))
    }
}

// -- Rayleigh ---------------------------------------------------------------

#[test]
fn rayleigh_is_normalised_matches_its_closed_form_and_samples_it() {
    let ph = Phase::from_closure(kind::RAYLEIGH, 0.0, 0.0);
    assert_eq!(ph, Phase::Rayleigh);
    // Simpson is exact for a quadratic; f32 evaluation: 1e-6.
    let total = sphere_integral(|mu| ph.eval(mu as f32) as f64, 200);
    assert!((total - 1.0).abs() < 1e-6, "{total}");
    for mu in [-1.0, -0.7, -0.2, 0.0, 0.35, 0.9, 1.0] {
        let (got, want) = (ph.eval(mu as f32) as f64, rayleigh_ref(mu));
        assert!((got - want).abs() < 1e-6 * want, "mu {mu}: {got} vs {want}");
    }
    chi_square("rayleigh", phase_sampler(ph), |s| rayleigh_ref(1.0 - 2.0 * s), &edges(false));
    let (m, se) = sampled_mean(&ph);
    assert!(m.abs() < 4.5 * se, "mean cosine {m} (se {se})");
    assert_eq!(ph.mean_cosine(), 0.0);
    // Draine(0, 1) is Rayleigh exactly, and takes its form.
    assert_eq!(Phase::from_closure(kind::DRAINE, 0.0, 1.0), Phase::Rayleigh);
}

// -- Draine -----------------------------------------------------------------

const DRAINE_CASES: [(f32, f32); 7] =
    [(0.0, 0.5), (0.0005, 3.0), (0.3, 1.0), (-0.5, 0.7), (0.8, 2.0), (0.95, 0.3), (0.5, 250.0)];

#[test]
fn draine_is_normalised_and_matches_its_closed_form() {
    for (g, alpha) in DRAINE_CASES {
        let ph = Phase::from_closure(kind::DRAINE, g, alpha);
        assert_eq!(ph, Phase::Draine { g, alpha });
        // 20,000 Simpson intervals resolve g = 0.95's peak to 1e-5.
        let total = sphere_integral(|mu| ph.eval(mu as f32) as f64, 20_000);
        assert!((total - 1.0).abs() < 1e-4, "g {g} alpha {alpha}: {total}");
        for mu in [-1.0f32, -0.6, 0.0, 0.25, 0.7, 0.99, 1.0] {
            let (got, want) = (ph.eval(mu) as f64, draine_ref(g as f64, alpha as f64, mu as f64));
            // f32 evaluation: 1 + g^2 - 2 g mu cancels to (1 - g)^2 at the
            // forward peak (g = 0.95: 4e-5 relative).
            assert!((got - want).abs() < 1e-4 * want, "g {g} alpha {alpha} mu {mu}: {got} vs {want}");
        }
        // The mean cosine: closed form against the quadrature of the
        // density and the runtime's value.
        let g_ref = draine_g_ref(g as f64, alpha as f64);
        let g_quad = sphere_integral(|mu| mu * draine_ref(g as f64, alpha as f64, mu), 20_000);
        assert!((g_ref - g_quad).abs() < 1e-5, "g {g} alpha {alpha}: {g_ref} vs {g_quad}");
        assert!((ph.mean_cosine() as f64 - g_ref).abs() < 1e-6);
    }
}

#[test]
fn draine_sampling_matches_its_density() {
    for (g, alpha) in DRAINE_CASES {
        let ph = Phase::Draine { g, alpha };
        let name = format!("draine({g}, {alpha})");
        let (gd, ad) = (g as f64, alpha as f64);
        chi_square(&name, phase_sampler(ph), |s| draine_ref(gd, ad, 1.0 - 2.0 * s), &edges(g > 0.5));
        let (m, se) = sampled_mean(&ph);
        let want = draine_g_ref(gd, ad);
        assert!((m - want).abs() < 4.5 * se, "{name}: mean cosine {m} vs {want} (se {se})");
    }
}

// -- HG alongside (the sampler the others are checked like) -----------------

#[test]
fn hg_sampling_matches_its_density_and_mean_cosine() {
    for g in [-0.4f32, 0.0, 0.6, 0.9] {
        let ph = Phase::Hg { g };
        chi_square(
            &format!("hg({g})"),
            phase_sampler(ph),
            |s| hg_ref(g as f64, 1.0 - 2.0 * s),
            &edges(g > 0.5),
        );
        let (m, se) = sampled_mean(&ph);
        assert!((m - g as f64).abs() < 4.5 * se, "hg {g}: mean cosine {m} (se {se})");
    }
}

// -- Fournier-Forand --------------------------------------------------------

/// (B, IOR): Cycles' default, ocean-like particles, a high backscatter,
/// an IOR above 1 + sqrt(2/3) (delta_90 < 1), and one near it (delta_90 =
/// 1, where nu's formula is 0/0).
const FF_CASES: [(f32, f32); 5] = [(0.1, 1.33), (0.05, 1.1), (0.3, 1.5), (0.2, 3.0), (0.15, 1.8164966)];

#[test]
fn fournier_forand_is_normalised_and_matches_its_closed_form() {
    for (b, n) in FF_CASES {
        let ph = Phase::from_closure(kind::FOURNIER_FORAND, b, n);
        let Phase::FournierForand(c) = ph else { panic!("{ph:?}") };
        let near_delta_1 = (n - 1.8164966).abs() < 1e-3;
        // Integrably singular at s = 0 (as s^-(nu+1)), and floored at
        // FF_S_MIN (angles f32 directions cannot resolve; the sampler puts
        // the mass below it there): Simpson in ln s from FF_S_MIN plus the
        // mass below it by the closed-form CDF.
        let tail = if near_delta_1 { 0.0 } else { ff_cdf_ref(b as f64, n as f64, FF_S_MIN) };
        let total = s_integral(|s| c.eval_s(s), FF_S_MIN, 1.0, 4000) + tail;
        assert!((total - 1.0).abs() < 2e-4 + 2e-3 * near_delta_1 as u8 as f64, "B {b} IOR {n}: {total}");
        for mu in [-1.0f32, -0.5, 0.0, 0.3, 0.8, 0.95, 0.999, 0.999_99] {
            let (got, mu) = (ph.eval(mu) as f64, mu as f64);
            // At delta_90 = 1 the reference's nu is 0/0: its limit, -2 B.
            let want = if near_delta_1 { c.eval_s(0.5 * (1.0 - mu)) } else { ff_ref(b as f64, n as f64, mu) };
            assert!((got - want).abs() < 1e-4 * want, "B {b} IOR {n} mu {mu}: {got} vs {want}");
        }
        // Backscatter: the mass of the back hemisphere is B.
        let back = s_integral(|s| c.eval_s(s), 0.5, 1.0, 2000);
        assert!((back - b as f64).abs() < 1e-4, "B {b} IOR {n}: backscatter {back}");
        // The mean cosine the octaves use, against a quadrature here.
        let g_quad = s_integral(|s| (1.0 - 2.0 * s) * c.eval_s(s), FF_S_MIN, 1.0, 4000) + tail;
        assert!((c.mean_cos as f64 - g_quad).abs() < 1e-3, "B {b} IOR {n}: {} vs {g_quad}", c.mean_cos);
    }
}

#[test]
fn fournier_forand_sampling_matches_its_density() {
    for (b, n) in FF_CASES {
        let c = FfCoeffs::new(b, n);
        let ph = Phase::FournierForand(c);
        let name = format!("fournier_forand({b}, {n})");
        chi_square(&name, phase_sampler(ph), |s| c.eval_s(s), &edges(true));
        let (m, se) = sampled_mean(&ph);
        assert!((m - c.mean_cos as f64).abs() < 4.5 * se + 1e-3, "{name}: mean cosine {m} vs {}", c.mean_cos);
    }
}

#[test]
fn bad_phase_parameters_give_finite_normalised_functions() {
    for ph in [
        Phase::from_closure(kind::DRAINE, f32::NAN, -5.0),
        Phase::from_closure(kind::DRAINE, 7.0, f32::INFINITY),
        Phase::from_closure(kind::FOURNIER_FORAND, f32::NAN, 0.0),
        Phase::from_closure(kind::FOURNIER_FORAND, -3.0, f32::INFINITY),
        Phase::from_closure(99, 0.5, 0.5),
    ] {
        for mu in [-1.0f32, 0.0, 0.5, 1.0] {
            let p = ph.eval(mu);
            assert!(p.is_finite() && p >= 0.0, "{ph:?} at {mu}: {p}");
        }
        let (w, pdf) = ph.sample(Vec3::X, [0.3, 0.6]);
        assert!(w.is_finite() && pdf.is_finite() && pdf > 0.0, "{ph:?}: {w} {pdf}");
    }
}

// -- the Mie approximation -------------------------------------------------

/// Jendersie and d'Eon 2023, supplement Eqs. 7-10 (droplets of 5 to 50
/// micrometres).
fn mie_large_ref(d: f64) -> [f64; 4] {
    [
        (-0.0990567 / (d - 1.67154)).exp(),
        (-2.20679 / (d + 3.91029) - 0.428934).exp(),
        (3.62489 - 8.29288 / (d + 5.52825)).exp(),
        (-0.599085 / (d - 0.641583) - 0.665888).exp(),
    ]
}

#[test]
fn mie_fit_follows_the_paper_and_its_mixture_is_a_phase_function() {
    for d in [5.0f32, 10.0, 20.0, 50.0] {
        let f = mie_fit(d);
        let want = mie_large_ref(d as f64);
        for (got, want) in [f.g_hg, f.g_d, f.alpha, f.w_d].into_iter().zip(want) {
            assert!((got as f64 - want).abs() < 1e-5 * want.abs().max(1.0), "d {d}: {f:?} vs {want}");
        }
    }
    // The fit is continuous enough across its pieces to stay a valid
    // mixture everywhere: weights in [0, 1], |g| < 1, alpha >= 0.
    for i in 0..=500 {
        let f = mie_fit(i as f32 * 0.1);
        assert!(
            (0.0..=1.0).contains(&f.w_d) && f.g_hg.abs() < 1.0 && f.g_d.abs() < 1.0 && f.alpha >= 0.0,
            "{f:?}"
        );
    }
    for d in [0.05f32, 1.0, 3.0, 10.0] {
        let f = mie_fit(d);
        let mut c = MediumCoefficients::default();
        c.lobes[0] =
            Lobe { sigma_s: Rgb::splat(1.0 - f.w_d), phase: Phase::from_closure(kind::HG, f.g_hg, 0.0) };
        c.lobes[1] =
            Lobe { sigma_s: Rgb::splat(f.w_d), phase: Phase::from_closure(kind::DRAINE, f.g_d, f.alpha) };
        c.lobe_count = 2;
        let mix_ref = |s: f64| {
            let mu = 1.0 - 2.0 * s;
            (1.0 - f.w_d as f64) * hg_ref(f.g_hg as f64, mu)
                + f.w_d as f64 * draine_ref(f.g_d as f64, f.alpha as f64, mu)
        };
        let total = s_integral(mix_ref, 1e-12, 1.0, 4000);
        assert!((total - 1.0).abs() < 1e-4, "d {d}: {total}");
        let name = format!("mie({d})");
        chi_square(
            &name,
            |d0, u| {
                let (w, f, pdf) = c.sample_phase(d0, u[2], [u[0], u[1]]).expect("a sample");
                let (f2, pdf2) = c.phase_eval(d0, w);
                assert_eq!(f, f2);
                (w, pdf, pdf2)
            },
            mix_ref,
            &edges(true),
        );
    }
}
