//! MCAP logs.
//!
//! Contract (`schemas/forensics.TagSample.json`): one channel per tag,
//! topic = tag, message encoding `json`, schema `forensics.TagSample`, body
//! `{"value": number|null, "quality": "good"|…}`, `log_time` = sample time.
//! Any other JSON channel contributes each numeric leaf as tag
//! `<topic>.<field.path>` (array elements as `<field>.<i>`; booleans as 0/1).
//!
//! Reading uses the summary's chunk index when the file has one, so only
//! chunks that overlap the requested time range and hold a requested channel
//! are decompressed; a file without summary (or with a damaged one) is
//! scanned linearly.

use std::collections::{BTreeMap, BTreeSet, BinaryHeap, HashMap};
use std::path::Path;
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::frame::{ChannelInfo, Quality, RawLog, SourceInfo, TagSeries};
use crate::source::{ReadOptions, TagFilter};

/// Schema name of per-sample tag channels.
pub const TAG_SAMPLE_SCHEMA: &str = "forensics.TagSample";
/// JSON Schema of [`TAG_SAMPLE_SCHEMA`], written into every file we make.
pub const TAG_SAMPLE_JSONSCHEMA: &[u8] = include_bytes!("../../schemas/forensics.TagSample.json");

/// Options of [`write`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct WriteOptions {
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
        WriteOptions { compression: Some(::mcap::Compression::Zstd), chunk_size: 1024 * 1024, compression_level: 0, message_indexes: false }
    }
}

/// How a channel's messages become tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ChannelKind {
    TagSample,
    JsonFields,
    Unsupported,
}

fn classify(ch: &::mcap::Channel<'_>) -> ChannelKind {
    if ch.message_encoding != "json" {
        return ChannelKind::Unsupported;
    }
    match &ch.schema {
        Some(s) if s.name == TAG_SAMPLE_SCHEMA => ChannelKind::TagSample,
        Some(s) if !(s.encoding.is_empty() || s.encoding == "jsonschema") => ChannelKind::Unsupported,
        _ => ChannelKind::JsonFields,
    }
}

/// Accumulates decoded messages into series.
struct Collector<'f> {
    filter: &'f TagFilter,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    series: BTreeMap<String, TagSeries>,
    channels: BTreeMap<u16, ChannelInfo>,
    kinds: HashMap<u16, ChannelKind>,
    /// Every tag seen, selected or not (for "did you mean").
    all_tags: BTreeSet<String>,
    messages: u64,
    skipped: u64,
}

impl<'f> Collector<'f> {
    fn new(opts: &ReadOptions, filter: &'f TagFilter) -> Self {
        Collector {
            filter,
            from_ns: opts.from_ns,
            to_ns: opts.to_ns,
            series: BTreeMap::new(),
            channels: BTreeMap::new(),
            kinds: HashMap::new(),
            all_tags: BTreeSet::new(),
            messages: 0,
            skipped: 0,
        }
    }

    fn kind(&mut self, ch: &::mcap::Channel<'_>) -> ChannelKind {
        *self.kinds.entry(ch.id).or_insert_with(|| classify(ch))
    }

    /// Whether messages of this channel can contribute selected tags.
    fn wants(&mut self, ch: &::mcap::Channel<'_>) -> bool {
        match self.kind(ch) {
            ChannelKind::TagSample => self.filter.matches(&ch.topic),
            ChannelKind::JsonFields => true,
            ChannelKind::Unsupported => false,
        }
    }

    fn in_range(&self, t: i64) -> bool {
        self.from_ns.is_none_or(|f| t >= f) && self.to_ns.is_none_or(|e| t < e)
    }

    fn info(&mut self, ch: &::mcap::Channel<'_>) -> &mut ChannelInfo {
        if !self.channels.contains_key(&ch.id) && self.kind(ch) == ChannelKind::TagSample {
            // A TagSample topic is a tag even when not selected (for hints).
            self.all_tags.insert(ch.topic.clone());
        }
        self.channels.entry(ch.id).or_insert_with(|| ChannelInfo {
            topic: ch.topic.clone(),
            message_encoding: ch.message_encoding.clone(),
            schema: ch.schema.as_ref().map(|s| s.name.clone()),
            schema_encoding: ch.schema.as_ref().map(|s| s.encoding.clone()),
            messages: 0,
            tags: Vec::new(),
        })
    }

