//! Fixtures shared by the unit tests.

use rand::{Rng, SeedableRng};

/// `n` standard normal deviates from `rng`.
pub(crate) fn noise_from(n: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
    (0..n).map(|_| rng.sample::<f64, _>(rand_distr::StandardNormal)).collect()
}

/// `n` standard normal deviates, seeded.
pub(crate) fn noise(n: usize, seed: u64) -> Vec<f64> {
    noise_from(n, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
}
