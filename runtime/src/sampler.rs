//! Deterministic low-discrepancy sampling: Owen-scrambled Sobol
//! (Burley 2020, the `sobol_burley` crate).
//!
//! A pixel's sample `i` is a point of one Owen-scrambled Sobol sequence whose
//! scrambling seed is a hash of (scene seed, pixel x, pixel y): values depend
//! only on (seed, pixel, sample index, dimension), never on the thread or
//! tile that computes them, so an image is bit-identical at any thread count.
//!
//! Dimension allocation (each `get` consumes the next dimension):
//!
//! | dims | use |
//! |---|---|
//! | 0, 1 | position inside the pixel (box filter) |
//! | 2, 3 | lens position (thin lens) |
//! | 4 | time in the shutter interval |
//! | 5 + 12 k .. 5 + 12 (k+1) | path vertex k: free-flight and event choice (4), light selection + light sample (3), phase/BSDF sample (2), Russian roulette (1), spare (2) |
//!
//! The integrator calls [`Sampler::start_vertex`] at every path vertex so a
//! vertex's dimensions do not shift with how many numbers the previous vertex
//! consumed (e.g. the number of tentative collisions). Inside a vertex, free
//! flight may consume an unbounded count of numbers; past the vertex's
//! budget, and past the 256 tabulated Sobol dimensions, values come from a
//! counter-based hash (still a pure function of the same inputs), which is
//! the standard "padding" with independent random numbers.
//!
//! Sobol supports 2^16 samples per pixel; scenes are validated against
//! [`MAX_SPP`].

use crate::math::mix64;

/// Largest samples-per-pixel count the sequence supports.
pub const MAX_SPP: u32 = 1 << 16;
/// First dimension of path vertex 0.
pub const VERTEX_BASE: u32 = 5;
/// Dimensions reserved per path vertex.
pub const VERTEX_DIMS: u32 = 12;
const SOBOL_DIMS: u32 = 256;
/// Dimensions from here on are hashed (auxiliary estimates such as the
/// camera ray's transmittance for alpha).
pub const AUX_BASE: u32 = 1 << 30;

#[derive(Clone, Debug)]
pub struct Sampler {
    seed: u32,
    hash_seed: u64,
    index: u32,
    dim: u32,
    vertex_end: u32,
}

impl Sampler {
    /// The sampler for sample `index` of pixel (`x`, `y`) under scene `seed`.
    pub fn new(seed: u64, x: u32, y: u32, index: u32) -> Sampler {
        let h = mix64(seed ^ mix64(((x as u64) << 32 | y as u64) ^ 0x5bd1e995));
        Sampler { seed: h as u32, hash_seed: mix64(h), index, dim: 0, vertex_end: VERTEX_BASE }
    }

    /// Jump to the dimensions of path vertex `k`.
    pub fn start_vertex(&mut self, k: u32) {
        self.dim = VERTEX_BASE.saturating_add(k.saturating_mul(VERTEX_DIMS));
        self.vertex_end = self.dim.saturating_add(VERTEX_DIMS);
    }

    /// Set the next dimension explicitly (camera dims 0..5).
    pub fn set_dimension(&mut self, d: u32) {
        self.dim = d;
    }

    /// Next value in [0, 1).
    pub fn get1(&mut self) -> f32 {
        let d = self.dim;
        self.dim = self.dim.wrapping_add(1);
        let in_budget = d < VERTEX_BASE || d < self.vertex_end;
        if in_budget && d < SOBOL_DIMS && self.index < MAX_SPP {
            sobol_burley::sample(self.index, d, self.seed)
        } else {
            let h = mix64(self.hash_seed ^ mix64((self.index as u64) << 32 | d as u64));
            // 24 high bits -> exactly representable float in [0, 1).
            (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
        }
    }

    pub fn get2(&mut self) -> [f32; 2] {
        [self.get1(), self.get1()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_in_range() {
        let mut a = Sampler::new(7, 3, 4, 11);
        let mut b = Sampler::new(7, 3, 4, 11);
        for _ in 0..600 {
            let (x, y) = (a.get1(), b.get1());
            assert_eq!(x.to_bits(), y.to_bits());
            assert!((0.0..1.0).contains(&x));
        }
    }

    /// The first two dimensions over 256 samples are stratified: each of the
    /// 16x16 cells holds exactly one point (a (0,2)-sequence property that
    /// Owen scrambling preserves). Plain random points would fail this.
    #[test]
    fn pixel_dims_are_stratified() {
        let mut cells = [0u32; 256];
        for i in 0..256 {
            let mut s = Sampler::new(1, 10, 20, i);
            let [u, v] = s.get2();
            cells[(u * 16.0) as usize * 16 + (v * 16.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| c == 1));
    }

    #[test]
    fn pixels_get_different_sequences() {
        let mut a = Sampler::new(1, 0, 0, 0);
        let mut b = Sampler::new(1, 1, 0, 0);
        assert_ne!(a.get1(), b.get1());
    }
}
