//! Turning the clean recording into the log a historian would hand over:
//! data-quality faults ([`FaultSpec`]) and timestamp jitter.
//!
//! - `gap`: the tag has no samples whose grid time lies in the span;
//! - `bad` / `uncertain`: samples keep their values, quality changes;
//! - `flatline`: the value freezes at its first value in the span, quality
//!   stays `good` (the sneaky one: only the values tell);
//! - jitter: each scan's timestamp is its grid time plus a whole number of
//!   milliseconds drawn uniformly from ±`jitter_ms` (ChaCha8 stream 1 of the
//!   seed). Like a historian scanning every tag at once and storing
//!   millisecond timestamps, all tags of one scan share the timestamp (so a
//!   wide table keeps one row per scan). It stays below half a period, so
//!   alignment to the grid undoes it.
//!
//! Fault spans are in grid time (seconds from the start); a sample belongs
//! to [from, from + duration) by its grid time, not its jittered time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::run::{Recording, STREAM_JITTER};
use super::scenario::{FaultKind, FaultSpec, Scenario};
use crate::frame::{Quality, RawLog, SourceInfo, TagSeries};

/// Build the log: one series per tag, sorted by tag name.
pub(crate) fn make_log(s: &Scenario, rec: &Recording) -> RawLog {
    let start = s.start_ns();
    let period_ns = (s.period_s * 1e9).round() as i64;
    let jitter_ms = s.jitter_ms.round() as i64;
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    rng.set_stream(STREAM_JITTER);
    let times: Vec<i64> = (0..s.samples)
        .map(|i| {
            let jitter = if jitter_ms > 0 { rng.random_range(-jitter_ms..=jitter_ms) * 1_000_000 } else { 0 };
            start + i as i64 * period_ns + jitter
        })
        .collect();
    let mut series = Vec::with_capacity(rec.tags.len());
    for (tag, values) in rec.tags.iter().zip(&rec.values) {
        let faults: Vec<&FaultSpec> = s.faults.iter().filter(|f| &f.tag == tag).collect();
        let in_span = |f: &FaultSpec, i: usize| {
            let t = i as f64 * s.period_s;
            t >= f.from_s - 1e-9 && t < f.from_s + f.duration_s - 1e-9
        };
        let mut ts = TagSeries::new(tag.clone());
        let mut frozen: Vec<Option<f64>> = vec![None; faults.len()];
        for (i, &v) in values.iter().enumerate() {
            let mut value = v;
            let mut quality = Quality::Good;
            let mut keep = true;
            for (f, fault) in faults.iter().enumerate() {
                if !in_span(fault, i) {
                    continue;
                }
                match fault.kind {
                    FaultKind::Gap => keep = false,
                    FaultKind::Bad => quality = Quality::Bad,
                    FaultKind::Uncertain => {
                        if quality == Quality::Good {
                            quality = Quality::Uncertain;
                        }
                    }
                    FaultKind::Flatline => value = *frozen[f].get_or_insert(value),
                }
            }
            if keep {
                ts.push(times[i], value, quality);
            }
        }
        series.push(ts);
    }
    let mut log = RawLog { series, source: SourceInfo { format: "sim".into(), layout: "simulated".into(), ..Default::default() } };
    log.normalise();
    log
}