    fn message(&mut self, msg: &::mcap::Message<'_>) -> Result<()> {
        let ch = msg.channel.clone();
        self.messages += 1;
        self.info(&ch).messages += 1;
        let kind = self.kind(&ch);
        if kind == ChannelKind::Unsupported {
            return Ok(());
        }
        let t = i64::try_from(msg.log_time).map_err(|_| Error::BadMessage {
            topic: ch.topic.clone(),
            log_time_ns: msg.log_time,
            detail: "log time beyond year 2262 does not fit signed 64-bit ns".into(),
        })?;
        if !self.in_range(t) || (kind == ChannelKind::TagSample && !self.filter.matches(&ch.topic)) {
            self.skipped += 1;
            return Ok(());
        }
        let bad = |detail: String| Error::BadMessage { topic: ch.topic.clone(), log_time_ns: msg.log_time, detail };
        match kind {
            ChannelKind::TagSample => {
                // Typed decode: no map of the whole body, no allocation for
                // the usual `{"value":1.5,"quality":"good"}`.
                let body: TagSampleBody<'_> = serde_json::from_slice(&msg.data).map_err(|e| {
                    if e.to_string().starts_with("missing field `value`") {
                        bad("no \"value\" field (forensics.TagSample needs one)".into())
                    } else {
                        bad(format!("not a forensics.TagSample JSON object: {e}"))
                    }
                })?;
                let raw = body.value.get();
                let value = raw_number(raw).ok_or_else(|| bad(format!("value {raw} is not numeric")))?;
                let quality = match body.quality.map(|q| q.get()) {
                    None | Some("null") => Quality::Good,
                    Some(q) if q.starts_with('"') => {
                        let label: std::borrow::Cow<'_, str> = serde_json::from_str(q).map_err(|e| bad(format!("quality {q}: {e}")))?;
                        Quality::from_label(&label)
                    }
                    Some(q) => match q.parse::<i64>() {
                        Ok(code) => Quality::from_opc(code),
                        Err(_) => return Err(bad(format!("quality {q} is neither a label nor an OPC code"))),
                    },
                };
                self.push(&ch, &ch.topic, t, value, quality);
            }
            ChannelKind::JsonFields => {
                let body: serde_json::Value = serde_json::from_slice(&msg.data).map_err(|e| bad(format!("not valid JSON: {e}")))?;
                let mut leaves = Vec::new();
                flatten(&ch.topic, &body, &mut leaves);
                for (tag, v) in leaves {
                    self.all_tags.insert(tag.clone());
                    if self.filter.matches(&tag) {
                        self.push(&ch, &tag, t, v, Quality::Good);
                    }
                }
            }
            ChannelKind::Unsupported => unreachable!(),
        }
        Ok(())
    }

    fn push(&mut self, ch: &::mcap::Channel<'_>, tag: &str, t: i64, v: f64, q: Quality) {
        let s = match self.series.get_mut(tag) {
            Some(s) => s,
            None => {
                self.info(ch).tags.push(tag.to_string());
                self.series.entry(tag.to_string()).or_insert_with(|| TagSeries::new(tag))
            }
        };
        s.push(t, v, q);
    }

    fn finish(self, opts: &ReadOptions, mut source: SourceInfo) -> Result<RawLog> {
        let kinds: BTreeSet<&'static str> = self
            .kinds
            .values()
            .map(|k| match k {
                ChannelKind::TagSample => "tag_sample",
                ChannelKind::JsonFields => "json_fields",
                ChannelKind::Unsupported => "unsupported",
            })
            .collect();
        let decodable = self.kinds.values().any(|k| *k != ChannelKind::Unsupported);
        if !decodable && let Some(info) = self.channels.values().next() {
            let (what, found) = if info.message_encoding != "json" {
                ("message encoding", info.message_encoding.clone())
            } else {
                ("schema encoding", info.schema_encoding.clone().unwrap_or_default())
            };
            return Err(Error::UnsupportedChannel { topic: info.topic.clone(), what, found });
        }
        source.format = "mcap".into();
        source.layout = kinds.into_iter().filter(|k| *k != "unsupported").collect::<Vec<_>>().join("+");
        source.channels = self.channels.into_values().collect();
        source.skipped = self.skipped;
        let mut log = RawLog { series: self.series.into_values().collect(), source };
        for s in &mut log.series {
            s.check_order(opts.sort)?;
        }
        let all: Vec<String> = self.all_tags.into_iter().collect();
        self.filter.check(&log, &all)?;
        log.normalise();
        Ok(log)
    }
}

/// The body of a `forensics.TagSample` message; fields kept raw so the
/// common case decodes without building a map.
#[derive(serde::Deserialize)]
struct TagSampleBody<'a> {
    // Required and not an Option: serde would read `null` as None.
    #[serde(borrow)]
    value: &'a serde_json::value::RawValue,
    #[serde(borrow, default)]
    quality: Option<&'a serde_json::value::RawValue>,
}

