//! Deterministic low-discrepancy sampling: padded Owen-scrambled Sobol
//! (Burley 2020, the `sobol_burley` crate; pbrt-v4's `PaddedSobolSampler`).
//!
//! Dimensions are consumed in pairs. Pair `k` of a pixel's sample `i` is
//! point `i` of the first two Sobol dimensions, with the sample index
//! shuffled and the values Owen-scrambled by a hash of (scene seed, pixel,
//! k). Each pair is therefore a (0,2)-sequence (every power-of-two prefix
//! is stratified in 2D) and different pairs are statistically independent.
//! This "padding" avoids the correlations between higher Sobol dimensions
//! of one scrambled sequence (dimensions 0 and 4 of a single
//! `sobol_burley` sequence track each other closely, which biased
//! light sampling in an early version).
//!
//! Values depend only on (seed, pixel, sample index, dimension), never on
//! the thread or tile that computes them, so an image is bit-identical at
//! any thread count.
//!
//! Dimension allocation (each `get1` consumes one dimension; `get2` first
//! aligns to an even dimension so its two values form one stratified pair):
//!
//! | dims | use |
//! |---|---|
//! | 0, 1 | position inside the pixel (box filter) |
//! | 2, 3 | lens position (thin lens) |
//! | 4 | time in the shutter interval |
//! | 6 + 20 k .. 6 + 20 k + 10 | the event at path vertex k (k >= 1): light selection, light sample (pair), lobe choice, phase/BSDF sample (pair), Russian roulette |
//! | 6 + 20 k + 10 .. 6 + 20 (k+1) | the ray leaving vertex k: march jitter, the ray estimator of local lights, free flight (tentative collisions) |
//!
//! The integrator calls [`Sampler::start_vertex`] before tracing the ray
//! leaving vertex k and [`Sampler::start_event`] at the event that ends it,
//! so an event's dimensions do not shift with how many numbers the ray
//! before it consumed (the number of tentative collisions varies from
//! sample to sample; a shifting light sample loses its stratification,
//! which showed as a noisy ground behind every voxel volume). Past a
//! part's budget, and from [`AUX_BASE`] on, values come from a counter-based hash
//! of (seed, pixel, sample index, dimension, vertex): still a pure function
//! of the same inputs, and distinct per vertex, so a vertex that overruns
//! its budget never replays the numbers of the next vertex's overrun.
//!
//! Within an event the dimensions are fixed ([`EV_LIGHT_SELECT`] ..
//! [`EV_RR`]): the integrator jumps to each with [`Sampler::at_event`], so
//! a shadow ray's transmittance estimate, which draws from the hashed
//! stream ([`Sampler::hashed`]) in between, never shifts the phase
//! sample's dimensions.
//!
//! [`Sampler::hashed`] is the cheap stream for numbers whose
//! stratification buys nothing: tentative collisions after a ray's first
//! and transmittance estimators. One SplitMix64 step of a key made once
//! per part (vertex ray or event), about a tenth of a scrambled Sobol
//! value's cost; still a pure function of (seed, pixel, sample index,
//! part, draw).
//!
//! Vertices from [`SOBOL_VERTICES`] on draw every number from the hashed
//! stream.
//!
//! Sobol supports 2^16 samples per pixel; scenes are validated against
//! [`MAX_SPP`].

use crate::math::mix64;

/// Largest samples-per-pixel count the sequence supports.
pub const MAX_SPP: u32 = 1 << 16;
/// First dimension of path vertex 0.
pub const VERTEX_BASE: u32 = 6;
/// Dimensions reserved per path vertex (its event, then its ray).
pub const VERTEX_DIMS: u32 = 20;
/// Of those, the event's.
pub const EVENT_DIMS: u32 = 10;
/// Path vertices whose dimensions come from the Sobol sequence; later
/// vertices draw from the hashed stream. Stratification pays in the first
/// dimensions of a path (the pixel, the first flight, the first events)
/// and hardly at all deep in a multiply scattered path, where a scrambled
/// Sobol value (~240 instructions) cost 9% of a cloud's render.
pub const SOBOL_VERTICES: u32 = 3;
/// The first dimension past the Sobol-sampled vertices.
const SOBOL_END: u32 = VERTEX_BASE + SOBOL_VERTICES * VERTEX_DIMS;
/// Dimensions from here on are hashed (auxiliary estimates such as the
/// camera ray's transmittance for alpha).
pub const AUX_BASE: u32 = 1 << 30;

