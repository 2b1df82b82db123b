//! Explicit removal of the mean or a straight line before spectral analysis.
//!
//! Nothing in [`crate::dsp`] removes a mean behind the caller's back: every
//! function that transforms data takes a [`Detrend`].

use serde::{Deserialize, Serialize};

/// What to remove from each series before its DFT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detrend {
    /// Use the data as they are (R astsa's `specenv`: `detrend = FALSE`, `demean = FALSE`).
    None,
    /// Subtract the sample mean (the thesis's normalisation, §2.2.3).
    Mean,
    /// Subtract the least-squares line a + b·t, t = 0 … n − 1.
    Linear,
}

/// `x` with the mean or the least-squares line removed (a copy).
pub fn detrend(x: &[f64], mode: Detrend) -> Vec<f64> {
    let mut y = x.to_vec();
    detrend_in_place(&mut y, mode);
    y
}

/// Remove the mean or the least-squares line from `x` in place.
/// An empty slice is left alone; a single sample becomes 0 for `Mean` and `Linear`.
pub fn detrend_in_place(x: &mut [f64], mode: Detrend) {
    let n = x.len();
    if n == 0 {
        return;
    }
    match mode {
        Detrend::None => {}
        Detrend::Mean => {
            let mean = super::sum_by(x, |v| v) / n as f64;
            x.iter_mut().for_each(|v| *v -= mean);
        }
        Detrend::Linear => {
            let mean = super::sum_by(x, |v| v) / n as f64;
            // Centred time u = t − (n−1)/2 makes slope and intercept uncorrelated.
            let c = (n as f64 - 1.0) / 2.0;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (t, v) in x.iter().enumerate() {
                let u = t as f64 - c;
                sxy += u * (v - mean);
                sxx += u * u;
            }
            let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
            for (t, v) in x.iter_mut().enumerate() {
                *v -= mean + slope * (t as f64 - c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_line() {
        let x: Vec<f64> = (0..50).map(|t| 3.0 - 0.25 * t as f64).collect();
        assert!(detrend(&x, Detrend::Linear).iter().all(|v| v.abs() < 1e-12));
        let m = detrend(&x, Detrend::Mean);
        assert!(m.iter().sum::<f64>().abs() < 1e-10);
        assert_eq!(detrend(&x, Detrend::None), x);
        assert_eq!(detrend(&[5.0], Detrend::Linear), vec![0.0]);
    }
}
