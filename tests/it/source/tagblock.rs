//! `forensics.TagBlock`, the batched MCAP encoding: round trips
//! through the writer, the reader and `convert`; files mixing TagBlock,
//! TagSample and plain JSON channels; one test per bad-block class; time-range
//! and tag selection; and PyPI mcap + mcap-protobuf-support reading (and
//! re-writing) our files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::common::*;
use forensics::frame::{Quality, RawLog, TagSeries};
use forensics::source::mcap::{Encoding, WriteOptions, tagblock};
use forensics::source::{self, Format, ReadOptions};

fn block_opts(block: usize) -> WriteOptions {
    let mut o = WriteOptions::default();
    o.encoding = Encoding::Block;
    o.block_samples = block;
    o
}

fn write_blocks(dir: &Path, name: &str, log: &RawLog, block: usize) -> PathBuf {
    let p = dir.join(name);
    source::mcap::write(&p, log, &block_opts(block)).unwrap();
    p
}

fn read(p: &Path) -> RawLog {
    source::read(p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn read_with(p: &Path, f: impl FnOnce(&mut ReadOptions)) -> forensics::Result<RawLog> {
    let mut o = ReadOptions::default();
    f(&mut o);
    source::read(p, &o)
}

/// [`small_log`] (jittered times, a gap, bad quality, NaN, an awkward name)
/// plus `extra` regular 1-s tags, each with a 30-s gap, an uncertain
/// stretch, a NaN, -0.0 and extreme values, and one tag sampled every 10 s.
fn varied_log(n: usize, extra: usize) -> RawLog {
    let mut log = small_log(n);
    for j in 0..extra {
        let mut s = TagSeries::new(format!("REG{j:03}.pv"));
        for k in 0..n as i64 {
            if (100..130).contains(&k) {
                continue;
            }
            let q = if (200..205).contains(&k) { Quality::Uncertain } else { Quality::Good };
            let v = match k {
                7 => f64::NAN,
                8 => -0.0,
                9 => f64::MAX,
                10 => f64::MIN_POSITIVE / 4.0,
                _ => (k as f64 * 0.01 * (j + 1) as f64).sin() * 1e3 + j as f64,
            };
            s.push(T0 + k * SEC, v, q);
        }
        log.series.push(s);
    }
    let mut slow = TagSeries::new("SLOW.pv");
    for k in 0..(n as i64 / 10) {
        slow.push(T0 + k * 10 * SEC, k as f64, Quality::Good);
    }
    log.series.push(slow);
    log.normalise();
    log
}

#[test]
fn tagblock_round_trips_regular_irregular_gaps_nan_quality() {
    let d = tmp();
    let orig = varied_log(1000, 40);
    for block in [1, 7, 64, 1024, 100_000] {
        let p = write_blocks(d.path(), &format!("b{block}.mcap"), &orig, block);
        let log = read(&p);
        assert_same_samples(&orig, &log, true);
        assert_eq!(log.source.layout, "tag_block");
        assert!(log.source.indexed);
    }
    // Blocks end where regular sampling stops: the 1-s tags' gap and the
    // jittered tag give irregular blocks only where they must.
    let p = d.path().join("b1024.mcap");
    let bytes = std::fs::read(&p).unwrap();
    let mut regular = BTreeMap::<String, (usize, usize)>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "protobuf");
        let b = tagblock::parse(&m.data).unwrap();
        let e = regular.entry(m.channel.topic.clone()).or_default();
        if b.period_ns > 0 { e.0 += 1 } else { e.1 += 1 }
    }
    assert_eq!(regular["REG000.pv"], (2, 0), "a regular block each side of the gap");
    assert_eq!(regular["SLOW.pv"], (1, 0));
    assert_eq!(regular["LC1.op"], (1, 0));
    assert_eq!(regular["LC1.pv"].0, 0, "jittered: irregular blocks");
}