/// The event's dimensions, as offsets from its first (see the module
/// docs): light selection, the light sample (a pair), the lobe choice,
/// the phase or BSDF sample (a pair), Russian roulette.
pub const EV_LIGHT_SELECT: u32 = 0;
pub const EV_LIGHT: u32 = 2;
pub const EV_LOBE: u32 = 4;
pub const EV_PHASE: u32 = 6;
pub const EV_RR: u32 = 8;

const GOLDEN: u64 = 0x9e3779b97f4a7c15;

#[derive(Clone, Debug)]
pub struct Sampler {
    seed: u32,
    hash_seed: u64,
    index: u32,
    dim: u32,
    /// First dimension of the current part (event or vertex ray).
    part_start: u32,
    vertex_end: u32,
    /// Hash key of the current part: the base of its hashed values.
    part_key: u64,
    /// Draws from the hashed stream in the current part.
    hashed_draws: u64,
}

impl Sampler {
    /// The sampler for sample `index` of pixel (`x`, `y`) under scene `seed`.
    pub fn new(seed: u64, x: u32, y: u32, index: u32) -> Sampler {
        let h = mix64(seed ^ mix64(((x as u64) << 32 | y as u64) ^ 0x5bd1e995));
        let mut s = Sampler {
            seed: h as u32,
            hash_seed: mix64(h),
            index,
            dim: 0,
            part_start: 0,
            vertex_end: VERTEX_BASE,
            part_key: 0,
            hashed_draws: 0,
        };
        s.rekey();
        s
    }

    /// The part changed: a new hash key (distinct per vertex, so a vertex
    /// that overruns its budget never replays the numbers of the next
    /// vertex's overrun; that once correlated a dense medium's shadow
    /// rays with the next free flight and biased a white furnace bright).
    fn rekey(&mut self) {
        self.part_key = mix64(
            self.hash_seed
                ^ mix64((self.index as u64) << 32 | self.part_start as u64)
                ^ (self.vertex_end as u64).wrapping_mul(GOLDEN),
        );
        self.hashed_draws = 0;
    }

    /// Jump to the dimensions of the ray leaving path vertex `k` (vertex 0
    /// is the camera).
    pub fn start_vertex(&mut self, k: u32) {
        let base = VERTEX_BASE.saturating_add(k.saturating_mul(VERTEX_DIMS));
        self.dim = base.saturating_add(EVENT_DIMS);
        self.part_start = self.dim;
        self.vertex_end = base.saturating_add(VERTEX_DIMS);
        self.rekey();
    }

    /// Jump to the dimensions of the scattering event at path vertex `k`.
    pub fn start_event(&mut self, k: u32) {
        self.dim = VERTEX_BASE.saturating_add(k.saturating_mul(VERTEX_DIMS));
        self.part_start = self.dim;
        self.vertex_end = self.dim.saturating_add(EVENT_DIMS);
        self.rekey();
    }

    /// Jump to dimension `offset` of the current event (`EV_*`).
    pub fn at_event(&mut self, offset: u32) {
        self.dim = self.part_start.saturating_add(offset);
    }

    /// Set the next dimension explicitly (camera dims 0..5, or
    /// [`AUX_BASE`] and beyond for auxiliary estimates, which are hashed
    /// with a key of their own).
    pub fn set_dimension(&mut self, d: u32) {
        self.dim = d;
        self.part_start = d;
        self.rekey();
    }

