//! Salvage of damaged MCAP logs: files made by cutting and
//! flipping bytes of the committed sample log (written by the library
//! writer: 33 channels, 43 zstd chunks, 712 200 messages, no message
//! indexes). For each: without `--salvage` one line naming the file and
//! `--salvage`, exit 2; with it every intact message is read (counted against
//! the original, chunk by chunk, with the mcap crate's own reader), the
//! report says exactly which time span and channels were lost, and the
//! analyses show the span as gaps (segment) and bridged/excluded samples
//! (oscillation), never invented values.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::common::*;
use forensics::frame::{LostSpan, RawLog, parse_rfc3339};
use forensics::source::{self, ReadOptions};
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sample() -> PathBuf {
    root().join("sample-logs/plant-oscillation.mcap")
}

fn plant() -> PathBuf {
    root().join("sample-logs/plant-oscillation.plant.toml")
}

fn salvage_opts() -> ReadOptions {
    let mut o = ReadOptions::default();
    o.salvage = true;
    o
}

/// The original file decoded by the mcap crate alone, chunk by chunk:
/// `(topic, log_time)` of every message of each chunk, by file offset.
struct Truth {
    bytes: Vec<u8>,
    summary: mcap::Summary,
    /// Chunk indexes sorted by offset.
    chunks: Vec<mcap::records::ChunkIndex>,
    /// Per chunk, its messages.
    messages: Vec<Vec<(String, i64)>>,
}

fn truth() -> Truth {
    let bytes = std::fs::read(sample()).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let messages = chunks
        .iter()
        .map(|ci| {
            summary.stream_chunk(&bytes, ci).unwrap().map(|m| m.unwrap()).map(|m| (m.channel.topic.clone(), m.log_time as i64)).collect()
        })
        .collect();
    Truth { bytes, summary, chunks, messages }
}

fn total(t: &Truth) -> usize {
    t.messages.iter().map(Vec::len).sum()
}