/// A raw JSON value as a sample value: a number (parsed exactly), null
/// (missing) or a boolean (0/1).
fn raw_number(s: &str) -> Option<f64> {
    match s {
        "null" => Some(f64::NAN),
        "true" => Some(1.0),
        "false" => Some(0.0),
        _ if s.starts_with(|c: char| c == '-' || c.is_ascii_digit()) => s.parse::<f64>().ok().filter(|v| v.is_finite()),
        _ => None,
    }
}

/// A JSON value as a sample value: numbers, null (missing) and booleans (0/1).
fn json_number(v: &serde_json::Value) -> Option<f64> {
    match v {
        serde_json::Value::Null => Some(f64::NAN),
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// Numeric leaves of a JSON document as `(prefix.path, value)`; strings and
/// other non-numeric leaves are ignored.
pub fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, f64)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(&format!("{prefix}.{k}"), x, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}.{i}"), x, out);
            }
        }
        other => {
            if let Some(x) = json_number(other) {
                out.push((prefix.to_string(), x));
            }
        }
    }
}

fn corrupt(messages_read: u64, e: &::mcap::McapError) -> Error {
    Error::CorruptMcap { messages_read, detail: e.to_string() }
}

/// Read an MCAP log.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<RawLog> {
    let file = std::fs::File::open(path)?;
    // SAFETY: the map is read-only and lives for this function; a file
    // truncated underneath us is the only hazard, as with any mmap reader.
    let map = unsafe { memmap2::Mmap::map(&file)? };
    read_bytes(&map, opts)
}

/// Read an MCAP log from memory (the file's bytes).
pub fn read_bytes(buf: &[u8], opts: &ReadOptions) -> Result<RawLog> {
    let filter = TagFilter::new(&opts.tags)?;
    let mut col = Collector::new(opts, &filter);
    let mut source = SourceInfo::default();
    // A summary that cannot be read is no reason to refuse the file: the
    // data section may be intact (a torn write loses the summary first).
    let summary = match ::mcap::Summary::read(buf) {
        Ok(Some(s)) if !s.chunk_indexes.is_empty() => Some(s),
        _ => None,
    };
    let compression: BTreeSet<String>;
    if let Some(summary) = summary {
        source.indexed = true;
        compression = summary
            .chunk_indexes
            .iter()
            .map(|c| if c.compression.is_empty() { "none".to_string() } else { c.compression.clone() })
            .collect();
        read_indexed(buf, &summary, opts, &mut col, &mut source)?;
    } else {
        compression = linear_compressions(buf);
        read_linear(buf, opts, &mut col, &mut source)?;
    }
    source.compression = compression.into_iter().collect();
    col.finish(opts, source)
}

fn read_indexed(buf: &[u8], summary: &::mcap::Summary, opts: &ReadOptions, col: &mut Collector<'_>, source: &mut SourceInfo) -> Result<()> {
    let wanted: BTreeSet<u16> = {
        let mut ids: Vec<(u16, Arc<::mcap::Channel<'static>>)> = summary.channels.iter().map(|(id, c)| (*id, c.clone())).collect();
        ids.sort_by_key(|(id, _)| *id);
        ids.into_iter().filter(|(_, c)| col.wants(c)).map(|(id, _)| id).collect()
    };
    // Every channel is listed by `info`.
    for c in summary.channels.values() {
        col.info(c);
    }
    let mut chunks: Vec<&::mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let mut lost = Vec::new();
    for ci in chunks {
        let (lo, hi) = (ci.message_start_time as i64, ci.message_end_time as i64);
        let overlaps = opts.from_ns.is_none_or(|f| hi >= f) && opts.to_ns.is_none_or(|e| lo < e);
        let has_wanted = ci.message_index_offsets.is_empty() || ci.message_index_offsets.keys().any(|id| wanted.contains(id));
        if !overlaps || !has_wanted {
            continue;
        }
        let read_before = col.messages;
        let result = summary.stream_chunk(buf, ci).and_then(|msgs| {
            for m in msgs {
                let m = m?;
                if wanted.contains(&m.channel.id) {
                    // Decoding errors are the data's fault, not the chunk's.
                    if let Err(e) = col.message(&m) {
                        return Ok(Err(e));
                    }
                }
            }
            Ok(Ok(()))
        });
        match result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(e),
            Err(e) if opts.salvage => {
                let topics: Vec<&str> =
                    ci.message_index_offsets.keys().filter_map(|id| summary.channels.get(id).map(|c| c.topic.as_str())).collect();
                lost.push(format!(
                    "chunk at byte {} ({e}): {} .. {} on [{}]",
                    ci.chunk_start_offset,
                    crate::frame::rfc3339(lo),
                    crate::frame::rfc3339(hi),
                    topics.join(", ")
                ));
            }
            Err(e) => return Err(corrupt(read_before, &e)),
        }
    }
    if !lost.is_empty() {
        source.salvage = Some(format!("lost {} damaged chunk(s): {}", lost.len(), lost.join("; ")));
    }
    Ok(())
}

