//! OSL's `spline` and `splineinverse`, following OSL's
//! `src/liboslexec/splineimpl.h` (basis matrices, segment count, clamping,
//! the constant basis) and OpenImageIO's `fmath.h` `invert` (the root finder
//! behind `splineinverse`).
//!
//! Invariants and OSL's rules, reproduced exactly:
//! - `x` is clamped to [0, 1] (NaN goes to 0, as OIIO's `clamp` does).
//! - With `n` knots and the basis step `s` (1 for catmull-rom, bspline,
//!   linear, constant; 2 for hermite; 3 for bezier) there are
//!   `(n - 4) / s + 1` segments; segment `i` uses knots `i*s .. i*s+3`.
//! - An unknown basis name means "linear", as in OSL.
//! - "constant" returns knot `segment + 1` (no interpolation).
//! - Fewer than 4 knots is invalid in OSL (it would read out of bounds);
//!   here it returns 0 (or, for `splineinverse`, 0) instead of panicking.
//!   The checker should diagnose constant-size arrays that short.
//! - The cubic is evaluated as `((tk0*x + tk1)*x + tk2)*x + tk3` with
//!   `tk[k] = b[k][0]*P0 + b[k][1]*P1 + b[k][2]*P2 + b[k][3]*P3`, in f32,
//!   in that order, so results are bit-equal to OSL's.

/// A spline basis of OSL's `spline(basis, ...)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Basis {
    CatmullRom,
    Bezier,
    BSpline,
    Hermite,
    Linear,
    Constant,
}

impl Basis {
    /// OSL's `basis_type_of`: the named basis, defaulting to linear for any
    /// other name.
    pub fn from_name(name: &str) -> Basis {
        match name {
            "catmull-rom" => Basis::CatmullRom,
            "bezier" => Basis::Bezier,
            "bspline" => Basis::BSpline,
            "hermite" => Basis::Hermite,
            "constant" => Basis::Constant,
            _ => Basis::Linear,
        }
    }

    /// Whether `name` is one of OSL's basis names (so a checker can warn
    /// about names that silently mean "linear").
    pub fn is_known_name(name: &str) -> bool {
        matches!(name, "catmull-rom" | "bezier" | "bspline" | "hermite" | "linear" | "constant")
    }

    /// Knots to advance per segment.
    pub fn step(self) -> usize {
        match self {
            Basis::Bezier => 3,
            Basis::Hermite => 2,
            _ => 1,
        }
    }

