//! MCAP logs.
//!
//! Contract (`schemas/forensics.TagSample.json`): one channel per tag,
//! topic = tag, message encoding `json`, schema `forensics.TagSample`, body
//! `{"value": number|null, "quality": "good"|…}`, `log_time` = sample time.
//! Any other JSON channel contributes each numeric leaf as tag
//! `<topic>.<field.path>` (array elements as `<field>.<i>`; booleans as 0/1).
//!
//! Batched channels (`schemas/forensics.TagBlock.proto`, [`tagblock`]):
//! topic = tag, message encoding `protobuf`, schema `forensics.TagBlock`
//! (a FileDescriptorSet), one message per run of samples, `log_time` = the
//! first sample's time. They mix freely with the channels above.
//!
//! Reading uses the summary's chunk index when the file has one, so only
//! chunks that overlap the requested time range and hold a requested channel
//! are decompressed; a file without summary (or with a damaged one) is
//! scanned linearly. Chunks before `--from` are skipped only as far as the
//! TagBlock channels' `max_block_span_ns` metadata allows (a block starting
//! in an earlier chunk may reach into the range); blocks starting at or after
//! `--to` are never decoded, blocks ending before `--from` only their times.

pub mod tagblock;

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

/// Schema name of batched tag channels.
pub const TAG_BLOCK_SCHEMA: &str = tagblock::SCHEMA;

/// How [`write`] encodes samples.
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

/// Options of [`write`].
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

/// How a channel's messages become tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ChannelKind {
    TagSample,
    TagBlock,
    JsonFields,
    Unsupported,
}

impl ChannelKind {
    /// One tag per channel, named by the topic.
    fn is_tag_topic(self) -> bool {
        matches!(self, ChannelKind::TagSample | ChannelKind::TagBlock)
    }
}

fn classify(ch: &::mcap::Channel<'_>) -> ChannelKind {
    if ch.message_encoding == "protobuf" {
        return match &ch.schema {
            Some(s) if s.name == TAG_BLOCK_SCHEMA && s.encoding == "protobuf" => ChannelKind::TagBlock,
            _ => ChannelKind::Unsupported,
        };
    }
    if ch.message_encoding != "json" {
        return ChannelKind::Unsupported;
    }
    match &ch.schema {
        Some(s) if s.name == TAG_SAMPLE_SCHEMA => ChannelKind::TagSample,
        Some(s) if !(s.encoding.is_empty() || s.encoding == "jsonschema") => ChannelKind::Unsupported,
        _ => ChannelKind::JsonFields,
    }
}

/// How the messages of one channel are decoded, fixed when the channel is
/// first seen.
struct ChanPlan {
    channel: Arc<::mcap::Channel<'static>>,
    kind: ChannelKind,
    /// Decoded; otherwise counted (linear scans) or left unread (indexed).
    wanted: bool,
    /// Slot of a selected TagSample/TagBlock topic.
    slot: Option<u32>,
}

/// What decoding a chunk needs: shared read-only by the threads that
/// decode chunks in parallel.
struct Plan<'f> {
    filter: &'f TagFilter,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    /// `--sort`: times inside a TagBlock may go backwards (sorted later).
    sort: bool,
    /// Channel id → index in `chans` (`u32::MAX`: not seen).
    index: Vec<u32>,
    chans: Vec<ChanPlan>,
    /// Slots of selected TagSample/TagBlock topics, by name, so that a JSON
    /// field of the same name lands in the same series.
    topic_slots: HashMap<String, u32>,
    /// Linear scans count the messages of channels they do not decode; the
    /// indexed read leaves them out, as it always has.
    count_unwanted: bool,
}

impl Plan<'_> {
    fn index_of(&self, id: u16) -> Option<u32> {
        self.index.get(usize::from(id)).copied().filter(|&i| i != u32::MAX)
    }

    fn in_range(&self, t: i64) -> bool {
        self.from_ns.is_none_or(|f| t >= f) && self.to_ns.is_none_or(|e| t < e)
    }
}

/// Where a stage's samples go: a known slot, or a JSON field name not yet
/// given one (resolved when the stage is appended, in file order).
enum SegKey {
    Slot(u32),
    Name(String),
}

/// One tag's samples within a stage, in message order.
struct Seg {
    key: SegKey,
    /// The channel of the first message that touched the tag (it lists the
    /// tag in `info` if the tag is new).
    channel: u16,
    /// False while only skipped blocks went here: such a seg creates no
    /// series (the serial reader never touched one for them).
    touched: bool,
    /// Times strictly increasing within the seg.
    increasing: bool,
    t: Vec<i64>,
    v: Vec<f64>,
    q: Vec<Quality>,
}

impl Seg {
    fn push(&mut self, t: i64, v: f64, q: Quality) {
        if self.t.last().is_some_and(|&l| t <= l) {
            self.increasing = false;
        }
        self.t.push(t);
        self.v.push(v);
        self.q.push(q);
    }
}

/// The samples of one chunk (or of a few loose messages) decoded but not yet
/// appended to the tags' series. Chunks are independent, so stages are made
/// in parallel; they are appended in file order, so the result does not
/// depend on the number of threads.
struct Stage {
    /// Messages per plan channel index.
    counts: Vec<u64>,
    messages: u64,
    skipped: u64,
    segs: Vec<Seg>,
    seg_of_slot: Vec<u32>,
    seg_of_name: HashMap<String, u32>,
    /// JSON field names seen, selected or not (for "did you mean").
    leaf_names: BTreeSet<String>,
    /// The first bad message: decoding stopped there. Reported only if the
    /// chunk turns out intact (a damaged chunk is lost whole instead).
    error: Option<Error>,
}

impl Stage {
    fn new(plan: &Plan<'_>) -> Stage {
        Stage {
            counts: vec![0; plan.chans.len()],
            messages: 0,
            skipped: 0,
            segs: Vec::new(),
            seg_of_slot: Vec::new(),
            seg_of_name: HashMap::new(),
            leaf_names: BTreeSet::new(),
            error: None,
        }
    }

    fn new_seg(&mut self, key: SegKey, channel: u16) -> u32 {
        self.segs.push(Seg { key, channel, touched: false, increasing: true, t: Vec::new(), v: Vec::new(), q: Vec::new() });
        (self.segs.len() - 1) as u32
    }

    fn seg_for_slot(&mut self, slot: u32, channel: u16) -> usize {
        let s = slot as usize;
        if s >= self.seg_of_slot.len() {
            self.seg_of_slot.resize(s + 1, u32::MAX);
        }
        if self.seg_of_slot[s] == u32::MAX {
            self.seg_of_slot[s] = self.new_seg(SegKey::Slot(slot), channel);
        }
        self.seg_of_slot[s] as usize
    }

    fn seg_for_name(&mut self, plan: &Plan<'_>, tag: &str, channel: u16) -> usize {
        if let Some(&slot) = plan.topic_slots.get(tag) {
            return self.seg_for_slot(slot, channel);
        }
        if let Some(&i) = self.seg_of_name.get(tag) {
            return i as usize;
        }
        let i = self.new_seg(SegKey::Name(tag.to_string()), channel);
        self.seg_of_name.insert(tag.to_string(), i);
        i as usize
    }

    /// A seg that receives a sample now (creating its series if new).
    fn touch(&mut self, i: usize, channel: u16) -> &mut Seg {
        let seg = &mut self.segs[i];
        if !seg.touched {
            seg.touched = true;
            seg.channel = channel;
        }
        seg
    }