fn damaged(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Without `--salvage`: exit 2, one line naming the file and the option.
fn refused_without_salvage(p: &Path) -> String {
    let name = p.file_name().unwrap().to_str().unwrap();
    assert_bad_input(bin().arg("info").arg(p), &[name, "--salvage", "MCAP"])
}

/// `info --json --salvage`: exit 0, a warning on stderr.
fn info_salvaged(p: &Path) -> Value {
    let out = bin().args(["info", "--json", "--salvage"]).arg(p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("salvaged"), "{}", String::from_utf8_lossy(&out.stderr));
    json(&out)
}

/// Every recovered sample is an original one, bit for bit; returns the
/// recovered `(tag, time)` pairs.
fn assert_subset(orig: &RawLog, got: &RawLog) -> BTreeSet<(String, i64)> {
    let by_tag: BTreeMap<&str, &forensics::frame::TagSeries> = orig.series.iter().map(|s| (s.tag.as_str(), s)).collect();
    let mut seen = BTreeSet::new();
    for s in &got.series {
        let o = by_tag[s.tag.as_str()];
        let at: BTreeMap<i64, usize> = o.t_ns.iter().enumerate().map(|(i, t)| (*t, i)).collect();
        for i in 0..s.len() {
            let j = *at.get(&s.t_ns[i]).unwrap_or_else(|| panic!("{} at {}: a sample the original does not have", s.tag, s.t_ns[i]));
            assert!(
                s.value[i].to_bits() == o.value[j].to_bits() || (s.value[i].is_nan() && o.value[j].is_nan()),
                "{} at {}",
                s.tag,
                s.t_ns[i]
            );
            assert_eq!(s.quality[i], o.quality[j]);
            seen.insert((s.tag.clone(), s.t_ns[i]));
        }
    }
    seen
}

fn per_tag(log: &RawLog) -> BTreeMap<String, usize> {
    log.series.iter().map(|s| (s.tag.clone(), s.len())).collect()
}

fn info_samples(j: &Value) -> BTreeMap<String, usize> {
    j["tags"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| (t["tag"].as_str().unwrap().to_string(), t["samples"].as_u64().unwrap() as usize))
        .collect()
}

fn info_lost(j: &Value) -> Vec<Value> {
    j["lost"].as_array().unwrap().clone()
}

fn validate_info(doc: &Value) {
    let dir = tmp();
    let p = dir.path().join("doc.json");
    std::fs::write(&p, serde_json::to_vec(doc).unwrap()).unwrap();
    let script = "import json, sys, jsonschema\n\
        v = jsonschema.Draft202012Validator(json.load(open(sys.argv[1])))\n\
        errs = list(v.iter_errors(json.load(open(sys.argv[2]))))\n\
        [print('/'.join(map(str, e.path)), e.message) for e in errs[:10]]\n\
        sys.exit(0)\n";
    let schema = root().join("schemas/info.schema.json");
    if let Some(out) = python(&["jsonschema"], script, &[schema.to_str().unwrap(), p.to_str().unwrap()]) {
        let errs = String::from_utf8_lossy(&out.stdout);
        assert!(errs.trim().is_empty(), "info --json does not match its schema: {errs}");
    }
}

/// Gap periods of `segment --json` per tag, as (start, end) ns.
fn segment_gaps(p: &Path) -> BTreeMap<String, Vec<(i64, i64)>> {
    let out = bin().args(["segment", "--json", "--salvage"]).arg(p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    let mut gaps: BTreeMap<String, Vec<(i64, i64)>> = BTreeMap::new();
    for x in j["periods"].as_array().unwrap().iter().filter(|x| x["kind"] == "gap") {
        let (s, e) = (parse_rfc3339(x["start"].as_str().unwrap()).unwrap(), parse_rfc3339(x["end"].as_str().unwrap()).unwrap());
        gaps.entry(x["tag"].as_str().unwrap_or_default().to_string()).or_default().push((s, e));
    }
    gaps
}

const SEC: i64 = 1_000_000_000;

/// Damage inside one chunk: the library read, the CLI's report, segment gaps
/// and the oscillation analysis. `indexed` = the summary is still there.
fn check_one_lost_chunk(t: &Truth, orig: &RawLog, p: &Path, k: usize, indexed: bool) {
    let line = refused_without_salvage(p);
    assert!(line.contains("chunk damaged"), "{line}");

    let got = source::read(p, &salvage_opts()).unwrap();
    assert_eq!(got.source.indexed, indexed);
    let seen = assert_subset(orig, &got);
    // Exactly the messages of chunk k are missing, nothing else.
    let lost_msgs: BTreeSet<(String, i64)> = t.messages[k].iter().cloned().collect();
    assert_eq!(lost_msgs.len(), t.messages[k].len(), "one message per channel and time");
    let everything: BTreeSet<(String, i64)> = t.messages.iter().flatten().cloned().collect();
    let expect: BTreeSet<(String, i64)> = everything.difference(&lost_msgs).cloned().collect();
    assert_eq!(seen.len(), total(t) - t.messages[k].len());
    assert!(seen == expect, "recovered set differs from the original minus chunk {k}");

    let ci = &t.chunks[k];
    assert_eq!(got.source.lost.len(), 1, "{:?}", got.source.lost);
    let l: &LostSpan = &got.source.lost[0];
    assert_eq!((l.from_ns, l.to_ns), (ci.message_start_time as i64, Some(ci.message_end_time as i64)));
    assert_eq!(l.offset, ci.chunk_start_offset);
    let lost_topics: BTreeSet<&str> = t.messages[k].iter().map(|(c, _)| c.as_str()).collect();
    assert_eq!(l.channels.iter().map(String::as_str).collect::<BTreeSet<_>>(), lost_topics);
    assert_eq!(l.tags, l.channels, "TagSample channels: tag = topic");
    if indexed {
        // The summary's statistics make channels and count exact.
        assert!(l.channels_exact);
        assert_eq!(l.messages, Some(t.messages[k].len() as u64));
    } else {
        assert!(!l.channels_exact);
        assert_eq!(l.messages, None);
    }

    let j = info_salvaged(p);
    validate_info(&j);
    assert_eq!(info_samples(&j), per_tag(&got));
    let jl = info_lost(&j);
    assert_eq!(jl.len(), 1);
    assert_eq!(jl[0]["from_ns"].as_i64(), Some(l.from_ns));
    assert_eq!(jl[0]["to_ns"].as_i64(), l.to_ns);
    assert_eq!(jl[0]["channels"].as_array().unwrap().len(), l.channels.len());
    assert!(j["salvage"].as_str().unwrap().contains("lost 1 damaged"), "{}", j["salvage"]);

    // segment: a gap over the lost span for every affected tag. The first
    // and last second of the span are shared with the neighbouring chunks
    // (equal log times at chunk boundaries) and samples are jittered by a
    // few ms, so the grid points at the very ends may be present.
    let gaps = segment_gaps(p);
    let (from, to) = (l.from_ns, l.to_ns.unwrap());
    for tag in &l.tags {
        let g = gaps.get(tag).unwrap_or_else(|| panic!("no gap for {tag}: {gaps:?}"));
        assert!(
            g.iter().any(|&(s, e)| s <= from + 2 * SEC && e >= to - SEC && e - s >= to - from - 3 * SEC),
            "{tag}: gaps {g:?} do not cover {from}..{to}"
        );
    }

    // oscillation: every analysed affected tag is bridged over the span
    // (about its length in samples) or left out; none is silently whole.
    let out = bin().args(["oscillation", "--json", "--salvage", "--plant"]).arg(plant()).arg(p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    let w = &r["windows"][0];
    let span_samples = ((to - from) / SEC) as u64;
    let analysed: BTreeSet<&str> = r["tags"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
    let mut checked = 0;
    for tag in l.tags.iter().filter(|t| analysed.contains(t.as_str())) {
        let filled = w["filled"].as_array().unwrap().iter().find(|f| f["tag"] == tag.as_str());
        let excluded = w["excluded"].as_array().unwrap().iter().any(|e| e["tag"] == tag.as_str());
        let constant = w["constant"].as_array().unwrap().iter().any(|e| e == tag.as_str());
        match filled {
            Some(f) => {
                let n = f["samples"].as_u64().unwrap();
                assert!(n + 2 >= span_samples, "{tag}: {n} samples bridged for a {span_samples}-sample loss");
                checked += 1;
            }
            None => assert!(excluded || constant, "{tag} lost {span_samples} samples but is neither bridged nor left out"),
        }
    }
    assert!(checked >= 10, "only {checked} affected tags analysed");
}

#[test]
fn truncated_file_torn_last_chunk_no_summary() {
    let t = truth();
    let orig = source::read(&sample(), &ReadOptions::default()).unwrap();
    let d = tmp();
    let last = t.chunks.len() - 1;
    let ci = &t.chunks[last];
    // Cut in the middle of the last chunk: its second half, the data end,
    // the summary and the footer are gone.
    let cut = (ci.chunk_start_offset + ci.chunk_length / 2) as usize;
    let p = damaged(d.path(), "torn.mcap", &t.bytes[..cut]);
    let line = refused_without_salvage(&p);
    assert!(line.contains("torn chunk"), "{line}");

    let got = source::read(&p, &salvage_opts()).unwrap();
    assert!(!got.source.indexed);
    let seen = assert_subset(&orig, &got);
    let intact: usize = t.messages[..last].iter().map(Vec::len).sum();
    // Every message of the intact chunks, plus the decodable part of the torn one.
    let before: BTreeSet<(String, i64)> = t.messages[..last].iter().flatten().cloned().collect();
    assert!(before.is_subset(&seen), "a message of an intact chunk is missing");
    let from_torn = seen.len() - intact;
    assert!(from_torn > 0 && from_torn < t.messages[last].len(), "{from_torn} of {} from the torn chunk", t.messages[last].len());
    // The recovered part of the torn chunk is its prefix, in file order.
    let prefix: BTreeSet<(String, i64)> = t.messages[last][..from_torn].iter().cloned().collect();
    assert!(prefix.is_subset(&seen));
    let l = &got.source.lost;
    assert_eq!(l.len(), 1, "{l:?}");
    let last_recovered = t.messages[last][from_torn - 1].1;
    assert_eq!((l[0].from_ns, l[0].to_ns), (last_recovered, None), "lost from the last recovered time to the (missing) end");
    assert_eq!(l[0].offset, ci.chunk_start_offset);
    assert_eq!(l[0].channels.len(), 33, "no message index: every channel may have lost messages");
    assert!(l[0].cause.contains(&format!("{from_torn} messages recovered")), "{}", l[0].cause);
    eprintln!(
        "torn: {} of {} messages recovered ({intact} from {last} intact chunks, {from_torn} of {} from the torn one); lost from {}",
        seen.len(),
        total(&t),
        t.messages[last].len(),
        l[0].from
    );

    let j = info_salvaged(&p);
    validate_info(&j);
    assert_eq!(info_samples(&j), per_tag(&got));
    let jl = info_lost(&j);
    assert_eq!(jl.len(), 1);
    assert!(jl[0]["to_ns"].is_null() && jl[0]["to"].is_null());
    assert_eq!(jl[0]["from_ns"].as_i64(), Some(last_recovered));
}

#[test]
fn flipped_byte_in_a_middle_chunk_with_summary() {
    let t = truth();
    let orig = source::read(&sample(), &ReadOptions::default()).unwrap();
    let d = tmp();
    let k = t.chunks.len() / 2;
    let ci = &t.chunks[k];
    let mut bytes = t.bytes.clone();
    // Well inside the compressed data (the chunk header is ~50 bytes).
    bytes[(ci.chunk_start_offset + ci.chunk_length / 2) as usize] ^= 0x5a;
    let p = damaged(d.path(), "flipped.mcap", &bytes);
    check_one_lost_chunk(&t, &orig, &p, k, true);
    eprintln!(
        "flipped (indexed): {} of {} messages recovered, chunk {k} ({} messages) lost",
        total(&t) - t.messages[k].len(),
        total(&t),
        t.messages[k].len()
    );
}

#[test]
fn flipped_byte_in_a_middle_chunk_without_summary() {
    // The same damage with the summary cut off: the linear scan skips the
    // bad chunk and goes on with the next one.
    let t = truth();
    let orig = source::read(&sample(), &ReadOptions::default()).unwrap();
    let d = tmp();
    let k = t.chunks.len() / 2;
    let ci = &t.chunks[k];
    let footer = mcap::read::footer(&t.bytes).unwrap();
    let mut bytes = t.bytes[..footer.summary_start as usize].to_vec();
    bytes[(ci.chunk_start_offset + ci.chunk_length / 3) as usize] ^= 0x01;
    let p = damaged(d.path(), "flipped-nosummary.mcap", &bytes);
    check_one_lost_chunk(&t, &orig, &p, k, false);
}

#[test]
fn corrupt_summary_intact_data() {
    let t = truth();
    let orig = source::read(&sample(), &ReadOptions::default()).unwrap();
    let d = tmp();
    let footer = mcap::read::footer(&t.bytes).unwrap();
    let mut bytes = t.bytes.clone();
    // A byte inside the summary (its CRC catches it; without the check the
    // chunk index could point anywhere).
    let mid = (footer.summary_start as usize + t.bytes.len()) / 2;
    bytes[mid] ^= 0xff;
    let p = damaged(d.path(), "badsummary.mcap", &bytes);
    let line = refused_without_salvage(&p);
    assert!(line.contains("summary"), "{line}");
    assert!(line.contains(&format!("after {} messages", total(&t))), "{line}");

    let got = source::read(&p, &salvage_opts()).unwrap();
    assert!(!got.source.indexed, "the damaged summary must not be used");
    assert!(got.source.lost.is_empty(), "{:?}", got.source.lost);
    assert_eq!(got.series, orig.series, "every message read, exactly");
    assert_eq!(got.source.channels.iter().map(|c| c.messages).sum::<u64>(), t.summary.stats.as_ref().unwrap().message_count);

    let j = info_salvaged(&p);
    validate_info(&j);
    assert!(info_lost(&j).is_empty());
    assert_eq!(info_samples(&j), per_tag(&orig));
    assert!(j["salvage"].as_str().unwrap().contains("summary section damaged"), "{}", j["salvage"]);
}

#[test]
fn intact_file_needs_no_salvage_and_reports_nothing_lost() {
    let j = {
        let out = bin().args(["info", "--json"]).arg(sample()).output().unwrap();
        assert_eq!(out.status.code(), Some(0));
        json(&out)
    };
    assert!(j["salvage"].is_null());
    assert!(info_lost(&j).is_empty());
    // Salvage on an intact file changes nothing.
    let a = source::read(&sample(), &ReadOptions::default()).unwrap();
    let b = source::read(&sample(), &salvage_opts()).unwrap();
    assert_eq!(a, b);
}