    // The entries are written as OSL writes them (`2.0f/2.0f` etc.).
    #[allow(clippy::eq_op)]
    fn matrix(self) -> [[f32; 4]; 4] {
        match self {
            Basis::CatmullRom => [
                [-1.0 / 2.0, 3.0 / 2.0, -3.0 / 2.0, 1.0 / 2.0],
                [2.0 / 2.0, -5.0 / 2.0, 4.0 / 2.0, -1.0 / 2.0],
                [-1.0 / 2.0, 0.0 / 2.0, 1.0 / 2.0, 0.0 / 2.0],
                [0.0 / 2.0, 2.0 / 2.0, 0.0 / 2.0, 0.0 / 2.0],
            ],
            Basis::Bezier => {
                [[-1.0, 3.0, -3.0, 1.0], [3.0, -6.0, 3.0, 0.0], [-3.0, 3.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
            }
            Basis::BSpline => [
                [-1.0 / 6.0, 3.0 / 6.0, -3.0 / 6.0, 1.0 / 6.0],
                [3.0 / 6.0, -6.0 / 6.0, 3.0 / 6.0, 0.0 / 6.0],
                [-3.0 / 6.0, 0.0 / 6.0, 3.0 / 6.0, 0.0 / 6.0],
                [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0, 0.0 / 6.0],
            ],
            Basis::Hermite => {
                [[2.0, 1.0, -2.0, 1.0], [-3.0, -2.0, 3.0, -1.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
            }
            Basis::Linear => {
                [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, -1.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
            }
            Basis::Constant => [[0.0; 4]; 4],
        }
    }

    /// Number of segments for `n >= 4` knots.
    fn segments(self, n: usize) -> usize {
        (n - 4) / self.step() + 1
    }
}

/// OIIO `clamp(a, lo, hi)`: `a >= lo ? (a <= hi ? a : hi) : lo`, so NaN
/// gives `lo`.
#[inline]
fn clamp01(a: f32) -> f32 {
    if a >= 0.0 { if a <= 1.0 { a } else { 1.0 } } else { 0.0 }
}

/// Segment index and position within it; `None` if fewer than 4 knots.
#[inline]
fn locate(basis: Basis, x: f32, n: usize) -> Option<(usize, f32)> {
    if n < 4 {
        return None;
    }
    let nsegs = basis.segments(n);
    let x = clamp01(x) * nsegs as f32;
    // x is in [0, nsegs], so the truncating cast is a floor and in range.
    let seg = (x as usize).min(nsegs - 1);
    Some((seg, x - seg as f32))
}

/// The knots OSL's explicit-count form `spline(basis, x, nknots, knots)`
/// uses: the first `nknots` elements, with `nknots` clamped to
/// `[0, knots.len()]` so a bad count can never read out of bounds.
pub fn knots_prefix<T>(knots: &[T], nknots: i32) -> &[T] {
    let n = usize::try_from(nknots).unwrap_or(0).min(knots.len());
    &knots[..n]
}

/// `spline(basis, x, knots)` for float knots.
pub fn spline(basis: Basis, x: f32, knots: &[f32]) -> f32 {
    let Some((seg, t)) = locate(basis, x, knots.len()) else {
        return 0.0;
    };
    if basis == Basis::Constant {
        return knots[seg + 1];
    }
    let s = seg * basis.step();
    let p = [knots[s], knots[s + 1], knots[s + 2], knots[s + 3]];
    let b = basis.matrix();
    let tk = b.map(|r| r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + r[3] * p[3]);
    ((tk[0] * t + tk[1]) * t + tk[2]) * t + tk[3]
}

/// `spline(basis, x, knots)` for triple (color, point, vector) knots:
/// the float spline per component (OSL's Color3 arithmetic is per
/// component with the same operation order).
pub fn spline3(basis: Basis, x: f32, knots: &[[f32; 3]]) -> [f32; 3] {
    let Some((seg, t)) = locate(basis, x, knots.len()) else {
        return [0.0; 3];
    };
    if basis == Basis::Constant {
        return knots[seg + 1];
    }
    let s = seg * basis.step();
    let b = basis.matrix();
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let p = [knots[s][c], knots[s + 1][c], knots[s + 2][c], knots[s + 3][c]];
        let tk = b.map(|r| r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + r[3] * p[3]);
        *o = ((tk[0] * t + tk[1]) * t + tk[2]) * t + tk[3];
    }
    out
}

/// OIIO `invert`: regula falsi for 3/4 of `maxiters`, then bisection;
/// returns `(x, bracketed)`.
fn invert(f: impl Fn(f32) -> f32, y: f32, mut xmin: f32, mut xmax: f32) -> (f32, bool) {
    const MAXITERS: i32 = 32;
    const EPS: f32 = 1.0e-6;
    let (mut v0, mut v1) = (f(xmin), f(xmax));
    let mut x = xmin;
    let increasing = v0 < v1;
    let (vmin, vmax) = if increasing { (v0, v1) } else { (v1, v0) };
    let bracketed = y >= vmin && y <= vmax;
    if !bracketed {
        return (if (y < vmin) == increasing { xmin } else { xmax }, false);
    }
    if (v0 - v1).abs() < EPS {
        return (x, true);
    }
    let rfiters = (3 * MAXITERS) / 4;
    for iters in 0..MAXITERS {
        let mut t = 0.5;
        if iters < rfiters {
            t = (y - v0) / (v1 - v0);
            if t <= 0.0 || t >= 1.0 {
                t = 0.5;
            }
        }
        x = xmin * (1.0 - t) + xmax * t;
        let v = f(x);
        if (v < y) == increasing {
            xmin = x;
            v0 = v;
        } else {
            xmax = x;
            v1 = v;
        }
        if (xmax - xmin).abs() < EPS || (v - y).abs() < EPS {
            return (x, true);
        }
    }
    (x, true)
}

/// `splineinverse(basis, y, knots)`: the `x` in [0, 1] with
/// `spline(basis, x, knots) == y`, found segment by segment as OSL does
/// (monotonic knots can still give a non-monotonic curve). Out-of-range `y`
/// clamps to 0 or 1 by the end knots' order.
pub fn splineinverse(basis: Basis, y: f32, knots: &[f32]) -> f32 {
    let n = knots.len();
    if n < 4 {
        return 0.0;
    }
    let step = basis.step();
    let (lo, hi) = if step == 1 { (1, n - 2) } else { (0, n - 1) };
    let increasing = knots[1] < knots[n - 2];
    if increasing {
        if y <= knots[lo] {
            return 0.0;
        }
        if y >= knots[hi] {
            return 1.0;
        }
    } else {
        if y >= knots[lo] {
            return 0.0;
        }
        if y <= knots[hi] {
            return 1.0;
        }
    }
    let nsegs = basis.segments(n);
    let nseginv = 1.0 / nsegs as f32;
    let mut r0 = 0.0f32;
    let mut x = 0.0;
    for s in 0..nsegs {
        let r1 = nseginv * (s + 1) as f32;
        let (xs, brack) = invert(|x| spline(basis, x, knots), y, r0, r1);
        x = xs;
        if brack {
            return x;
        }
        r0 = r1;
    }
    x
}
