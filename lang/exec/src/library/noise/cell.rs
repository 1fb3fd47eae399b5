//! Cell and hash noise (oslnoise.h `CellNoise`, `HashNoise`).

use super::hash::*;

#[inline(always)]
pub(super) fn cell_key(x: f32) -> u32 {
    ifloor(x) as u32
}

#[inline(always)]
pub(super) fn hash_key(x: f32) -> u32 {
    x.to_bits()
}

/// oslnoise.h `inthashVec`: the keys hashed with one more key, the seed
/// 0, 1 or 2, per channel. (OSL unrolls the 3-key case as one `bjmix` and
/// three `bjfinal`s with the seed added to `a`; that equals this.)
#[inline(always)]
pub(super) fn hashvec(keys: &[u32]) -> [f32; 3] {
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
