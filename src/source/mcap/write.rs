//! The writer: [`write()`] a [`RawLog`] as `forensics.TagSample` or
//! `forensics.TagBlock` channels, messages interleaved in time order.

use std::collections::{BTreeMap, BinaryHeap};
use std::path::Path;

use super::{TAG_BLOCK_SCHEMA, TAG_SAMPLE_JSONSCHEMA, TAG_SAMPLE_SCHEMA, tagblock};
use crate::error::{Error, Result};
use crate::frame::{Quality, RawLog};

/// How [`write()`] encodes samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Encoding {
    /// One `forensics.TagSample` JSON message per sample (the default:
    /// readable by any MCAP tool without a protobuf decoder).
    #[default]
    Sample,
    /// `forensics.TagBlock` protobuf messages of up to
    /// [`WriteOptions::block_samples`] samples each.
    Block,
}

/// Default [`WriteOptions::block_samples`]; measured in `docs/benchmarks.md`
/// (2026-12-16, 200 tags × 100 000 samples): 1 024 → 4 096 shrinks the file
/// 5 % and reads 4 % faster, 4 096 → 16 384 another 10 % and 3 %, but a
/// time-range read decodes up to one block too many per tag at each end.
pub const DEFAULT_BLOCK_SAMPLES: usize = 4096;

/// Options of [`write()`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct WriteOptions {
    /// Message encoding. Default [`Encoding::Sample`].
    pub encoding: Encoding,
    /// Most samples in one TagBlock message ([`Encoding::Block`]). A block
    /// also ends where the sampling stops being regular, so that regular
    /// stretches need no per-sample times. Default
    /// [`DEFAULT_BLOCK_SAMPLES`].
    pub block_samples: usize,
    /// Chunk compression. Default zstd.
    pub compression: Option<::mcap::Compression>,
    /// Target uncompressed chunk size, bytes. Default 1 MiB (the mcap
    /// crate's default): small enough that a time-range read skips most of a
    /// long log.
    pub chunk_size: u64,
    /// Compression level (zstd 1–22, lz4 0–12); 0 = the codec's default.
    /// Default 0 (zstd 3: fast to write, decent ratio).
    pub compression_level: u32,
    /// Write per-chunk message indexes. Default off: they cost 16
    /// uncompressed bytes per message (three quarters of a per-sample JSON
    /// file), and with messages interleaved in time every chunk holds every
    /// channel, so the chunk index alone serves time-range reads.
    pub message_indexes: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            encoding: Encoding::Sample,
            block_samples: DEFAULT_BLOCK_SAMPLES,
            compression: Some(::mcap::Compression::Zstd),
            chunk_size: 1024 * 1024,
            compression_level: 0,
            message_indexes: false,
        }
    }
}

/// Write `log` as MCAP, one channel per tag: `forensics.TagSample`
/// messages ([`Encoding::Sample`]) or `forensics.TagBlock` messages
/// ([`Encoding::Block`]), interleaved in time order (so chunks cover short
/// time spans and a time-range read touches few of them).
pub fn write(path: &Path, log: &RawLog, opts: &WriteOptions) -> Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let wopts = ::mcap::WriteOptions::new()
        .compression(opts.compression)
        .chunk_size(Some(opts.chunk_size))
        .compression_level(opts.compression_level)
        .emit_message_indexes(opts.message_indexes)
        .profile("")
        .library(concat!("forensics ", env!("CARGO_PKG_VERSION")));
    let mut w = ::mcap::Writer::with_options(file, wopts).map_err(mcap_err)?;
    match opts.encoding {
        Encoding::Sample => write_samples(&mut w, log)?,
        Encoding::Block => write_blocks(&mut w, log, opts.block_samples)?,
    }
    w.finish().map_err(mcap_err)?;
    let file = w.into_inner();
    file.into_inner().map_err(|e| Error::Io(e.into_error()))?.sync_all()?;
    Ok(())
}

type McapWriter = ::mcap::Writer<std::io::BufWriter<std::fs::File>>;

fn mcap_err(e: ::mcap::McapError) -> Error {
    Error::Io(std::io::Error::other(e.to_string()))
}