    /// Next value in [0, 1).
    pub fn get1(&mut self) -> f32 {
        let d = self.dim;
        self.dim = self.dim.wrapping_add(1);
        let in_budget = d < VERTEX_BASE || (d < self.vertex_end && d < SOBOL_END);
        if in_budget && self.index < MAX_SPP {
            let pair_seed = mix64(self.hash_seed ^ (d as u64 >> 1).wrapping_mul(GOLDEN)) as u32;
            sobol_burley::sample(self.index, d & 1, pair_seed ^ self.seed)
        } else {
            self.hashed()
        }
    }

    /// Next value in [0, 1) of the current part's hashed stream (module
    /// docs): no stratification, no dimension consumed.
    #[inline]
    pub fn hashed(&mut self) -> f32 {
        self.hashed_draws += 1;
        let h = mix64(self.part_key.wrapping_add(self.hashed_draws.wrapping_mul(GOLDEN)));
        // 24 high bits -> exactly representable float in [0, 1).
        (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Two values forming one stratified pair (aligns to an even
    /// dimension first).
    pub fn get2(&mut self) -> [f32; 2] {
        self.dim = self.dim.wrapping_add(self.dim & 1);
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

    /// Two consecutive vertices that both overrun their budget draw
    /// different numbers at the same dimension (they once shared them,
    /// which correlated a dense medium's shadow rays with the next free
    /// flight and biased a white furnace bright).
    #[test]
    fn overrun_values_differ_between_vertices() {
        let mut s = Sampler::new(3, 1, 2, 5);
        s.start_vertex(0);
        let first: Vec<u32> = (0..64).map(|_| s.get1().to_bits()).collect();
        s.start_vertex(1);
        let second: Vec<u32> = (0..64).map(|_| s.get1().to_bits()).collect();
        // Vertex 0's ray draws dimensions 16, 17, ... (from 26 on an
        // overrun); vertex 1's ray draws 36, 37, ... (from 46 on an
        // overrun). Where both overrun at one dimension they must differ.
        let shared = (30..64).filter(|&k| first[k] == second[k - 20]).count();
        assert_eq!(shared, 0);
        // And an event's overrun is not its ray's.
        s.start_event(1);
        let event: Vec<u32> = (0..64).map(|_| s.get1().to_bits()).collect();
        // (Event 1 draws 26, 27, ..., from 36 on an overrun.)
        let shared = (20..64).filter(|&k| event[k] == second[k - 10]).count();
        assert_eq!(shared, 0);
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

    /// No two of the first 40 dimensions are correlated: |Pearson r| < 0.15
    /// over 1024 samples (for independent uniforms the standard deviation
    /// of r is 1/32; the largest of 780 pairs is typically ~3.4 sigma, so
    /// 0.15 = 4.8 sigma flags real correlation only).
    #[test]
    fn dimensions_are_uncorrelated() {
        let n = 1024;
        let d = 40;
        let mut v = vec![vec![0.0f64; n]; d];
        for i in 0..n {
            let mut s = Sampler::new(3, 7, 9, i as u32);
            s.start_vertex(0);
            s.set_dimension(0);
            for row in v.iter_mut() {
                row[i] = s.get1() as f64;
            }
        }
        for a in 0..d {
            for b in a + 1..d {
                let (ma, mb) = (v[a].iter().sum::<f64>() / n as f64, v[b].iter().sum::<f64>() / n as f64);
                let cov: f64 = (0..n).map(|i| (v[a][i] - ma) * (v[b][i] - mb)).sum();
                let va: f64 = v[a].iter().map(|x| (x - ma).powi(2)).sum();
                let vb: f64 = v[b].iter().map(|x| (x - mb).powi(2)).sum();
                let r = cov / (va * vb).sqrt();
                assert!(r.abs() < 0.15, "dims {a} and {b}: r = {r}");
            }
        }
    }

    #[test]
    fn pixels_get_different_sequences() {
        let mut a = Sampler::new(1, 0, 0, 0);
        let mut b = Sampler::new(1, 1, 0, 0);
        assert_ne!(a.get1(), b.get1());
    }
}