fn read_linear(buf: &[u8], opts: &ReadOptions, col: &mut Collector<'_>, source: &mut SourceInfo) -> Result<()> {
    // A torn file has no end magic; read up to the damage either way.
    let stream = ::mcap::MessageStream::new_with_options(buf, ::mcap::read::Options::IgnoreEndMagic.into()).map_err(|e| corrupt(0, &e))?;
    let mut last_t: Option<u64> = None;
    for m in stream {
        match m {
            Ok(m) => {
                last_t = Some(m.log_time);
                if col.wants(&m.channel.clone()) {
                    col.message(&m)?;
                } else {
                    col.messages += 1;
                    col.info(&m.channel.clone()).messages += 1;
                }
            }
            Err(e) if opts.salvage => {
                source.salvage = Some(format!(
                    "file damaged after {} messages ({e}); everything after log time {} is lost",
                    col.messages,
                    last_t.map(|t| crate::frame::rfc3339(t as i64)).unwrap_or_else(|| "(start)".into())
                ));
                break;
            }
            Err(e) => return Err(corrupt(col.messages, &e)),
        }
    }
    Ok(())
}

/// Compressions of the chunks of a file without a usable summary.
fn linear_compressions(buf: &[u8]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    if let Ok(reader) = ::mcap::read::LinearReader::new(buf) {
        for rec in reader {
            match rec {
                Ok(::mcap::records::Record::Chunk { header, .. }) => {
                    out.insert(if header.compression.is_empty() { "none".into() } else { header.compression });
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    out
}

/// Write `log` as MCAP, one `forensics.TagSample` channel per tag, messages
/// interleaved in time order (so chunks cover short time spans and a
/// time-range read touches few of them).
pub fn write(path: &Path, log: &RawLog, opts: &WriteOptions) -> Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let wopts = ::mcap::WriteOptions::new()
        .compression(opts.compression)
        .chunk_size(Some(opts.chunk_size))
        .compression_level(opts.compression_level)
        .emit_message_indexes(opts.message_indexes)
        .profile("")
        .library(concat!("forensics ", env!("CARGO_PKG_VERSION")));
    let mcap_err = |e: ::mcap::McapError| Error::Io(std::io::Error::other(e.to_string()));
    let mut w = ::mcap::Writer::with_options(file, wopts).map_err(mcap_err)?;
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
        let t_u = u64::try_from(t).map_err(|_| Error::BadMessage {
            topic: s.tag.clone(),
            log_time_ns: 0,
            detail: format!("time {t} ns is before 1970; MCAP log times are unsigned"),
        })?;
        body.clear();
        encode_sample(&mut body, s.value[i], s.quality[i]);
        let header = ::mcap::records::MessageHeader { channel_id: ids[j], sequence: seq[j], log_time: t_u, publish_time: t_u };
        seq[j] = seq[j].wrapping_add(1);
        w.write_to_known_channel(&header, &body).map_err(mcap_err)?;
        if i + 1 < s.len() {
            heap.push(std::cmp::Reverse((s.t_ns[i + 1], j, i + 1)));
        }
    }
    w.finish().map_err(mcap_err)?;
    let file = w.into_inner();
    file.into_inner().map_err(|e| Error::Io(e.into_error()))?.sync_all()?;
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
    fn flatten_names_leaves_by_path() {
        let v: serde_json::Value = serde_json::from_str(r#"{"pv":1.5,"op":{"a":2,"b":[3,true]},"name":"x","n":null}"#).unwrap();
        let mut out = Vec::new();
        flatten("/plant/LC2", &v, &mut out);
        let names: Vec<&str> = out.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["/plant/LC2.n", "/plant/LC2.op.a", "/plant/LC2.op.b.0", "/plant/LC2.op.b.1", "/plant/LC2.pv"]);
        assert!(out[0].1.is_nan());
        assert_eq!(out[3].1, 1.0);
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