    /// Count and decode one message of plan channel `ci`.
    fn message(&mut self, plan: &Plan<'_>, ci: u32, log_time: u64, data: &[u8]) -> Result<()> {
        let cp = &plan.chans[ci as usize];
        if !cp.wanted && !plan.count_unwanted {
            return Ok(());
        }
        if ci as usize >= self.counts.len() {
            self.counts.resize(ci as usize + 1, 0);
        }
        self.counts[ci as usize] += 1;
        self.messages += 1;
        if !cp.wanted {
            return Ok(());
        }
        let ch = &cp.channel;
        let bad = |detail: String| Error::BadMessage { topic: ch.topic.clone(), log_time_ns: log_time, detail };
        let t = i64::try_from(log_time).map_err(|_| bad("log time beyond year 2262 does not fit signed 64-bit ns".into()))?;
        // A block starting before `--from` may reach into the range.
        let outside = match cp.kind {
            ChannelKind::TagBlock => plan.to_ns.is_some_and(|e| t >= e),
            _ => !plan.in_range(t),
        };
        if outside {
            self.skipped += 1;
            return Ok(());
        }
        match cp.kind {
            ChannelKind::TagSample => {
                let (value, quality) = match tag_sample_fast(data) {
                    Some(x) => x,
                    None => tag_sample(data, &bad)?,
                };
                let slot = cp.slot.expect("a wanted TagSample channel has a slot");
                let i = self.seg_for_slot(slot, ch.id);
                self.touch(i, ch.id).push(t, value, quality);
            }
            ChannelKind::TagBlock => self.block(plan, cp, log_time, data)?,
            ChannelKind::JsonFields => {
                let body: serde_json::Value = serde_json::from_slice(data).map_err(|e| bad(format!("not valid JSON: {e}")))?;
                let mut leaves = Vec::new();
                flatten(&ch.topic, &body, &mut leaves);
                for (tag, v) in leaves {
                    if plan.filter.matches(&tag) {
                        let i = self.seg_for_name(plan, &tag, ch.id);
                        self.touch(i, ch.id).push(t, v, Quality::Good);
                    }
                    self.leaf_names.insert(tag);
                }
            }
            ChannelKind::Unsupported => unreachable!("unsupported channels are never wanted"),
        }
        Ok(())
    }

    /// Decode one TagBlock message (already known to start before `--to`)
    /// straight into its tag's seg.
    fn block(&mut self, plan: &Plan<'_>, cp: &ChanPlan, log_time: u64, data: &[u8]) -> Result<()> {
        let ch = &cp.channel;
        let bad = |detail: String| Error::BadMessage { topic: ch.topic.clone(), log_time_ns: log_time, detail };
        let b = tagblock::parse(data).map_err(|e| bad(e.to_string()))?;
        if u64::try_from(b.start_ns).ok() != Some(log_time) {
            return Err(bad(format!(
                "start_time_ns {} differs from the message's log time (both must be the first sample's time)",
                b.start_ns
            )));
        }
        let i = self.seg_for_slot(cp.slot.expect("a wanted TagBlock channel has a slot"), ch.id);
        let seg = &mut self.segs[i];
        let base = seg.t.len();
        if let Err(e) = b.append_times(&mut seg.t, plan.sort) {
            seg.t.truncate(base);
            return Err(bad(e.to_string()));
        }
        let new = &seg.t[base..];
        // Strictly increasing unless `--sort` let it through unchecked.
        let increasing = !plan.sort || new.windows(2).all(|w| w[1] > w[0]);
        let (first, last) = if increasing {
            (new[0], new[new.len() - 1])
        } else {
            (new.iter().copied().min().unwrap_or(b.start_ns), new.iter().copied().max().unwrap_or(b.start_ns))
        };
        if plan.from_ns.is_some_and(|f| last < f) {
            seg.t.truncate(base);
            self.skipped += 1;
            return Ok(());
        }
        let seg = self.touch(i, ch.id);
        if plan.from_ns.is_none_or(|f| first >= f) && plan.to_ns.is_none_or(|e| last < e) {
            // The whole block: values in one pass, quality filled by runs.
            b.append_values(&mut seg.v);
            seg.q.resize(base + b.count as usize, Quality::Good);
            for &(start, length, q) in b.runs() {
                seg.q[base + start as usize..base + start as usize + length as usize].fill(q);
            }
        } else {
            // Part of it: keep the samples inside the range.
            let mut runs = b.runs().iter().peekable();
            let mut w = base;
            for (k, v) in b.values().enumerate() {
                let t = seg.t[base + k];
                while runs.peek().is_some_and(|r| (r.0 as usize + r.1 as usize) <= k) {
                    runs.next();
                }
                let q = match runs.peek() {
                    Some(r) if r.0 as usize <= k => r.2,
                    _ => Quality::Good,
                };
                if plan.in_range(t) {
                    seg.t[w] = t;
                    seg.v.push(v);
                    seg.q.push(q);
                    w += 1;
                }
            }
            seg.t.truncate(w);
        }
        let kept = &seg.t[base..];
        let joined = base == 0 || kept.first().is_none_or(|&f| f > seg.t[base - 1]);
        seg.increasing &= joined && (increasing || kept.windows(2).all(|w| w[1] > w[0]));
        Ok(())
    }
}

/// One tag's series while reading.
struct Acc {
    series: TagSeries,
    /// A sample (or an unskipped block) reached it: it is in the log.
    created: bool,
    /// Every time so far strictly after the previous one: the order check
    /// has nothing to do.
    ordered: bool,
    /// Samples expected (summary statistics, TagBlock metadata), reserved
    /// up front so that the vectors never grow by doubling.
    expected: usize,
}

/// Accumulates decoded messages into series.
struct Collector<'f> {
    plan: Plan<'f>,
    accs: Vec<Acc>,
    slots: HashMap<String, u32>,
    channels: BTreeMap<u16, ChannelInfo>,
    kinds: HashMap<u16, ChannelKind>,
    /// Every tag seen, selected or not (for "did you mean").
    all_tags: BTreeSet<String>,
    messages: u64,
    skipped: u64,
    /// Damaged stretches (salvage), resolved to topics in `finish`.
    lost: Vec<Lost>,
}

impl<'f> Collector<'f> {
    fn new(opts: &ReadOptions, filter: &'f TagFilter, count_unwanted: bool) -> Self {
        Collector {
            plan: Plan {
                filter,
                from_ns: opts.from_ns,
                to_ns: opts.to_ns,
                sort: opts.sort,
                index: Vec::new(),
                chans: Vec::new(),
                topic_slots: HashMap::new(),
                count_unwanted,
            },
            accs: Vec::new(),
            slots: HashMap::new(),
            channels: BTreeMap::new(),
            kinds: HashMap::new(),
            all_tags: BTreeSet::new(),
            messages: 0,
            skipped: 0,
            lost: Vec::new(),
        }
    }

    fn slot(&mut self, tag: &str) -> u32 {
        if let Some(&s) = self.slots.get(tag) {
            return s;
        }
        let s = self.accs.len() as u32;
        self.accs.push(Acc { series: TagSeries::new(tag), created: false, ordered: true, expected: 0 });
        self.slots.insert(tag.to_string(), s);
        s
    }