#[test]
fn tagblock_parquet_tagblock_is_bit_exact_through_convert() {
    let d = tmp();
    let orig = varied_log(700, 5);
    let a = write(d.path(), "a.parquet", &orig, Format::ParquetLong);
    let b1 = d.path().join("b1.mcap");
    let pq = d.path().join("c.parquet");
    let b2 = d.path().join("b2.mcap");
    bin().args(["convert", "--encoding", "block", "--block", "256"]).arg(&a).arg(&b1).assert().success();
    bin().args(["convert", "--long"]).arg(&b1).arg(&pq).assert().success();
    bin().args(["convert", "--encoding", "block", "--block", "256"]).arg(&pq).arg(&b2).assert().success();
    assert_same_samples(&orig, &read(&b1), true);
    assert_same_samples(&orig, &read(&pq), true);
    assert_same_samples(&orig, &read(&b2), true);
    // The writer is deterministic: the same log gives the same bytes.
    assert_eq!(std::fs::read(&b1).unwrap(), std::fs::read(&b2).unwrap());
    // TagBlock → TagSample → TagBlock too.
    let s = d.path().join("s.mcap");
    let b3 = d.path().join("b3.mcap");
    bin().arg("convert").arg(&b1).arg(&s).assert().success();
    bin().args(["convert", "--encoding", "block", "--block", "256"]).arg(&s).arg(&b3).assert().success();
    assert_eq!(read(&s).source.layout, "tag_sample");
    assert_eq!(std::fs::read(&b1).unwrap(), std::fs::read(&b3).unwrap());
}