/// A sample time as an MCAP log time.
pub(super) fn log_time(tag: &str, t: i64) -> Result<u64> {
    u64::try_from(t).map_err(|_| Error::BadMessage {
        topic: tag.to_string(),
        log_time_ns: 0,
        detail: format!("time {t} ns is before 1970; MCAP log times are unsigned"),
    })
}

fn write_samples(w: &mut McapWriter, log: &RawLog) -> Result<()> {
    let schema = w.add_schema(TAG_SAMPLE_SCHEMA, "jsonschema", TAG_SAMPLE_JSONSCHEMA).map_err(mcap_err)?;
    let mut ids = Vec::with_capacity(log.series.len());
    for s in &log.series {
        ids.push(w.add_channel(schema, &s.tag, "json", &BTreeMap::new()).map_err(mcap_err)?);
    }
    // k-way merge by time; ties in series order, so output is deterministic.
    let mut heap: BinaryHeap<std::cmp::Reverse<(i64, usize, usize)>> = BinaryHeap::new();
    for (j, s) in log.series.iter().enumerate() {
        if !s.is_empty() {
            heap.push(std::cmp::Reverse((s.t_ns[0], j, 0)));
        }
    }
    let mut body = Vec::with_capacity(64);
    let mut seq = vec![0u32; log.series.len()];
    while let Some(std::cmp::Reverse((t, j, i))) = heap.pop() {
        let s = &log.series[j];
        let t_u = log_time(&s.tag, t)?;
        body.clear();
        encode_sample(&mut body, s.value[i], s.quality[i]);
        let header = ::mcap::records::MessageHeader { channel_id: ids[j], sequence: seq[j], log_time: t_u, publish_time: t_u };
        seq[j] = seq[j].wrapping_add(1);
        w.write_to_known_channel(&header, &body).map_err(mcap_err)?;
        if i + 1 < s.len() {
            heap.push(std::cmp::Reverse((s.t_ns[i + 1], j, i + 1)));
        }
    }
    Ok(())
}

/// Shortest regular stretch worth a block of its own inside irregular
/// sampling (a shorter one stays in the irregular block: cutting would cost
/// more message overhead than its deltas).
const MIN_REGULAR_RUN: usize = 32;

/// Length of the run of samples from `i` (at most `max`) with one constant
/// positive spacing; 1 for a lone sample.
fn regular_run(t: &[i64], i: usize, max: usize) -> usize {
    let end = (i + max).min(t.len());
    if i + 1 >= end {
        return end - i;
    }
    let Some(p) = t[i + 1].checked_sub(t[i]).filter(|p| *p > 0) else { return 1 };
    2 + t[i + 1..end].windows(2).take_while(|w| w[1].checked_sub(w[0]) == Some(p)).count()
}

/// Cut a series into blocks of at most `max` samples: `(start, end, period)`
/// with period 0 for an irregular block. A regular stretch of at least
/// [`MIN_REGULAR_RUN`] samples gets blocks of its own.
fn plan_blocks(t: &[i64], max: usize) -> Vec<(usize, usize, i64)> {
    let max = max.max(1);
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let limit = max.min(t.len() - i);
        let r = regular_run(t, i, limit);
        if r == limit || r >= MIN_REGULAR_RUN {
            out.push((i, i + r, if r >= 2 { t[i + 1] - t[i] } else { 0 }));
            i += r;
            continue;
        }
        // Irregular until a long enough regular stretch starts.
        let mut j = i + 1;
        while j < i + limit && regular_run(t, j, MIN_REGULAR_RUN) < MIN_REGULAR_RUN {
            j += 1;
        }
        out.push((i, j, 0));
        i = j;
    }
    out
}

