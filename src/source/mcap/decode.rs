//! The decode step: which decoder a channel's messages go to, and the
//! dispatch to it. [`Decoder::for_channel`] is the one place that maps a
//! channel's message encoding and schema to a decoder; [`Stage::message`]
//! the one place that runs it. A decoder yields one sample (TagSample), a
//! run of samples of one tag (TagBlock), or named numeric fields of one
//! time ([`Stage::fields`], JSON). A new encoding (ROS 2 CDR, a protobuf
//! schema of another tool) is a variant of [`Decoder`], a branch in each of
//! the two, and its decoder in a file of its own beside [`super::json`] and
//! [`super::tagblock`]; a decoder of named fields needs nothing else.

use super::json::{self, tag_sample, tag_sample_fast};
use super::plan::Plan;
use super::stage::Stage;
use super::{TAG_BLOCK_SCHEMA, TAG_SAMPLE_SCHEMA};
use crate::error::{Error, Result};
use crate::source::TagFilter;

/// How a channel's messages become tags: one decoder per channel, chosen
/// by [`Decoder::for_channel`] when the channel is first seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Decoder {
    /// `forensics.TagSample` JSON: one sample per message, topic = tag.
    TagSample,
    /// `forensics.TagBlock` protobuf: a run of samples per message, topic = tag.
    TagBlock,
    /// Any other JSON: each numeric leaf a tag `<topic>.<path>`.
    JsonFields,
    /// No decoder (other encodings and schemas): counted and listed, never read.
    Unsupported,
}

impl Decoder {
    /// The decoder of `ch`'s messages, from its message encoding and its
    /// schema's name and encoding.
    pub(super) fn for_channel(ch: &::mcap::Channel<'_>) -> Decoder {
        if ch.message_encoding == "protobuf" {
            return match &ch.schema {
                Some(s) if s.name == TAG_BLOCK_SCHEMA && s.encoding == "protobuf" => Decoder::TagBlock,
                _ => Decoder::Unsupported,
            };
        }
        if ch.message_encoding != "json" {
            return Decoder::Unsupported;
        }
        match &ch.schema {
            Some(s) if s.name == TAG_SAMPLE_SCHEMA => Decoder::TagSample,
            Some(s) if !(s.encoding.is_empty() || s.encoding == "jsonschema") => Decoder::Unsupported,
            _ => Decoder::JsonFields,
        }
    }

    /// One tag per channel, named by the topic.
    pub(super) fn is_tag_topic(self) -> bool {
        matches!(self, Decoder::TagSample | Decoder::TagBlock)
    }

    /// Whether messages of a channel on `topic` can contribute tags that
    /// `filter` selects (a JSON channel's leaves are filtered one by one).
    pub(super) fn wants(self, topic: &str, filter: &TagFilter) -> bool {
        match self {
            Decoder::TagSample | Decoder::TagBlock => filter.matches(topic),
            Decoder::JsonFields => true,
            Decoder::Unsupported => false,
        }
    }

    /// The name in [`SourceInfo::layout`](crate::frame::SourceInfo::layout).
    pub(super) fn label(self) -> &'static str {
        match self {
            Decoder::TagSample => "tag_sample",
            Decoder::TagBlock => "tag_block",
            Decoder::JsonFields => "json_fields",
            Decoder::Unsupported => "unsupported",
        }
    }
}

impl Stage {
    /// Count and decode one message of plan channel `ci`.
    pub(super) fn message(&mut self, plan: &Plan<'_>, ci: u32, log_time: u64, data: &[u8]) -> Result<()> {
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
        let outside = match cp.decoder {
            Decoder::TagBlock => plan.to_ns.is_some_and(|e| t >= e),
            _ => !plan.in_range(t),
        };
        if outside {
            self.skipped += 1;
            return Ok(());
        }
        match cp.decoder {
            Decoder::TagSample => {
                let (value, quality) = match tag_sample_fast(data) {
                    Some(x) => x,
                    None => tag_sample(data, &bad)?,
                };
                let slot = cp.slot.expect("a wanted TagSample channel has a slot");
                let i = self.seg_for_slot(slot, ch.id);
                self.touch(i, ch.id).push(t, value, quality);
            }
            Decoder::TagBlock => self.block(plan, cp, log_time, data)?,
            Decoder::JsonFields => self.fields(plan, ch.id, t, json::leaves(&ch.topic, data).map_err(bad)?),
            Decoder::Unsupported => unreachable!("unsupported channels are never wanted"),
        }
        Ok(())
    }
}