#[test]
fn convert_flags() {
    let d = tmp();
    let a = write(d.path(), "a.parquet", &small_log(100), Format::ParquetLong);
    let out = bin().args(["convert", "--json", "--encoding", "block"]).arg(&a).arg(d.path().join("o.mcap")).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    assert_eq!((j["encoding"].as_str(), j["block_samples"].as_u64()), (Some("block"), Some(4096)));
    let j = json(&bin().args(["convert", "--json"]).arg(&a).arg(d.path().join("s.mcap")).output().unwrap());
    assert_eq!((j["encoding"].as_str(), j.get("block_samples")), (Some("sample"), None));
    assert_bad_input(bin().args(["convert", "--block", "10"]).arg(&a).arg(d.path().join("x.mcap")), &["--block 10", "--encoding block"]);
    assert_bad_input(
        bin().args(["convert", "--encoding", "block"]).arg(&a).arg(d.path().join("x.parquet")),
        &["x.parquet", "only for MCAP"],
    );
    let out = bin().args(["convert", "--encoding", "block", "--block", "0"]).arg(&a).arg(d.path().join("x.mcap")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// An MCAP file written message by message: `(topic, kind, [(log_time, body)])`
/// with kind "block" (TagBlock, optional span metadata), "sample" or "json".
struct Chan<'a> {
    topic: &'a str,
    kind: &'a str,
    span: Option<i64>,
    msgs: Vec<(i64, Vec<u8>)>,
}

fn mcap_file(p: &Path, chans: &[Chan<'_>], chunk_size: u64) {
    let f = std::io::BufWriter::new(std::fs::File::create(p).unwrap());
    let mut w = mcap::Writer::with_options(f, mcap::WriteOptions::new().chunk_size(Some(chunk_size))).unwrap();
    let fds = tagblock::file_descriptor_set();
    let sb = w.add_schema("forensics.TagBlock", "protobuf", &fds).unwrap();
    let ss = w.add_schema("forensics.TagSample", "jsonschema", b"{}").unwrap();
    let sj = w.add_schema("plant.Loop", "jsonschema", b"{}").unwrap();
    let mut all = Vec::new();
    for (j, c) in chans.iter().enumerate() {
        let meta: BTreeMap<String, String> = c.span.map(|s| (tagblock::SPAN_KEY.to_string(), s.to_string())).into_iter().collect();
        let id = match c.kind {
            "block" => w.add_channel(sb, c.topic, "protobuf", &meta).unwrap(),
            "sample" => w.add_channel(ss, c.topic, "json", &meta).unwrap(),
            _ => w.add_channel(sj, c.topic, "json", &meta).unwrap(),
        };
        for (k, (t, body)) in c.msgs.iter().enumerate() {
            all.push((*t, j, k, id, body));
        }
    }
    all.sort_by_key(|m| (m.0, m.1, m.2));
    for (t, _, k, id, body) in all {
        let h = mcap::records::MessageHeader { channel_id: id, sequence: k as u32, log_time: t as u64, publish_time: t as u64 };
        w.write_to_known_channel(&h, body).unwrap();
    }
    w.finish().unwrap();
}

fn enc(t: &[i64], v: &[f64], q: &[Quality], period: i64) -> Vec<u8> {
    let mut out = Vec::new();
    tagblock::encode(&mut out, t, v, q, period, &mut Vec::new());
    out
}

/// A regular block of `n` samples at 1 s from `t0`, values `k + base`.
fn reg(t0: i64, n: usize, base: f64) -> (i64, Vec<u8>) {
    let t: Vec<i64> = (0..n as i64).map(|k| t0 + k * SEC).collect();
    let v: Vec<f64> = (0..n).map(|k| k as f64 + base).collect();
    (t0, enc(&t, &v, &vec![Quality::Good; n], SEC))
}

#[test]
fn tagblock_mixes_with_tagsample_and_json_channels() {
    let d = tmp();
    let p = d.path().join("mixed.mcap");
    let sample = |t: i64, v: f64| (t, format!(r#"{{"value":{v},"quality":"good"}}"#).into_bytes());
    mcap_file(
        &p,
        &[
            Chan { topic: "B.pv", kind: "block", span: Some(9 * SEC), msgs: vec![reg(T0, 10, 0.0), reg(T0 + 10 * SEC, 10, 10.0)] },
            Chan { topic: "S.pv", kind: "sample", span: None, msgs: (0..20).map(|k| sample(T0 + k * SEC, k as f64 * 2.0)).collect() },
            Chan {
                topic: "/plant/J",
                kind: "json",
                span: None,
                msgs: (0..20).map(|k| (T0 + k * SEC, format!(r#"{{"op":{k}}}"#).into_bytes())).collect(),
            },
        ],
        4096,
    );
    let log = read(&p);
    assert_eq!(log.tags(), ["/plant/J.op", "B.pv", "S.pv"]);
    assert_eq!(log.source.layout, "json_fields+tag_block+tag_sample");
    let b = &log.series[1];
    assert_eq!(b.len(), 20);
    assert_eq!((b.t_ns[19], b.value[19]), (T0 + 19 * SEC, 19.0));
    // `info` sees the same (through the front door and the binary).
    let j = json(&bin().args(["info", "--json"]).arg(&p).output().unwrap());
    assert_eq!(j["period_s"], 1.0);
    assert_eq!(j["tags"].as_array().unwrap().len(), 3);
}

/// A file with one bad TagBlock on channel `X.pv` (after a good one) and a
/// good channel `OK.pv`.
fn with_bad_block(d: &Path, name: &str, bad: Vec<u8>, bad_t: i64) -> PathBuf {
    let p = d.join(name);
    mcap_file(
        &p,
        &[
            Chan { topic: "OK.pv", kind: "block", span: Some(9 * SEC), msgs: vec![reg(T0, 10, 0.0), reg(T0 + 10 * SEC, 10, 0.0)] },
            Chan { topic: "X.pv", kind: "block", span: Some(9 * SEC), msgs: vec![reg(T0, 10, 0.0), (bad_t, bad)] },
        ],
        1 << 20,
    );
    p
}

#[test]
fn bad_block_classes_name_file_channel_and_position() {
    let d = tmp();
    let t1 = T0 + 10 * SEC;
    let good = reg(t1, 10, 0.0).1;
    let at = format!("{t1} ns");
    // Truncated body (the message itself is intact, its protobuf cut short).
    let p = with_bad_block(d.path(), "cut.mcap", good[..good.len() - 5].to_vec(), t1);
    assert_bad_input(bin().arg("info").arg(&p), &["cut.mcap", "'X.pv'", &at, "byte", "truncated block"]);
    // Arrays of the wrong length: 9 values for 10 samples.
    let t: Vec<i64> = (0..10).map(|k| t1 + k * SEC).collect();
    let mut wrong = enc(&t[..9], &[1.0; 9], &[Quality::Good; 9], SEC);
    wrong.extend_from_slice(&[0x18, 10]); // count = 10 (the last occurrence wins)
    let p = with_bad_block(d.path(), "len.mcap", wrong, t1);
    assert_bad_input(bin().arg("info").arg(&p), &["len.mcap", "'X.pv'", &at, "values has 9 entries, count says 10"]);
    // Times going backwards inside a block: refused, or sorted with --sort.
    let mut back = t.clone();
    back.swap(3, 4);
    let p = with_bad_block(d.path(), "back.mcap", enc(&back, &[1.0; 10], &[Quality::Good; 10], 0), t1);
    assert_bad_input(bin().arg("info").arg(&p), &["back.mcap", "'X.pv'", &at, "backwards inside the block at sample 4", "--sort"]);
    let log = read_with(&p, |o| o.sort = true).unwrap();
    assert_eq!(log.series[1].len(), 20);
    // A repeated time inside a block.
    let mut dup = t.clone();
    dup[5] = dup[4];
    let p = with_bad_block(d.path(), "dup.mcap", enc(&dup, &[1.0; 10], &[Quality::Good; 10], 0), t1);
    assert_bad_input(bin().arg("info").arg(&p), &["dup.mcap", "'X.pv'", "repeats inside the block at sample 5"]);
    // Unknown schema version.
    let mut v2 = good.clone();
    assert_eq!(&v2[..2], [0x08, 0x01]);
    v2[1] = 2;
    let p = with_bad_block(d.path(), "v2.mcap", v2, t1);
    assert_bad_input(bin().arg("info").arg(&p), &["v2.mcap", "'X.pv'", "unknown schema version 2", "reads version 1"]);
    // start_time_ns disagreeing with the message's log time.
    let p = with_bad_block(d.path(), "start.mcap", reg(t1 + SEC, 10, 0.0).1, t1);
    assert_bad_input(bin().arg("info").arg(&p), &["start.mcap", "'X.pv'", "differs from the message's log time"]);
    // Blocks of one channel overlapping in time: the tag's order check.
    let p = with_bad_block(d.path(), "overlap.mcap", reg(T0 + 5 * SEC, 10, 0.0).1, T0 + 5 * SEC);
    assert_bad_input(bin().arg("info").arg(&p), &["overlap.mcap", "tag 'X.pv'", "backwards at sample 10"]);

    // A bad block on an unselected channel is never decoded.
    let p = with_bad_block(d.path(), "cut2.mcap", good[..good.len() - 5].to_vec(), t1);
    let log = read_with(&p, |o| o.tags = vec!["OK.pv".into()]).unwrap();
    assert_eq!(log.tags(), ["OK.pv"]);
    // Nor is one starting at or after --to.
    let log = read_with(&p, |o| o.to_ns = Some(t1)).unwrap();
    assert_eq!(log.series[1].len(), 10);
}

#[test]
fn truncated_tagblock_file_is_refused_then_salvaged() {
    let d = tmp();
    let orig = varied_log(3000, 20);
    let mut o = block_opts(256);
    o.chunk_size = 32 * 1024;
    let p = d.path().join("run.mcap");
    source::mcap::write(&p, &orig, &o).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let cut = d.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    assert_bad_input(bin().arg("info").arg(&cut), &["cut.mcap", "truncated MCAP after", "--salvage"]);
    let log = read_with(&cut, |o| o.salvage = true).unwrap();
    assert!(log.source.salvage.is_some());
    // Every salvaged sample is one of the originals (nothing invented), and
    // most of the first two thirds is there.
    let mut n = 0;
    for s in &log.series {
        let o = orig.series.iter().find(|x| x.tag == s.tag).unwrap();
        for i in 0..s.len() {
            let k = o.t_ns.binary_search(&s.t_ns[i]).unwrap();
            assert!(o.value[k].to_bits() == s.value[i].to_bits() || o.value[k].is_nan() && s.value[i].is_nan());
            assert_eq!(o.quality[k], s.quality[i]);
        }
        n += s.len();
    }
    let total: usize = orig.series.iter().map(|s| s.len()).sum();
    assert!(n > total / 2 && n < total, "{n} of {total}");
}

#[test]
fn time_range_skips_chunks_and_blocks_and_cuts_straddling_blocks() {
    let d = tmp();
    let n = 20_000;
    let mut log = RawLog::default();
    for j in 0..4 {
        let mut s = TagSeries::new(format!("T{j}.pv"));
        for k in 0..n as i64 {
            s.push(T0 + k * SEC, (k * (j + 1)) as f64, Quality::Good);
        }
        log.series.push(s);
    }
    let mut o = block_opts(500);
    o.chunk_size = 16 * 1024;
    let p = d.path().join("range.mcap");
    source::mcap::write(&p, &log, &o).unwrap();
    // 1000.5 s .. 2000 s: both ends inside a block (blocks start at 0, 500, 1000, …; 1000 is a boundary, 2000 too).
    let (from, to) = (T0 + 1234 * SEC, T0 + 2345 * SEC);
    let got = read_with(&p, |o| {
        o.from_ns = Some(from);
        o.to_ns = Some(to);
        o.tags = vec!["T1.*".into(), "T3.pv".into()];
    })
    .unwrap();
    assert_eq!(got.tags(), ["T1.pv", "T3.pv"]);
    for s in &got.series {
        assert_eq!(s.len(), 1111, "{}", s.tag);
        assert_eq!((s.t_ns[0], *s.t_ns.last().unwrap()), (from, to - SEC));
    }
    assert_eq!(got.series[0].value[0], 2468.0);
    // Whole chunks outside the range were never read: of 4 × 40 blocks,
    // the messages seen are those of the few chunks around 1234..2345 s.
    let seen: u64 = got.source.channels.iter().map(|c| c.messages).sum();
    assert!(seen < 40, "read {seen} blocks of 160");
    // A block-aligned range.
    let got = read_with(&p, |o| {
        o.from_ns = Some(T0 + 1000 * SEC);
        o.to_ns = Some(T0 + 1500 * SEC);
    })
    .unwrap();
    assert!(got.series.iter().all(|s| s.len() == 500 && s.t_ns[0] == T0 + 1000 * SEC));

    // Without the span metadata the reader cannot skip chunks before the
    // range (a block could reach into it), but reads correctly.
    let chans: Vec<Chan<'_>> = log
        .series
        .iter()
        .map(|s| Chan {
            topic: &s.tag,
            kind: "block",
            span: None,
            msgs: (0..n / 500).map(|b| reg(T0 + (b * 500) as i64 * SEC, 500, 0.0)).collect(),
        })
        .collect();
    let p2 = d.path().join("nospan.mcap");
    mcap_file(&p2, &chans, 16 * 1024);
    let got = read_with(&p2, |o| {
        o.from_ns = Some(from);
        o.to_ns = Some(to);
    })
    .unwrap();
    assert!(got.series.iter().all(|s| s.len() == 1111 && s.t_ns[0] == from && s.value[0] == 234.0));
    let seen: u64 = got.source.channels.iter().map(|c| c.messages).sum();
    assert!(seen >= 4 * 4, "{seen}");
}

const PY_READ_TAGBLOCK: &str = r#"
import sys, json, math
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory
out = {}
copy = open(sys.argv[2], "wb")
w = Writer(copy)
w.start(profile="", library="pytest")
ids = {}
with open(sys.argv[1], "rb") as f:
    r = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, block in r.iter_decoded_messages():
        assert schema.name == "forensics.TagBlock" and schema.encoding == "protobuf", schema
        assert channel.message_encoding == "protobuf"
        assert block.version == 1 and block.start_time_ns == message.log_time
        n = block.count
        assert len(block.values) == n
        if block.period_ns > 0:
            ts = [block.start_time_ns + i * block.period_ns for i in range(n)]
        else:
            ts = [block.start_time_ns]
            for d in block.time_deltas_ns:
                ts.append(ts[-1] + d)
        q = ["good"] * n
        for run in block.quality_runs:
            for i in range(run.start, run.start + run.length):
                q[i] = {0: "good", 1: "uncertain", 2: "bad"}[run.quality]
        s = out.setdefault(channel.topic, {"t": [], "v": [], "q": []})
        s["t"] += ts
        s["v"] += [None if math.isnan(v) else v for v in block.values]
        s["q"] += q
        # Re-write each block as Python's protobuf serializes it.
        if channel.topic not in ids:
            sid = w.register_schema(name=schema.name, encoding="protobuf", data=schema.data)
            ids[channel.topic] = w.register_channel(topic=channel.topic, message_encoding="protobuf", schema_id=sid)
        w.add_message(ids[channel.topic], log_time=message.log_time, publish_time=message.log_time, data=block.SerializeToString())
w.finish()
print(json.dumps(out))
"#;

#[test]
fn our_tagblock_reads_in_python_and_python_blocks_read_here() {
    let d = tmp();
    let orig = varied_log(600, 3);
    let p = write_blocks(d.path(), "ours.mcap", &orig, 100);
    let copy = d.path().join("py.mcap");
    let Some(out) = python(&["mcap", "mcap_protobuf"], PY_READ_TAGBLOCK, &[p.to_str().unwrap(), copy.to_str().unwrap()]) else {
        return;
    };
    let j = json(&out);
    assert_eq!(j.as_object().unwrap().len(), orig.series.len());
    for s in &orig.series {
        let py = &j[&s.tag];
        let t: Vec<i64> = py["t"].as_array().unwrap().iter().map(|x| x.as_i64().unwrap()).collect();
        assert_eq!(t, s.t_ns, "{}", s.tag);
        for (i, v) in py["v"].as_array().unwrap().iter().enumerate() {
            match v.as_f64() {
                Some(x) => assert_eq!(x.to_bits(), s.value[i].to_bits(), "{} sample {i}", s.tag),
                None => assert!(s.value[i].is_nan(), "{} sample {i}", s.tag),
            }
        }
        let q: Vec<&str> = py["q"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
        let ours: Vec<&str> = s.quality.iter().map(|q| q.label()).collect();
        assert_eq!(q, ours, "{}", s.tag);
    }
    // Python's serialization of the same blocks (no span metadata) reads
    // back to the same samples.
    assert_same_samples(&orig, &read(&copy), true);
}