    /// The plan index of a channel, adding it when first seen.
    fn plan_channel(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> u32 {
        if let Some(i) = self.plan.index_of(ch.id) {
            return i;
        }
        let kind = classify(ch);
        self.kinds.insert(ch.id, kind);
        let wanted = match kind {
            ChannelKind::TagSample | ChannelKind::TagBlock => self.plan.filter.matches(&ch.topic),
            ChannelKind::JsonFields => true,
            ChannelKind::Unsupported => false,
        };
        let slot = (wanted && kind.is_tag_topic()).then(|| self.slot(&ch.topic));
        if let Some(s) = slot {
            self.plan.topic_slots.insert(ch.topic.clone(), s);
        }
        let id = usize::from(ch.id);
        if id >= self.plan.index.len() {
            self.plan.index.resize(id + 1, u32::MAX);
        }
        self.plan.index[id] = self.plan.chans.len() as u32;
        self.plan.chans.push(ChanPlan { channel: ch.clone(), kind, wanted, slot });
        self.plan.index[id]
    }

    fn kind(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> ChannelKind {
        let i = self.plan_channel(ch);
        self.plan.chans[i as usize].kind
    }

    /// Whether messages of this channel can contribute selected tags.
    fn wants(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> bool {
        let i = self.plan_channel(ch);
        self.plan.chans[i as usize].wanted
    }

    fn info(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> &mut ChannelInfo {
        if !self.channels.contains_key(&ch.id) && self.kind(ch).is_tag_topic() {
            // A TagSample/TagBlock topic is a tag even when not selected (for hints).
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

    /// Count a message; decode it when its channel is wanted.
    fn deliver(&mut self, channel: &Arc<::mcap::Channel<'static>>, log_time: u64, data: &[u8]) -> Result<()> {
        let ci = self.plan_channel(channel);
        let mut stage = Stage::new(&self.plan);
        if let Err(e) = stage.message(&self.plan, ci, log_time, data) {
            stage.error = Some(e);
        }
        self.absorb(vec![stage])
    }

    /// Append stages in file order: counts, new tags (listed under the
    /// channel that first reached them, as a serial read would), then the
    /// samples, each tag on its own thread when there are many.
    fn absorb(&mut self, mut stages: Vec<Stage>) -> Result<()> {
        let mut work: Vec<(u32, usize, usize)> = Vec::new();
        let mut samples = 0usize;
        for (k, st) in stages.iter_mut().enumerate() {
            if let Some(e) = st.error.take() {
                return Err(e);
            }
            self.messages += st.messages;
            self.skipped += st.skipped;
            for (ci, &n) in st.counts.iter().enumerate() {
                if n > 0 {
                    let ch = self.plan.chans[ci].channel.clone();
                    self.info(&ch).messages += n;
                }
            }
            self.all_tags.extend(st.leaf_names.iter().cloned());
            for (j, seg) in st.segs.iter().enumerate() {
                if !seg.touched {
                    continue;
                }
                let slot = match &seg.key {
                    SegKey::Slot(s) => *s,
                    SegKey::Name(n) => self.slot(n),
                };
                if !self.accs[slot as usize].created {
                    let acc = &mut self.accs[slot as usize];
                    acc.created = true;
                    let n = acc.expected;
                    acc.series.t_ns.reserve_exact(n);
                    acc.series.value.reserve_exact(n);
                    acc.series.quality.reserve_exact(n);
                    let tag = acc.series.tag.clone();
                    let ch = self.plan.chans[self.plan.index_of(seg.channel).expect("seg of a planned channel") as usize].channel.clone();
                    self.info(&ch).tags.push(tag);
                }
                samples += seg.t.len();
                work.push((slot, k, j));
            }
        }
        let append = |acc: &mut Acc, seg: &Seg| {
            let s = &mut acc.series;
            if !seg.increasing || s.t_ns.last().zip(seg.t.first()).is_some_and(|(l, f)| f <= l) {
                acc.ordered = false;
            }
            s.t_ns.extend_from_slice(&seg.t);
            s.value.extend_from_slice(&seg.v);
            s.quality.extend_from_slice(&seg.q);
        };
        if samples < 1 << 16 {
            for &(slot, k, j) in &work {
                append(&mut self.accs[slot as usize], &stages[k].segs[j]);
            }
        } else {
            // Stable by slot: each tag gets its segs in file order.
            use rayon::prelude::*;
            work.sort_by_key(|w| w.0);
            let mut by_slot: Vec<&[(u32, usize, usize)]> = vec![&[]; self.accs.len()];
            for group in work.chunk_by(|a, b| a.0 == b.0) {
                by_slot[group[0].0 as usize] = group;
            }
            self.accs.par_iter_mut().zip(by_slot.par_iter()).for_each(|(acc, group)| {
                for &(_, k, j) in group.iter() {
                    append(acc, &stages[k].segs[j]);
                }
            });
        }
        Ok(())
    }

    fn finish(self, opts: &ReadOptions, mut source: SourceInfo) -> Result<RawLog> {
        let kinds: BTreeSet<&'static str> = self
            .kinds
            .values()
            .map(|k| match k {
                ChannelKind::TagSample => "tag_sample",
                ChannelKind::TagBlock => "tag_block",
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
        let filter = self.plan.filter;
        source.lost = self
            .lost
            .iter()
            .map(|l| {
                // Every selected, decodable channel when the damage does not say.
                let selected = |id: &u16, c: &ChannelInfo| match self.kinds.get(id) {
                    Some(ChannelKind::TagSample | ChannelKind::TagBlock) => filter.matches(&c.topic),
                    Some(ChannelKind::JsonFields) => true,
                    _ => false,
                };
                let infos: Vec<(&u16, &ChannelInfo)> = match &l.channels {
                    Some(ids) => ids.iter().filter_map(|id| self.channels.get_key_value(id)).collect(),
                    None => self.channels.iter().filter(|(id, c)| selected(id, c)).collect(),
                };
                let tags_of = |id: &u16, c: &ChannelInfo| -> Vec<String> {
                    if self.kinds.get(id).is_some_and(|k| k.is_tag_topic()) { vec![c.topic.clone()] } else { c.tags.clone() }
                };
                let infos: Vec<(&u16, &ChannelInfo)> = infos.into_iter().filter(|(id, c)| selected(id, c)).collect();
                crate::frame::LostSpan {
                    from_ns: l.from_ns,
                    to_ns: l.to_ns,
                    from: crate::frame::rfc3339(l.from_ns),
                    to: l.to_ns.map(crate::frame::rfc3339),
                    channels: infos.iter().map(|(_, c)| c.topic.clone()).collect(),
                    tags: infos.iter().flat_map(|(id, c)| tags_of(id, c)).collect(),
                    channels_exact: l.channels_exact,
                    messages: l.messages,
                    offset: l.offset,
                    cause: l.cause.clone(),
                }
            })
            .collect();
        source.format = "mcap".into();
        source.layout = kinds.into_iter().filter(|k| *k != "unsupported").collect::<Vec<_>>().join("+");
        source.channels = self.channels.into_values().collect();
        source.skipped = self.skipped;
        let mut accs: Vec<Acc> = self.accs.into_iter().filter(|a| a.created).collect();
        accs.sort_by(|a, b| a.series.tag.cmp(&b.series.tag));
        let mut series = Vec::with_capacity(accs.len());
        for mut a in accs {
            // A strictly increasing series passes the check unchanged.
            if !a.ordered {
                a.series.check_order(opts.sort)?;
            }
            let s = &mut a.series;
            if s.t_ns.capacity() > s.len() + s.len() / 8 + 64 {
                // Reserved for a time range that held fewer samples.
                s.t_ns.shrink_to_fit();
                s.value.shrink_to_fit();
                s.quality.shrink_to_fit();
            }
            series.push(a.series);
        }
        let mut log = RawLog { series, source };
        let all: Vec<String> = self.all_tags.into_iter().collect();
        filter.check(&log, &all)?;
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

/// Decode a `forensics.TagSample` body (any valid JSON object form).
fn tag_sample(data: &[u8], bad: &impl Fn(String) -> Error) -> Result<(f64, Quality)> {
    // Typed decode: no map of the whole body.
    let body: TagSampleBody<'_> = serde_json::from_slice(data).map_err(|e| {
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
    Ok((value, quality))
}

/// The body our writer emits, `{"value":<number|null|bool>}` optionally
/// followed by `,"quality":<"label" without escapes|integer|null>`, decoded
/// without a JSON parser (a third of the per-sample read time went to
/// serde). Anything else, including every error, is `None` and goes to
/// [`tag_sample`], so both give the same result on any input.
fn tag_sample_fast(data: &[u8]) -> Option<(f64, Quality)> {
    let rest = data.strip_prefix(b"{\"value\":")?;
    let end = rest.iter().position(|&b| b == b',' || b == b'}')?;
    let (num, rest) = rest.split_at(end);
    let value = match num {
        b"null" => f64::NAN,
        b"true" => 1.0,
        b"false" => 0.0,
        _ if json_number_syntax(num, true) => std::str::from_utf8(num).ok()?.parse::<f64>().ok().filter(|v| v.is_finite())?,
        _ => return None,
    };
    if rest == b"}" {
        return Some((value, Quality::Good));
    }
    let q = rest.strip_prefix(b",\"quality\":")?.strip_suffix(b"}")?;
    let quality = match q {
        b"null" => Quality::Good,
        [b'"', label @ .., b'"'] if !label.iter().any(|&b| b == b'"' || b == b'\\' || b < 0x20) => match label {
            b"good" => Quality::Good,
            _ => Quality::from_label(std::str::from_utf8(label).ok()?),
        },
        _ if json_number_syntax(q, false) => Quality::from_opc(std::str::from_utf8(q).ok()?.parse::<i64>().ok()?),
        _ => return None,
    };
    Some((value, quality))
}

/// Whether `s` is a JSON number (`-?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?`);
/// without `real`, an integer only.
fn json_number_syntax(s: &[u8], real: bool) -> bool {
    let digits = |s: &[u8]| s.iter().take_while(|b| b.is_ascii_digit()).count();
    let s = s.strip_prefix(b"-").unwrap_or(s);
    let n = digits(s);
    if n == 0 || (n > 1 && s[0] == b'0') {
        return false;
    }
    let mut s = &s[n..];
    if !real {
        return s.is_empty();
    }
    if let Some(f) = s.strip_prefix(b".") {
        let n = digits(f);
        if n == 0 {
            return false;
        }
        s = &f[n..];
    }
    if let Some(e) = s.strip_prefix(b"e").or_else(|| s.strip_prefix(b"E")) {
        let e = e.strip_prefix(b"+").or_else(|| e.strip_prefix(b"-")).unwrap_or(e);
        let n = digits(e);
        return n > 0 && n == e.len();
    }
    s.is_empty()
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

fn corrupt(messages_read: u64, detail: String) -> Error {
    Error::CorruptMcap { messages_read, detail }
}

/// Damage found while reading; an error unless salvaging.
#[derive(Default)]
struct Damage {
    /// Damaged stretches of the data section (channel ids resolved later).
    lost: Vec<Lost>,
    /// Damage outside the data (footer, summary): nothing lost by itself.
    structural: Vec<String>,
    /// Messages read before the first damage in the data section.
    messages_before: Option<u64>,
}

struct Lost {
    from_ns: i64,
    to_ns: Option<i64>,
    /// Channel ids that may have lost messages; `None` = every channel.
    channels: Option<BTreeSet<u16>>,
    channels_exact: bool,
    messages: Option<u64>,
    offset: u64,
    cause: String,
}

impl Damage {
    fn lose(&mut self, col: &Collector<'_>, lost: Lost) {
        self.messages_before.get_or_insert(col.messages);
        self.lost.push(lost);
    }

    /// The error to give without `--salvage`, if any.
    fn error(&self, messages: u64) -> Option<Error> {
        let first = self.lost.first().map(|l| format!("{} at byte {}", l.cause, l.offset)).or_else(|| self.structural.first().cloned())?;
        Some(corrupt(self.messages_before.unwrap_or(messages), first))
    }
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
///
/// Damage of any kind (no footer, a summary whose CRC or records are bad, a
/// chunk that does not decompress or fails its CRC, a torn record) is
/// [`Error::CorruptMcap`] unless [`ReadOptions::salvage`] is set; then every
/// intact chunk is read, and [`SourceInfo::lost`] lists what was not. A
/// chunk's messages are used only once the whole chunk has decoded and
/// passed its CRC, so damage never yields invented values.
pub fn read_bytes(buf: &[u8], opts: &ReadOptions) -> Result<RawLog> {
    let filter = TagFilter::new(&opts.tags)?;
    let mut col = Collector::new(opts, &filter, false);
    let mut source = SourceInfo::default();
    let mut dmg = Damage::default();
    let summary = match ::mcap::read::footer(buf) {
        Err(e) => {
            dmg.structural.push(format!("no footer ({e}): the file is truncated and its summary lost"));
            None
        }
        Ok(f) if f.summary_start == 0 => None,
        Ok(f) => match check_summary_crc(buf, &f).and_then(|()| ::mcap::Summary::read(buf).map_err(|e| e.to_string())) {
            Ok(Some(s)) if !s.chunk_indexes.is_empty() => Some(s),
            Ok(_) => None,
            Err(e) => {
                dmg.structural.push(format!("summary section damaged ({e}); the data section was scanned instead"));
                None
            }
        },
    };
    let compression: BTreeSet<String>;
    if let Some(summary) = summary {
        source.indexed = true;
        compression = summary
            .chunk_indexes
            .iter()
            .map(|c| if c.compression.is_empty() { "none".to_string() } else { c.compression.clone() })
            .collect();
        read_indexed(buf, &summary, opts, &mut col, &mut dmg)?;
    } else {
        col.plan.count_unwanted = true;
        compression = read_linear(buf, &mut col, &mut dmg)?;
    }
    source.compression = compression.into_iter().collect();
    if !opts.salvage
        && let Some(e) = dmg.error(col.messages)
    {
        return Err(e);
    }
    if !dmg.lost.is_empty() || !dmg.structural.is_empty() {
        let mut words: Vec<String> = dmg.structural.clone();
        if dmg.lost.is_empty() {
            words.push(format!("every message of the data section was read ({})", col.messages));
        } else {
            words.push(format!("lost {} damaged stretch(es), listed in `lost`; {} intact messages read", dmg.lost.len(), col.messages));
        }
        source.salvage = Some(words.join("; "));
    }
    col.lost = dmg.lost;
    col.finish(opts, source)
}

/// Check the summary section's CRC (footer field; 0 = not written).
fn check_summary_crc(buf: &[u8], f: &::mcap::records::Footer) -> std::result::Result<(), String> {
    if f.summary_crc == 0 {
        return Ok(());
    }
    // From the summary start through the footer's summary_offset_start field.
    let end = buf.len().saturating_sub(::mcap::MAGIC.len() + 4);
    let start = usize::try_from(f.summary_start).unwrap_or(usize::MAX);
    if start >= end {
        return Err(format!("summary start {start} beyond the footer"));
    }
    let calculated = crc32(&buf[start..end]);
    if calculated != f.summary_crc {
        return Err(format!("summary CRC {calculated:08x}, footer says {:08x}", f.summary_crc));
    }
    Ok(())
}

/// CRC-32 (IEEE 802.3, as MCAP uses), bitwise: only the summary section
/// (kilobytes) is checked here; the mcap crate checks chunks.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
        }
    }
    !crc
}

fn read_indexed(buf: &[u8], summary: &::mcap::Summary, opts: &ReadOptions, col: &mut Collector<'_>, dmg: &mut Damage) -> Result<()> {
    let wanted: BTreeSet<u16> = {
        let mut ids: Vec<(u16, Arc<::mcap::Channel<'static>>)> = summary.channels.iter().map(|(id, c)| (*id, c.clone())).collect();
        ids.sort_by_key(|(id, _)| *id);
        ids.into_iter().filter(|(_, c)| col.wants(c)).map(|(id, _)| id).collect()
    };
    // Every channel is listed by `info`.
    let mut all: Vec<&Arc<::mcap::Channel<'static>>> = summary.channels.values().collect();
    all.sort_by_key(|c| c.id);
    for c in all {
        col.info(c);
    }
    // How far past a chunk's last log time its blocks may reach: the wanted
    // TagBlock channels' declared span (None: one of them does not say).
    let reach: Option<i64> = wanted
        .iter()
        .filter_map(|id| summary.channels.get(id))
        .filter(|c| col.kind(c) == ChannelKind::TagBlock)
        .map(|c| c.metadata.get(tagblock::SPAN_KEY).and_then(|v| v.parse::<i64>().ok()).filter(|v| *v >= 0))
        .try_fold(0i64, |acc, span| span.map(|s| acc.max(s)));
    let mut chunks: Vec<&::mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let mut every_chunk = true;
    let mut selected = Vec::with_capacity(chunks.len());
    for ci in chunks {
        let (lo, hi) = (ci.message_start_time as i64, ci.message_end_time as i64);
        let reach_hi = reach.map(|r| hi.saturating_add(r));
        let overlaps = opts.from_ns.is_none_or(|f| reach_hi.is_none_or(|h| h >= f)) && opts.to_ns.is_none_or(|e| lo < e);
        let has_wanted = ci.message_index_offsets.is_empty() || ci.message_index_offsets.keys().any(|id| wanted.contains(id));
        if !overlaps || !has_wanted {
            every_chunk = false;
            continue;
        }
        selected.push((ci, reach_hi));
    }
    reserve_expected(summary, &selected, buf.len(), opts, col);
    // Chunks are decompressed and decoded in parallel, a few per thread at a
    // time (bounded memory), and appended in file order.
    let batch = (rayon::current_num_threads() * 4).max(8);
    for group in selected.chunks(batch) {
        let staged: Vec<::mcap::McapResult<Stage>> = {
            use rayon::prelude::*;
            let plan = &col.plan;
            group.par_iter().map(|(ci, _)| stage_chunk(buf, plan, ci)).collect()
        };
        let mut ready = Vec::with_capacity(group.len());
        for (&(ci, reach_hi), staged) in group.iter().zip(staged) {
            match staged {
                Ok(stage) => ready.push(stage),
                Err(e) => {
                    col.absorb(std::mem::take(&mut ready))?;
                    let indexed = !ci.message_index_offsets.is_empty();
                    let channels = indexed.then(|| ci.message_index_offsets.keys().copied().filter(|id| wanted.contains(id)).collect());
                    let lost = Lost {
                        from_ns: ci.message_start_time as i64,
                        to_ns: reach_hi,
                        channels,
                        channels_exact: indexed,
                        messages: None,
                        offset: ci.chunk_start_offset,
                        cause: format!("chunk damaged: {e}"),
                    };
                    dmg.lose(col, lost);
                }
            }
        }
        col.absorb(ready)?;
    }
    // The summary's statistics say how many messages each channel has: the
    // shortfall names exactly the channels that lost messages.
    if let Some(stats) = summary.stats.as_ref().filter(|_| every_chunk && !dmg.lost.is_empty()) {
        let short: BTreeMap<u16, u64> = wanted
            .iter()
            .map(|id| {
                let expected = stats.channel_message_counts.get(id).copied().unwrap_or(0);
                let read = col.channels.get(id).map_or(0, |c| c.messages);
                (*id, expected.saturating_sub(read))
            })
            .filter(|(_, n)| *n > 0)
            .collect();
        if !stats.channel_message_counts.is_empty() {
            let single = dmg.lost.len() == 1;
            for l in &mut dmg.lost {
                let ids: BTreeSet<u16> = short.keys().copied().filter(|id| l.channels.as_ref().is_none_or(|c| c.contains(id))).collect();
                l.channels = Some(ids);
                if single {
                    l.channels_exact = true;
                    l.messages = Some(short.values().sum());
                }
            }
        }
    }
    Ok(())
}

/// Scan the file record by record (no usable summary). Chunks that fail
/// are skipped whole and the scan goes on with the next record; a torn
/// record (the file cut inside it) ends the scan. Returns the chunk
/// compressions seen.
fn read_linear(buf: &[u8], col: &mut Collector<'_>, dmg: &mut Damage) -> Result<BTreeSet<String>> {
    use ::mcap::records::{Record, op};
    let mut compression = BTreeSet::new();
    if !buf.starts_with(::mcap::MAGIC) {
        return Err(corrupt(0, "bad start magic".into()));
    }
    let mut chans: ::mcap::read::ChannelAccumulator<'static> = ::mcap::read::ChannelAccumulator::default();
    let mut pos = ::mcap::MAGIC.len();
    let mut last_t: Option<u64> = None;
    let mut data_end = false;
    while pos < buf.len() {
        let offset = pos as u64;
        let rest = &buf[pos..];
        let len = rest.get(1..9).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
        let end = len.and_then(|l| usize::try_from(l).ok()).and_then(|l| (pos + 9).checked_add(l)).filter(|&e| e <= buf.len());
        let Some(end) = end else {
            // The file ends inside this record: everything from here on is
            // missing. A torn chunk's intact prefix still decodes (the bytes
            // are the ones written, only the end is missing): its complete
            // records are used.
            let mut recovered = 0u64;
            let mut span = None;
            if rest[0] == op::CHUNK
                && let Some((header, data)) = torn_chunk(&rest[9.min(rest.len())..])
            {
                span = Some((header.message_start_time, header.message_end_time));
                if let Ok(reader) = bounded_chunk(header, data, record_limit(buf)) {
                    for r in reader {
                        let Ok(r) = r else { break };
                        match r {
                            Record::Schema { header, data } => {
                                let _ = chans.add_schema_from_slice(header, &data);
                            }
                            Record::Channel(c) => {
                                let _ = chans.add_channel(c);
                            }
                            Record::Message { header, data } => {
                                let Some(channel) = chans.get(header.channel_id) else { break };
                                last_t = Some(header.log_time);
                                col.deliver(&channel, header.log_time, &data)?;
                                recovered += 1;
                            }
                            _ => {}
                        }
                    }
                }
            }
            let from = last_t.or(span.map(|s| s.0)).unwrap_or(0);
            let cause = match span {
                Some((lo, hi)) => format!(
                    "torn chunk: the file ends {} bytes into it; it covered {} .. {}, {recovered} messages recovered from its intact part, the rest and everything after it missing",
                    rest.len(),
                    crate::frame::rfc3339(lo as i64),
                    crate::frame::rfc3339(hi as i64)
                ),
                None => format!(
                    "torn record (opcode 0x{:02x}): the file ends {} bytes into it, everything after it missing",
                    rest[0],
                    rest.len()
                ),
            };
            // Messages before the damage include the recovered ones.
            dmg.lose(col, Lost { from_ns: from as i64, to_ns: None, channels: None, channels_exact: false, messages: None, offset, cause });
            return Ok(compression);
        };
        let record = parse_record(rest[0], &buf[pos + 9..end]);
        pos = end;
        match record {
            Ok(Record::Schema { header, data }) => {
                if let Err(e) = chans.add_schema_from_slice(header, &data) {
                    dmg.structural.push(format!("schema record at byte {offset}: {e}"));
                }
            }
            Ok(Record::Channel(c)) => {
                if let Err(e) = chans.add_channel(c) {
                    dmg.structural.push(format!("channel record at byte {offset}: {e}"));
                }
            }
            Ok(Record::Message { header, data }) => match chans.get(header.channel_id) {
                Some(channel) => {
                    last_t = Some(header.log_time);
                    col.deliver(&channel, header.log_time, &data)?;
                }
                None => {
                    let t = header.log_time as i64;
                    let cause = format!("message on unknown channel {}", header.channel_id);
                    let lost = Lost { from_ns: t, to_ns: Some(t), channels: None, channels_exact: false, messages: Some(1), offset, cause };
                    dmg.lose(col, lost);
                }
            },
            Ok(Record::Chunk { header, data }) => {
                compression.insert(if header.compression.is_empty() { "none".to_string() } else { header.compression.clone() });
                let (lo, hi) = (header.message_start_time, header.message_end_time);
                // Decode the whole chunk (CRC checked at its end) before
                // using any of it.
                let records: std::result::Result<Vec<Record<'static>>, ::mcap::McapError> =
                    bounded_chunk(header, data.as_ref(), record_limit(buf)).and_then(|r| r.map(|x| x.map(Record::into_owned)).collect());
                let applied = records.map_err(|e| e.to_string()).and_then(|records| {
                    let mut staged = Vec::new();
                    for r in records {
                        match r {
                            Record::Schema { header, data } => chans.add_schema(header, data).map_err(|e| e.to_string())?,
                            Record::Channel(c) => chans.add_channel(c).map_err(|e| e.to_string())?,
                            Record::Message { header, data } => {
                                let channel = chans
                                    .get(header.channel_id)
                                    .ok_or_else(|| format!("message on unknown channel {}", header.channel_id))?;
                                staged.push(::mcap::Message {
                                    channel,
                                    sequence: header.sequence,
                                    log_time: header.log_time,
                                    publish_time: header.publish_time,
                                    data,
                                });
                            }
                            _ => {}
                        }
                    }
                    Ok(staged)
                });
                match applied {
                    Ok(staged) => {
                        // One stage for the chunk, as in the indexed read.
                        let ids: Vec<u32> = staged.iter().map(|m| col.plan_channel(&m.channel)).collect();
                        let mut stage = Stage::new(&col.plan);
                        for (m, ci) in staged.iter().zip(ids) {
                            last_t = Some(m.log_time);
                            if let Err(e) = stage.message(&col.plan, ci, m.log_time, &m.data) {
                                stage.error = Some(e);
                                break;
                            }
                        }
                        col.absorb(vec![stage])?;
                    }
                    Err(e) => {
                        let cause = format!("chunk damaged: {e}");
                        let lost = Lost {
                            from_ns: lo as i64,
                            to_ns: Some(hi as i64),
                            channels: None,
                            channels_exact: false,
                            messages: None,
                            offset,
                            cause,
                        };
                        dmg.lose(col, lost);
                    }
                }
            }
            Ok(Record::DataEnd(_)) => {
                data_end = true;
                break;
            }
            Ok(Record::Footer(_)) => break,
            Ok(_) => {}
            Err(e) => dmg.structural.push(format!("record at byte {offset} (opcode 0x{:02x}) undecodable: {e}", buf[offset as usize])),
        }
    }
    if !data_end && !dmg.lost.iter().any(|l| l.to_ns.is_none()) {
        // Cut exactly between two records: what came after is unknown.
        let from = last_t.unwrap_or(0) as i64;
        let cause = "the file ends without a data-end record".to_string();
        dmg.lose(
            col,
            Lost { from_ns: from, to_ns: None, channels: None, channels_exact: false, messages: None, offset: buf.len() as u64, cause },
        );
    }
    Ok(compression)
}

/// `mcap::parse_record`, except that an attachment too short for its own
/// header, length and CRC is an error: the crate slices
/// `body[header_len..body.len() - 4]` unchecked and panicked (found by
/// fuzzing; `tests/it/source/fuzz_inputs.rs`).
fn parse_record(opcode: u8, body: &[u8]) -> ::mcap::McapResult<::mcap::records::Record<'_>> {
    if opcode == ::mcap::records::op::ATTACHMENT {
        // log_time, create_time, name, media_type, data length; CRC after the data.
        let str_end = |at: usize| -> Option<usize> {
            let len = u32::from_le_bytes(body.get(at..at.checked_add(4)?)?.try_into().ok()?);
            at.checked_add(4)?.checked_add(usize::try_from(len).ok()?)
        };
        let header_len = str_end(16).and_then(str_end).and_then(|e| e.checked_add(8));
        if header_len.and_then(|h| h.checked_add(4)).is_none_or(|min| body.len() < min) {
            return Err(::mcap::McapError::UnexpectedEof);
        }
    }
    ::mcap::parse_record(opcode, body)
}

/// Longest record accepted: the file's size, or 256 MiB for small files (a
/// record inside a compressed chunk may be longer than the chunk). The mcap
/// crate's chunk readers (`read::ChunkReader`, `Summary::stream_chunk`)
/// trust the 64-bit length of a record inside a chunk and reserve that much
/// memory before decompressing it: one damaged byte asked for terabytes and
/// aborted the process (found by fuzzing; `tests/it/source/fuzz_inputs.rs`).
fn record_limit(buf: &[u8]) -> usize {
    buf.len().max(256 << 20)
}

/// The records of one chunk (header and compressed bytes, possibly torn),
/// like `mcap::read::ChunkReader` (uncompressed CRC checked at the end) but
/// with a record length limit: a longer record is `McapError::RecordTooLarge`.
fn bounded_chunk<'a>(header: ::mcap::records::ChunkHeader, data: &'a [u8], limit: usize) -> ::mcap::McapResult<BoundedRecords<'a>> {
    // The chunk again as a record for the sans-io reader, which applies its
    // record length limit inside chunks too. A torn chunk's compressed size
    // is cut to the bytes there are.
    let compressed = header.compressed_size.min(data.len() as u64);
    let mut head = Vec::with_capacity(9 + 40 + header.compression.len());
    let compression_len = u32::try_from(header.compression.len()).map_err(|_| ::mcap::McapError::BadIndex)?;
    let body_len = 8 + 8 + 8 + 4 + 4 + u64::from(compression_len) + 8 + compressed;
    head.push(::mcap::records::op::CHUNK);
    head.extend_from_slice(&body_len.to_le_bytes());
    head.extend_from_slice(&header.message_start_time.to_le_bytes());
    head.extend_from_slice(&header.message_end_time.to_le_bytes());
    head.extend_from_slice(&header.uncompressed_size.to_le_bytes());
    head.extend_from_slice(&header.uncompressed_crc.to_le_bytes());
    head.extend_from_slice(&compression_len.to_le_bytes());
    head.extend_from_slice(header.compression.as_bytes());
    head.extend_from_slice(&compressed.to_le_bytes());
    let options = ::mcap::sans_io::LinearReaderOptions::default()
        .with_record_length_limit(limit)
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true);
    Ok(BoundedRecords {
        reader: ::mcap::sans_io::LinearReader::new_with_options(options),
        head,
        head_pos: 0,
        rest: &data[..compressed as usize],
    })
}

/// Records out of the mcap crate's sans-io reader, fed `head` then `rest`.
struct BoundedRecords<'a> {
    reader: ::mcap::sans_io::LinearReader,
    head: Vec<u8>,
    head_pos: usize,
    rest: &'a [u8],
}

impl BoundedRecords<'_> {
    /// Feed the reader its next bytes.
    fn feed(&mut self, need: usize) {
        if self.head_pos < self.head.len() {
            let n = need.min(self.head.len() - self.head_pos);
            self.reader.insert(n).copy_from_slice(&self.head[self.head_pos..self.head_pos + n]);
            self.reader.notify_read(n);
            self.head_pos += n;
        } else {
            let n = need.min(self.rest.len());
            self.reader.insert(n).copy_from_slice(&self.rest[..n]);
            self.reader.notify_read(n);
            self.rest = &self.rest[n..];
        }
    }

    /// Every record, borrowed from the reader's buffer (the iterator must
    /// copy each one out); stops at the first error, `f`'s or the reader's.
    fn visit(mut self, mut f: impl FnMut(u8, &[u8]) -> ::mcap::McapResult<()>) -> ::mcap::McapResult<()> {
        loop {
            let need = match self.reader.next_event() {
                None => return Ok(()),
                Some(Ok(::mcap::sans_io::LinearReadEvent::ReadRequest(need))) => need,
                Some(Ok(::mcap::sans_io::LinearReadEvent::Record { data, opcode })) => {
                    f(opcode, data)?;
                    continue;
                }
                Some(Err(e)) => return Err(e),
            };
            self.feed(need);
        }
    }
}

impl Iterator for BoundedRecords<'_> {
    type Item = ::mcap::McapResult<::mcap::records::Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(::mcap::sans_io::LinearReadEvent::ReadRequest(need)) => self.feed(need),
                Ok(::mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                    return Some(parse_record(opcode, data).map(::mcap::records::Record::into_owned));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}

/// Reserve each selected tag's expected samples before reading, so that its
/// vectors are allocated once at their final size (doubling growth briefly
/// needs up to three times the final memory): TagSample channels have one
/// message per sample (summary statistics), TagBlock channels written by us
/// say their sample count ([`tagblock::SAMPLES_KEY`]). A time range scales
/// the count by its share of the file's span. Counts that cannot be true
/// (more values than 8-byte slots in the chunks' uncompressed bytes, or
/// 16 per byte of the file) are ignored.
fn reserve_expected(
    summary: &::mcap::Summary,
    selected: &[(&::mcap::records::ChunkIndex, Option<i64>)],
    file_len: usize,
    opts: &ReadOptions,
    col: &mut Collector<'_>,
) {
    let stats = summary.stats.as_ref();
    let (lo, hi) = stats.map_or((0, 0), |s| (s.message_start_time as i64, s.message_end_time as i64));
    let share = match (opts.from_ns, opts.to_ns) {
        (None, None) => 1.0,
        (f, t) if hi > lo => {
            let (a, b) = (f.unwrap_or(lo).max(lo), t.unwrap_or(hi).min(hi));
            (b.saturating_sub(a) as f64 / (hi - lo) as f64).clamp(0.0, 1.0)
        }
        _ => 1.0,
    };
    let mut want: Vec<(u32, u64)> = Vec::new();
    for cp in &col.plan.chans {
        let Some(slot) = cp.slot else { continue };
        let n = match cp.kind {
            ChannelKind::TagSample => stats.and_then(|s| s.channel_message_counts.get(&cp.channel.id).copied()),
            ChannelKind::TagBlock => cp.channel.metadata.get(tagblock::SAMPLES_KEY).and_then(|v| v.parse::<u64>().ok()),
            _ => None,
        };
        if let Some(n) = n {
            let n = if share >= 1.0 { n } else { (n as f64 * share).ceil() as u64 + 1024 };
            want.push((slot, n));
        }
    }
    let room = selected.iter().map(|(ci, _)| ci.uncompressed_size / 8).sum::<u64>().min(file_len as u64 * 16);
    if want.iter().map(|w| w.1).sum::<u64>() > room {
        return;
    }
    for (slot, n) in want {
        col.accs[slot as usize].expected += n as usize;
    }
}

/// The header and compressed bytes of the chunk `ci` points at.
fn chunk_record<'a>(buf: &'a [u8], ci: &::mcap::records::ChunkIndex) -> ::mcap::McapResult<(::mcap::records::ChunkHeader, &'a [u8])> {
    use ::mcap::records::Record;
    let start = usize::try_from(ci.chunk_start_offset).map_err(|_| ::mcap::McapError::BadIndex)?;
    let end = ci
        .chunk_start_offset
        .checked_add(ci.chunk_length)
        .and_then(|e| usize::try_from(e).ok())
        .filter(|&e| e <= buf.len() && e >= start.saturating_add(9))
        .ok_or(::mcap::McapError::BadIndex)?;
    match ::mcap::parse_record(::mcap::records::op::CHUNK, &buf[start + 9..end])? {
        Record::Chunk { header, data: std::borrow::Cow::Borrowed(data) } => Ok((header, data)),
        _ => Err(::mcap::McapError::BadIndex),
    }
}

/// Decompress one indexed chunk (with [`record_limit`], CRC checked at its
/// end) and decode its messages into a [`Stage`], straight from the
/// decompressed records (no copy of each message as the crate's iterators
/// make). Any damage is the error; a bad message is kept in the stage.
fn stage_chunk(buf: &[u8], plan: &Plan<'_>, ci: &::mcap::records::ChunkIndex) -> ::mcap::McapResult<Stage> {
    use ::mcap::records::Record;
    let (header, data) = chunk_record(buf, ci)?;
    let mut stage = Stage::new(plan);
    bounded_chunk(header, data, record_limit(buf))?.visit(|opcode, body| {
        if let Record::Message { header, data } = parse_record(opcode, body)? {
            let ci = plan.index_of(header.channel_id).ok_or(::mcap::McapError::UnknownChannel(header.sequence, header.channel_id))?;
            if stage.error.is_none()
                && let Err(e) = stage.message(plan, ci, header.log_time, &data)
            {
                stage.error = Some(e);
            }
        }
        Ok(())
    })?;
    Ok(stage)
}

/// The header and available compressed bytes of a chunk record cut short.
fn torn_chunk(body: &[u8]) -> Option<(::mcap::records::ChunkHeader, &[u8])> {
    let u64_at = |i: usize| body.get(i..i + 8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
    let name_len = body.get(28..32).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)?;
    let compression = std::str::from_utf8(body.get(32..32usize.checked_add(name_len)?)?).ok()?.to_string();
    let data_at = 32 + name_len + 8;
    let header = ::mcap::records::ChunkHeader {
        message_start_time: u64_at(0)?,
        message_end_time: u64_at(8)?,
        uncompressed_size: u64_at(16)?,
        uncompressed_crc: body.get(24..28).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))?,
        compression,
        compressed_size: u64_at(32 + name_len)?,
    };
    Some((header, body.get(data_at..)?))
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
fn log_time(tag: &str, t: i64) -> Result<u64> {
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

    /// A file mixing every kind, in many chunks: two TagBlock tags (regular
    /// and irregular blocks, quality runs), a TagSample tag whose bodies
    /// take both the fast and the serde path, a JSON field channel.
    fn mixed_file(chunk_size: u64) -> Vec<u8> {
        let mut w =
            ::mcap::Writer::with_options(std::io::Cursor::new(Vec::new()), ::mcap::WriteOptions::new().chunk_size(Some(chunk_size)))
                .unwrap();
        let fds = tagblock::file_descriptor_set();
        let sb = w.add_schema(TAG_BLOCK_SCHEMA, "protobuf", &fds).unwrap();
        let ss = w.add_schema(TAG_SAMPLE_SCHEMA, "jsonschema", b"{}").unwrap();
        let meta = BTreeMap::from([(tagblock::SPAN_KEY.to_string(), "2000000".to_string())]);
        let ids = [
            w.add_channel(sb, "B1.pv", "protobuf", &meta).unwrap(),
            w.add_channel(sb, "B2.pv", "protobuf", &BTreeMap::new()).unwrap(),
            w.add_channel(ss, "S.pv", "json", &BTreeMap::new()).unwrap(),
            w.add_channel(0, "/plant/J", "json", &BTreeMap::new()).unwrap(),
        ];
        let mut msgs: Vec<(i64, usize, Vec<u8>)> = Vec::new();
        let (mut body, mut scratch) = (Vec::new(), Vec::new());
        for (j, n) in [(0usize, 60_000i64), (1, 45_000)] {
            let t: Vec<i64> = (0..n).map(|k| 1_000_000 + k * 1_000 + if j == 1 { (k * 7) % 300 } else { 0 }).collect();
            let v: Vec<f64> = (0..n).map(|k| if k % 997 == 0 { f64::NAN } else { (k as f64 * 0.01).sin() }).collect();
            let q: Vec<Quality> = (0..n).map(|k| if k % 1_500 < 20 { Quality::Bad } else { Quality::Good }).collect();
            for a in (0..n as usize).step_by(1_000) {
                let b = (a + 1_000).min(n as usize);
                tagblock::encode(&mut body, &t[a..b], &v[a..b], &q[a..b], if j == 0 { 1_000 } else { 0 }, &mut scratch);
                msgs.push((t[a], j, body.clone()));
            }
        }
        let bodies = [
            r#"{"value":1.5,"quality":"good"}"#,
            r#"{"value": 2.5}"#,
            r#"{"value":-0,"quality":192}"#,
            r#"{"value":null,"quality":"bad"}"#,
            r#"{"quality":"uncertain","value":3e-7}"#,
            r#"{"value":true,"quality":"\u0067ood"}"#,
            r#"{"value":4,"quality":null,"x":1}"#,
        ];
        for k in 0..5_000i64 {
            msgs.push((1_000_000 + k * 3_000, 2, bodies[k as usize % bodies.len()].as_bytes().to_vec()));
            msgs.push((1_000_500 + k * 3_000, 3, format!(r#"{{"a":{k},"b":[{},true]}}"#, k % 5).into_bytes()));
        }
        msgs.sort_by_key(|m| (m.0, m.1));
        for (seq, (t, j, body)) in msgs.iter().enumerate() {
            let h =
                ::mcap::records::MessageHeader { channel_id: ids[*j], sequence: seq as u32, log_time: *t as u64, publish_time: *t as u64 };
            w.write_to_known_channel(&h, body).unwrap();
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    fn read_with_threads(buf: &[u8], threads: usize, opts: &ReadOptions) -> String {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        // Debug text: NaN compares equal to NaN there, and every field counts.
        format!("{:?}", pool.install(|| read_bytes(buf, opts)).unwrap())
    }

    /// Chunks decode in parallel but are appended in file order: the log is
    /// the same whatever the number of threads, and a time range gives the
    /// full read's samples inside it.
    #[test]
    fn parallel_read_does_not_depend_on_threads() {
        let buf = mixed_file(16 * 1024);
        let all = ReadOptions::default();
        let one = read_with_threads(&buf, 1, &all);
        assert_eq!(read_with_threads(&buf, 2, &all), one);
        assert_eq!(read_with_threads(&buf, 3, &all), one);
        let full = read_bytes(&buf, &all).unwrap();
        assert_eq!(full.tags(), ["/plant/J.a", "/plant/J.b.0", "/plant/J.b.1", "B1.pv", "B2.pv", "S.pv"]);
        assert_eq!(full.series[3].len(), 60_000);
        assert_eq!(full.series[5].len(), 5_000);
        assert!(full.series[3].quality[5] == Quality::Bad && full.series[3].quality[20] == Quality::Good);
        let mut ranged = ReadOptions::default();
        ranged.from_ns = Some(7_654_321);
        ranged.to_ns = Some(33_333_333);
        ranged.tags = vec!["B*".into(), "S.pv".into()];
        let r1 = read_with_threads(&buf, 1, &ranged);
        assert_eq!(read_with_threads(&buf, 2, &ranged), r1);
        let r = read_bytes(&buf, &ranged).unwrap();
        for s in &r.series {
            let f = full.series.iter().find(|f| f.tag == s.tag).unwrap();
            let keep: Vec<usize> = (0..f.len()).filter(|&i| (7_654_321..33_333_333).contains(&f.t_ns[i])).collect();
            assert_eq!(s.t_ns, keep.iter().map(|&i| f.t_ns[i]).collect::<Vec<_>>(), "{}", s.tag);
            assert_eq!(s.quality, keep.iter().map(|&i| f.quality[i]).collect::<Vec<_>>(), "{}", s.tag);
            assert!(s.value.iter().zip(&keep).all(|(v, &i)| v.to_bits() == f.value[i].to_bits()), "{}", s.tag);
        }
    }

    /// The fast TagSample decoder agrees with serde wherever it answers, and
    /// declines whatever it does not handle exactly.
    #[test]
    fn fast_tag_sample_agrees_with_serde() {
        let bad = |d: String| Error::BadMessage { topic: "x".into(), log_time_ns: 0, detail: d };
        let cases = [
            r#"{"value":1.5,"quality":"good"}"#,
            r#"{"value":-0.0}"#,
            r#"{"value":1e-300,"quality":"Bad"}"#,
            r#"{"value":null,"quality":"uncertain"}"#,
            r#"{"value":true,"quality":192}"#,
            r#"{"value":false,"quality":-3}"#,
            r#"{"value":12,"quality":null}"#,
            r#"{"value":1E+2}"#,
            r#"{"value":01}"#,
            r#"{"value":1.}"#,
            r#"{"value":.5}"#,
            r#"{"value":1e999}"#,
            r#"{"value":"1"}"#,
            r#"{"value":1,"quality":1.0}"#,
            r#"{"value":1,"quality":"go"od"}"#,
            r#"{"value":1}}"#,
            r#"{"value":1,"quality":"good"} "#,
            r#"{"value":+1}"#,
            r#"{"value":-}"#,
            r#"{"value":1,"quality":99999999999999999999}"#,
            r#"{"value":1,"quality":"ok"}"#,
            r#"{"value":2.5e3,"quality":"g"}"#,
        ];
        let mut fast = 0;
        for c in cases {
            let slow = tag_sample(c.as_bytes(), &bad);
            match tag_sample_fast(c.as_bytes()) {
                Some((v, q)) => {
                    fast += 1;
                    let (sv, sq) = slow.unwrap_or_else(|e| panic!("{c}: fast path accepted what serde refuses: {e}"));
                    assert!(v.to_bits() == sv.to_bits() || (v.is_nan() && sv.is_nan()), "{c}");
                    assert_eq!(q, sq, "{c}");
                }
                None => assert!(!matches!(c, r#"{"value":1.5,"quality":"good"}"# | r#"{"value":null,"quality":"uncertain"}"#), "{c}"),
            }
        }
        assert_eq!(fast, 10);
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
