//! Stages appended into the tags' series in file order, channels listed
//! for `info`, and the finished [`RawLog`].

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::Arc;

use super::decode::Decoder;
use super::plan::{ChanPlan, Plan};
use super::salvage::Lost;
use super::stage::{Seg, SegKey, Stage};
use crate::error::{Error, Result};
use crate::frame::{ChannelInfo, RawLog, SourceInfo, TagSeries};
use crate::source::{ReadOptions, TagFilter};

/// One tag's series while reading.
pub(super) struct Acc {
    pub(super) series: TagSeries,
    /// A sample (or an unskipped block) reached it: it is in the log.
    created: bool,
    /// Every time so far strictly after the previous one: the order check
    /// has nothing to do.
    ordered: bool,
    /// Samples expected (summary statistics, TagBlock metadata), reserved
    /// up front so that the vectors never grow by doubling.
    pub(super) expected: usize,
}

/// Accumulates decoded messages into series.
pub(super) struct Collector<'f> {
    pub(super) plan: Plan<'f>,
    pub(super) accs: Vec<Acc>,
    pub(super) slots: HashMap<String, u32>,
    pub(super) channels: BTreeMap<u16, ChannelInfo>,
    decoders: HashMap<u16, Decoder>,
    /// Every tag seen, selected or not (for "did you mean").
    all_tags: BTreeSet<String>,
    pub(super) messages: u64,
    pub(super) skipped: u64,
    /// Damaged stretches (salvage), resolved to topics in `finish`.
    pub(super) lost: Vec<Lost>,
}

impl<'f> Collector<'f> {
    pub(super) fn new(opts: &ReadOptions, filter: &'f TagFilter, count_unwanted: bool) -> Self {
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
            decoders: HashMap::new(),
            all_tags: BTreeSet::new(),
            messages: 0,
            skipped: 0,
            lost: Vec::new(),
        }
    }

    pub(super) fn slot(&mut self, tag: &str) -> u32 {
        if let Some(&s) = self.slots.get(tag) {
            return s;
        }
        let s = self.accs.len() as u32;
        self.accs.push(Acc { series: TagSeries::new(tag), created: false, ordered: true, expected: 0 });
        self.slots.insert(tag.to_string(), s);
        s
    }

    /// The plan index of a channel, adding it when first seen.
    pub(super) fn plan_channel(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> u32 {
        if let Some(i) = self.plan.index_of(ch.id) {
            return i;
        }
        let decoder = Decoder::for_channel(ch);
        self.decoders.insert(ch.id, decoder.clone());
        let wanted = decoder.wants(&ch.topic, self.plan.filter);
        let slot = (wanted && decoder.is_tag_topic()).then(|| self.slot(&ch.topic));
        if let Some(s) = slot {
            self.plan.topic_slots.insert(ch.topic.clone(), s);
        }
        let id = usize::from(ch.id);
        if id >= self.plan.index.len() {
            self.plan.index.resize(id + 1, u32::MAX);
        }
        self.plan.index[id] = self.plan.chans.len() as u32;
        self.plan.chans.push(ChanPlan { channel: ch.clone(), decoder, wanted, slot });
        self.plan.index[id]
    }

    pub(super) fn decoder(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> Decoder {
        let i = self.plan_channel(ch);
        self.plan.chans[i as usize].decoder.clone()
    }

    /// Whether messages of this channel can contribute selected tags.
    pub(super) fn wants(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> bool {
        let i = self.plan_channel(ch);
        self.plan.chans[i as usize].wanted
    }

    pub(super) fn info(&mut self, ch: &Arc<::mcap::Channel<'static>>) -> &mut ChannelInfo {
        if !self.channels.contains_key(&ch.id) && self.decoder(ch).is_tag_topic() {
            // A TagSample/TagBlock topic is a tag even when not selected (for hints).
            self.all_tags.insert(ch.topic.clone());
        }
        if !self.channels.contains_key(&ch.id) {
            let decoder = self.decoder(ch);
            self.channels.insert(
                ch.id,
                ChannelInfo {
                    topic: ch.topic.clone(),
                    message_encoding: ch.message_encoding.clone(),
                    schema: ch.schema.as_ref().map(|s| s.name.clone()),
                    schema_encoding: ch.schema.as_ref().map(|s| s.encoding.clone()),
                    messages: 0,
                    tags: Vec::new(),
                    decoder: decoder.label().to_string(),
                    unsupported: decoder.unsupported().map(str::to_string),
                },
            );
        }
        self.channels.get_mut(&ch.id).expect("inserted above")
    }

    /// Count a message; decode it when its channel is wanted.
    pub(super) fn deliver(&mut self, channel: &Arc<::mcap::Channel<'static>>, log_time: u64, data: &[u8]) -> Result<()> {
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
    pub(super) fn absorb(&mut self, mut stages: Vec<Stage>) -> Result<()> {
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

    pub(super) fn finish(self, opts: &ReadOptions, mut source: SourceInfo) -> Result<RawLog> {
        let layouts: BTreeSet<&'static str> = self.decoders.values().map(|k| k.label()).collect();
        let decodable = self.decoders.values().any(|k| k.unsupported().is_none());
        if !decodable && let Some(info) = self.channels.values().next() {
            let why = info.unsupported.clone().unwrap_or_default();
            return Err(Error::UnsupportedChannel { topic: info.topic.clone(), why, channels: self.channels.len() });
        }
        let filter = self.plan.filter;
        source.lost = self
            .lost
            .iter()
            .map(|l| {
                // Every selected, decodable channel when the damage does not say.
                let selected = |id: &u16, c: &ChannelInfo| self.decoders.get(id).is_some_and(|k| k.wants(&c.topic, filter));
                let infos: Vec<(&u16, &ChannelInfo)> = match &l.channels {
                    Some(ids) => ids.iter().filter_map(|id| self.channels.get_key_value(id)).collect(),
                    None => self.channels.iter().filter(|(id, c)| selected(id, c)).collect(),
                };
                let tags_of = |id: &u16, c: &ChannelInfo| -> Vec<String> {
                    if self.decoders.get(id).is_some_and(|k| k.is_tag_topic()) { vec![c.topic.clone()] } else { c.tags.clone() }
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
        source.layout = layouts.into_iter().filter(|k| *k != "unsupported").collect::<Vec<_>>().join("+");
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
