//! Samples decoded but not yet appended: a [`Stage`] per chunk (or per
//! loose message), one [`Seg`] per tag, TagBlock messages trimmed to the
//! time range straight into their seg.

use std::collections::{BTreeSet, HashMap};

use super::plan::{ChanPlan, Plan};
use super::tagblock;
use crate::error::{Error, Result};
use crate::frame::Quality;

/// Where a stage's samples go: a known slot, or a JSON field name not yet
/// given one (resolved when the stage is appended, in file order).
pub(super) enum SegKey {
    Slot(u32),
    Name(String),
}

/// One tag's samples within a stage, in message order.
pub(super) struct Seg {
    pub(super) key: SegKey,
    /// The channel of the first message that touched the tag (it lists the
    /// tag in `info` if the tag is new).
    pub(super) channel: u16,
    /// False while only skipped blocks went here: such a seg creates no
    /// series (the serial reader never touched one for them).
    pub(super) touched: bool,
    /// Times strictly increasing within the seg.
    pub(super) increasing: bool,
    pub(super) t: Vec<i64>,
    pub(super) v: Vec<f64>,
    pub(super) q: Vec<Quality>,
}

impl Seg {
    pub(super) fn push(&mut self, t: i64, v: f64, q: Quality) {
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
pub(super) struct Stage {
    /// Messages per plan channel index.
    pub(super) counts: Vec<u64>,
    pub(super) messages: u64,
    pub(super) skipped: u64,
    pub(super) segs: Vec<Seg>,
    seg_of_slot: Vec<u32>,
    seg_of_name: HashMap<String, u32>,
    /// JSON field names seen, selected or not (for "did you mean").
    pub(super) leaf_names: BTreeSet<String>,
    /// The first bad message: decoding stopped there. Reported only if the
    /// chunk turns out intact (a damaged chunk is lost whole instead).
    pub(super) error: Option<Error>,
}

impl Stage {
    pub(super) fn new(plan: &Plan<'_>) -> Stage {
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

    pub(super) fn seg_for_slot(&mut self, slot: u32, channel: u16) -> usize {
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
    pub(super) fn touch(&mut self, i: usize, channel: u16) -> &mut Seg {
        let seg = &mut self.segs[i];
        if !seg.touched {
            seg.touched = true;
            seg.channel = channel;
        }
        seg
    }

    /// Named numeric fields of one message at time `t` (a JSON channel's
    /// leaves) into the segs of the selected ones; every name is remembered
    /// for "did you mean".
    pub(super) fn fields(&mut self, plan: &Plan<'_>, channel: u16, t: i64, fields: Vec<(String, f64)>) {
        for (tag, v) in fields {
            if plan.filter.matches(&tag) {
                let i = self.seg_for_name(plan, &tag, channel);
                self.touch(i, channel).push(t, v, Quality::Good);
            }
            self.leaf_names.insert(tag);
        }
    }

    /// Decode one TagBlock message (already known to start before `--to`)
    /// straight into its tag's seg.
    pub(super) fn block(&mut self, plan: &Plan<'_>, cp: &ChanPlan, log_time: u64, data: &[u8]) -> Result<()> {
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
