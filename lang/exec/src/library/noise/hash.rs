//! Hashing and lattice helpers shared by every noise: Bob Jenkins' lookup3 mixing (OpenImageIO `hash.h`, `bjhash::bjmix/bjfinal`).
//! Also the float bits and floor helpers. A leaf: imports nothing of the
//! other noise modules.

#[inline(always)]
pub(super) fn bjmix(a: &mut u32, b: &mut u32, c: &mut u32) {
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
pub(super) fn bjfinal(mut a: u32, mut b: u32, mut c: u32) -> u32 {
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
pub(super) const fn start(len: u32) -> u32 {
    0xdead_beef_u32.wrapping_add(len << 2).wrapping_add(13)
}

/// oslnoise.h `inthash` of 1 to 5 keys: lookup3 `hashword`. Keys go in
/// three at a time, with a `bjmix` between groups; the last 1-3 keys are
/// added to `c`, `b`, `a` (lookup3's fall-through switch) before `bjfinal`.
/// Inlined with a constant key count, the loop unrolls to OSL's
/// hand-unrolled sequence.
#[inline(always)]
pub(super) fn inthash(keys: &[u32]) -> u32 {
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
pub(super) fn inthash_last<const M: usize>(keys: &[u32], lasts: [u32; M]) -> [u32; M] {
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
pub(super) fn each<const N: usize, T: Copy, U: Copy + Default>(a: [T; N], f: impl Fn(T) -> U) -> [U; N] {
    let mut out = [U::default(); N];
    for i in 0..N {
        out[i] = f(a[i]);
    }
    out
}

/// oslnoise.h `bits_to_01`: the u32 is first rounded to float, then scaled
/// by the float nearest 1/(2^32-1), so the result is in [0, 1].
#[inline(always)]
pub(super) fn bits_to_01(bits: u32) -> f32 {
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
pub(super) fn ifloor(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x { i.saturating_sub(1) } else { i }
}

#[inline(always)]
pub(super) fn floorfrac(x: f32) -> (i32, f32) {
    let i = ifloor(x);
    (i, x - i as f32)
}

/// oslnoise.h `PeriodicAdaptionOf::wrap`: `s - p*floor(s/p)` with
/// `p = max(floor(period), 1)`.
#[inline(always)]
pub(super) fn wrap(s: f32, period: f32) -> f32 {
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
pub(super) fn wrap_each<const N: usize>(s: [f32; N], periods: [f32; N]) -> [f32; N] {
    std::array::from_fn(|i| wrap(s[i], periods[i]))
}

/// OSL's unsigned mapping `0.5 * (n + 1)`.
#[inline(always)]
pub(super) fn unsigned(n: f32) -> f32 {
    0.5 * (n + 1.0)
}
