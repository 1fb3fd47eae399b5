//! Sample statistics for statistical tests (the mean, the unbiased
//! variance and the standard error of the mean, per channel) and image
//! comparison (mean and RMSE over pixels and channels).

/// Running sums of `N`-channel samples.
#[derive(Copy, Clone, Debug)]
pub struct Moments<const N: usize> {
    n: u64,
    sum: [f64; N],
    sum2: [f64; N],
}

impl<const N: usize> Default for Moments<N> {
    fn default() -> Self {
        Moments { n: 0, sum: [0.0; N], sum2: [0.0; N] }
    }
}

impl<const N: usize> Moments<N> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add(&mut self, x: [f64; N]) {
        self.n += 1;
        for ((s, s2), x) in self.sum.iter_mut().zip(&mut self.sum2).zip(x) {
            *s += x;
            *s2 += x * x;
        }
    }

    pub fn count(&self) -> u64 {
        self.n
    }

    pub fn mean(&self) -> [f64; N] {
        let n = self.n as f64;
        self.sum.map(|s| s / n)
    }

    /// The unbiased sample variance (`n / (n - 1)` times the mean square
    /// deviation), never negative.
    pub fn variance(&self) -> [f64; N] {
        let n = self.n as f64;
        let m = self.mean();
        std::array::from_fn(|c| (self.sum2[c] / n - m[c] * m[c]).max(0.0) * n / (n - 1.0))
    }

    /// The standard error of the mean, `sqrt(variance / n)`.
    pub fn std_error(&self) -> [f64; N] {
        let n = self.n as f64;
        self.variance().map(|v| (v / n).sqrt())
    }
}

/// The mean over the pixels and channels of an RGB image.
pub fn mean_rgb(img: &[[f32; 3]]) -> f64 {
    img.iter().map(|p| p.iter().map(|&v| v as f64).sum::<f64>()).sum::<f64>() / (3 * img.len()) as f64
}

/// The RMSE between two RGB images over their pixels and channels.
pub fn rmse_rgb(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    assert_eq!(a.len(), b.len(), "images of different sizes");
    let s: f64 =
        a.iter().zip(b).map(|(p, q)| (0..3).map(|c| (p[c] as f64 - q[c] as f64).powi(2)).sum::<f64>()).sum();
    (s / (3 * a.len()) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_of_a_known_sample() {
        let mut m = Moments::<1>::new();
        for x in [1.0, 2.0, 3.0, 4.0] {
            m.add([x]);
        }
        assert_eq!(m.mean(), [2.5]);
        assert!((m.variance()[0] - 5.0 / 3.0).abs() < 1e-12);
        assert!((m.std_error()[0] - (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn image_mean_and_rmse() {
        let a = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];
        let b = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        assert_eq!(mean_rgb(&a), 0.5);
        assert!((rmse_rgb(&a, &b) - 0.5f64.sqrt()).abs() < 1e-12);
    }
}
