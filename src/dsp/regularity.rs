//! Period and regularity of an oscillation from the zero crossings of the
//! autocorrelation function (Thornhill, Huang & Zhang 2003), used for the
//! regulatory-layer oscillation index of the audit (§7.4.2) and for the
//! simulator's ground truth.

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt())
}

/// Longest record whose autocorrelation is summed lag by lag.
const DIRECT_MAX: usize = 4096;

/// The autocorrelation sums Σₖ d(k) d(k + lag) of `d` at lags 0..n by FFT, zero-padded
/// to at least 2n so that it is not circular.
fn acf_fft(d: &[f64]) -> Vec<f64> {
    use realfft::RealFftPlanner;
    let n = d.len();
    let n_fft = super::fourier::next_fast_len(2 * n);
    let mut planner = RealFftPlanner::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(n_fft), planner.plan_fft_inverse(n_fft));
    let mut buf = vec![0.0; n_fft];
    buf[..n].copy_from_slice(d);
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut buf, &mut spec).expect("buffer lengths come from the plan");
    for c in &mut spec {
        *c = realfft::num_complex::Complex::new(c.norm_sqr(), 0.0);
    }
    inv.process(&mut spec, &mut buf).expect("buffer lengths come from the plan");
    buf.truncate(n);
    // realfft's inverse is unnormalised.
    let scale = 1.0 / n_fft as f64;
    buf.iter_mut().for_each(|v| *v *= scale);
    buf
}

/// Period (s) and regularity of the oscillation in `x` (sample period
/// `dt` s) from the zero crossings of its autocorrelation function
/// (Thornhill, Huang & Zhang 2003): with up to eleven crossings, the period
/// estimates Tᵢ = 2(τᵢ₊₁ − τᵢ) give T = mean(Tᵢ) and r = mean(Tᵢ)/(3 std(Tᵢ)).
/// White noise only affects lag 0, so it does not hide a limit cycle.
/// `None` when there are fewer than four crossings within a third of the
/// record.
pub fn oscillation_period(x: &[f64], dt: f64) -> Option<(f64, f64)> {
    let n = x.len();
    let (m, _) = mean_std(x);
    let d: Vec<f64> = x.iter().map(|v| v - m).collect();
    let r0: f64 = d.iter().map(|v| v * v).sum();
    if n < 8 || r0 <= 0.0 {
        return None;
    }
    // Short records lag by lag, stopping at the eleventh crossing; long ones
    // by FFT: a record without an oscillation has no crossing to stop at,
    // and n/3 lags of a quarter at 1 min (131 040 samples) were 5.7·10⁹
    // products, most of the stiction assessment's time.
    let acf = (n > DIRECT_MAX).then(|| acf_fft(&d));
    let mut zc = Vec::new();
    let mut prev = 1.0;
    for lag in 1..=n / 3 {
        let r = match &acf {
            Some(a) => a[lag] / a[0],
            None => d[..n - lag].iter().zip(&d[lag..]).map(|(a, b)| a * b).sum::<f64>() / r0,
        };
        if (prev > 0.0) != (r > 0.0) {
            // Linear interpolation of the crossing.
            zc.push((lag - 1) as f64 + prev / (prev - r));
            if zc.len() == 11 {
                break;
            }
        }
        prev = r;
    }
    if zc.len() < 4 {
        return None;
    }
    let t: Vec<f64> = zc.windows(2).map(|w| 2.0 * (w[1] - w[0])).collect();
    let (tm, ts) = mean_std(&t);
    Some((tm * dt, if ts > 0.0 { tm / (3.0 * ts) } else { f64::INFINITY }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The FFT route gives the lag-by-lag autocorrelation (to rounding), so
    /// a long record reads as a short one would.
    #[test]
    fn fft_autocorrelation_equals_the_direct_sum() {
        let noise = crate::testing::noise(6000, 3);
        let d: Vec<f64> = (0..6000).map(|k| (k as f64 * 0.05).sin() + 0.3 * noise[k]).collect();
        let a = acf_fft(&d);
        for lag in [0, 1, 7, 125, 1999] {
            let direct: f64 = d[..d.len() - lag].iter().zip(&d[lag..]).map(|(x, y)| x * y).sum();
            assert!((a[lag] - direct).abs() <= 1e-9 * a[0], "lag {lag}: {} vs {direct}", a[lag]);
        }
        let (p, r) = oscillation_period(&d, 1.0).unwrap();
        assert!((p - 2.0 * std::f64::consts::PI / 0.05).abs() < 2.0 && r > 1.0, "{p} {r}");
    }
}