fn write_blocks(w: &mut McapWriter, log: &RawLog, block_samples: usize) -> Result<()> {
    let fds = tagblock::file_descriptor_set();
    let schema = w.add_schema(TAG_BLOCK_SCHEMA, "protobuf", &fds).map_err(mcap_err)?;
    let plans: Vec<Vec<(usize, usize, i64)>> = log.series.iter().map(|s| plan_blocks(&s.t_ns, block_samples)).collect();
    let mut ids = Vec::with_capacity(log.series.len());
    for (s, plan) in log.series.iter().zip(&plans) {
        let span = plan.iter().map(|&(a, b, _)| s.t_ns[a..b].iter().max().unwrap_or(&0).saturating_sub(s.t_ns[a])).max().unwrap_or(0);
        let meta =
            BTreeMap::from([(tagblock::SPAN_KEY.to_string(), span.to_string()), (tagblock::SAMPLES_KEY.to_string(), s.len().to_string())]);
        ids.push(w.add_channel(schema, &s.tag, "protobuf", &meta).map_err(mcap_err)?);
    }
    // k-way merge of blocks by start time; ties in series order.
    let mut heap: BinaryHeap<std::cmp::Reverse<(i64, usize, usize)>> = BinaryHeap::new();
    for (j, plan) in plans.iter().enumerate() {
        if let Some(&(a, _, _)) = plan.first() {
            heap.push(std::cmp::Reverse((log.series[j].t_ns[a], j, 0)));
        }
    }
    let (mut body, mut scratch) = (Vec::new(), Vec::new());
    while let Some(std::cmp::Reverse((t, j, k))) = heap.pop() {
        let s = &log.series[j];
        let (a, b, period) = plans[j][k];
        let t_u = log_time(&s.tag, t)?;
        tagblock::encode(&mut body, &s.t_ns[a..b], &s.value[a..b], &s.quality[a..b], period, &mut scratch);
        let header = ::mcap::records::MessageHeader { channel_id: ids[j], sequence: k as u32, log_time: t_u, publish_time: t_u };
        w.write_to_known_channel(&header, &body).map_err(mcap_err)?;
        if let Some(&(a, _, _)) = plans[j].get(k + 1) {
            heap.push(std::cmp::Reverse((s.t_ns[a], j, k + 1)));
        }
    }
    Ok(())
}

/// `{"value":1.5,"quality":"good"}`; NaN is written as null. Values use the
/// shortest representation that parses back to the same f64.
fn encode_sample(out: &mut Vec<u8>, v: f64, q: Quality) {
    use std::io::Write;
    out.extend_from_slice(b"{\"value\":");
    if v.is_finite() {
        // serde_json writes f64 with ryu: exact round trip.
        serde_json::to_writer(&mut *out, &v).expect("writing to a Vec cannot fail");
    } else {
        out.extend_from_slice(b"null");
    }
    let _ = write!(out, ",\"quality\":\"{}\"}}", q.label());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_end_where_regular_sampling_stops() {
        // Regular 0..100, a gap, regular again, then jitter, then regular.
        let mut t: Vec<i64> = (0..100).map(|k| k * 10).collect();
        t.extend((0..100).map(|k| 5_000 + k * 10));
        t.extend((0..10).map(|k| 7_000 + k * 10 + k % 3));
        t.extend((0..50).map(|k| 8_000 + k * 20));
        let plan = plan_blocks(&t, 64);
        let covered: Vec<usize> = plan.iter().flat_map(|&(a, b, _)| a..b).collect();
        assert_eq!(covered, (0..t.len()).collect::<Vec<_>>());
        assert!(plan.iter().all(|&(a, b, _)| b - a <= 64));
        for &(a, b, p) in &plan {
            if p > 0 {
                assert!((a..b).all(|i| t[i] == t[a] + (i - a) as i64 * p), "{a}..{b} not regular at {p}");
            }
        }
        let periods: Vec<i64> = plan.iter().map(|p| p.2).collect();
        assert_eq!(periods, [10, 10, 10, 10, 0, 20]);
        // Irregular throughout: blocks of the full length; a lone sample.
        let jitter: Vec<i64> = (0..200).map(|k| k * 10 + k % 3).collect();
        assert!(plan_blocks(&jitter, 64).iter().all(|&(a, b, p)| p == 0 && (b - a == 64 || b == 200)));
        assert_eq!(plan_blocks(&[5], 64), [(0, 1, 0)]);
    }

    #[test]
    fn sample_encoding_round_trips_exactly() {
        for v in [0.1, 1e-300, 1e300, -2.5e-7, 123456789.123456789, f64::MIN_POSITIVE] {
            let mut b = Vec::new();
            encode_sample(&mut b, v, Quality::Good);
            let back: serde_json::Value = serde_json::from_slice(&b).unwrap();
            assert_eq!(back["value"].as_f64().unwrap().to_bits(), v.to_bits());
        }
        let mut b = Vec::new();
        encode_sample(&mut b, f64::NAN, Quality::Bad);
        assert_eq!(b, br#"{"value":null,"quality":"bad"}"#);
    }
}
