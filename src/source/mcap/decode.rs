//! The decode step: which decoder a channel's messages go to, and the
//! dispatch to it. [`Decoder::for_channel`] is the one place that maps a
//! channel's message encoding and schema to a decoder; [`Stage::message`]
//! the one place that runs it. A decoder yields one sample (TagSample), a
//! run of samples of one tag (TagBlock), or named numeric fields of one
//! time ([`Stage::fields`]: JSON, any protobuf schema, ROS 2). A new
//! encoding is a variant of [`Decoder`], a branch in each of the two, and
//! its decoder in a file of its own beside [`super::json`],
//! [`super::protobuf`], [`super::ros2`] and [`super::tagblock`]; a decoder
//! of named fields needs nothing else.

use std::sync::Arc;

use super::json::{self, tag_sample, tag_sample_fast};
use super::plan::Plan;
use super::protobuf::ProtoFields;
use super::ros2::Ros2Fields;
use super::stage::Stage;
use super::{TAG_BLOCK_SCHEMA, TAG_SAMPLE_SCHEMA};
use crate::error::{Error, Result};
use crate::source::TagFilter;

/// How a channel's messages become tags: one decoder per channel, chosen
/// by [`Decoder::for_channel`] when the channel is first seen.
#[derive(Debug, Clone)]
pub(super) enum Decoder {
    /// `forensics.TagSample` JSON: one sample per message, topic = tag.
    TagSample,
    /// `forensics.TagBlock` protobuf: a run of samples per message, topic = tag.
    TagBlock,
    /// Any other JSON: each numeric leaf a tag `<topic>.<path>`.
    JsonFields,
    /// Any other protobuf schema: each numeric field a tag `<topic>.<path>`.
    ProtobufFields(Arc<ProtoFields>),
    /// ROS 2 (CDR with a ros2msg schema): each numeric field a tag `<topic>.<path>`.
    Ros2Fields(Arc<Ros2Fields>),
    /// No decoder: counted and listed with the reason, never read.
    Unsupported(Arc<str>),
}

impl Decoder {
    /// The decoder of `ch`'s messages, from its message encoding and its
    /// schema's name and encoding (and, for protobuf and ROS 2, the schema
    /// itself, parsed once here).
    pub(super) fn for_channel(ch: &::mcap::Channel<'_>) -> Decoder {
        let no = |why: String| Decoder::Unsupported(why.into());
        let schema_encoding = ch.schema.as_ref().map_or("", |s| s.encoding.as_str());
        match (ch.message_encoding.as_str(), &ch.schema) {
            ("protobuf", Some(s)) if s.name == TAG_BLOCK_SCHEMA && s.encoding == "protobuf" => Decoder::TagBlock,
            ("protobuf", Some(s)) if s.encoding == "protobuf" => {
                ProtoFields::new(s).map_or_else(no, |d| Decoder::ProtobufFields(Arc::new(d)))
            }
            ("cdr", Some(s)) if s.encoding == "ros2msg" => Ros2Fields::new(s).map_or_else(no, |d| Decoder::Ros2Fields(Arc::new(d))),
            ("protobuf", _) => no(format!("a protobuf channel needs a protobuf schema (FileDescriptorSet), not '{schema_encoding}'")),
            ("cdr", _) => no(format!("a cdr channel needs a ros2msg schema (ros2idl and others are not read), not '{schema_encoding}'")),
            ("json", Some(s)) if s.name == TAG_SAMPLE_SCHEMA => Decoder::TagSample,
            ("json", Some(s)) if !(s.encoding.is_empty() || s.encoding == "jsonschema") => {
                no(format!("a json channel's schema must be a jsonschema, not '{}'", s.encoding))
            }
            ("json", _) => Decoder::JsonFields,
            (other, _) => no(format!("message encoding '{other}' is not read (json, protobuf and ROS 2 cdr are)")),
        }
    }

    /// One tag per channel, named by the topic.
    pub(super) fn is_tag_topic(&self) -> bool {
        matches!(self, Decoder::TagSample | Decoder::TagBlock)
    }

    /// Why the channel is not read (`None`: it is).
    pub(super) fn unsupported(&self) -> Option<&str> {
        match self {
            Decoder::Unsupported(why) => Some(why),
            _ => None,
        }
    }

    /// Whether messages of a channel on `topic` can contribute tags that
    /// `filter` selects (a field channel's fields are filtered one by one).
    pub(super) fn wants(&self, topic: &str, filter: &TagFilter) -> bool {
        match self {
            Decoder::TagSample | Decoder::TagBlock => filter.matches(topic),
            Decoder::JsonFields | Decoder::ProtobufFields(_) | Decoder::Ros2Fields(_) => true,
            Decoder::Unsupported(_) => false,
        }
    }

    /// The name in [`SourceInfo::layout`](crate::frame::SourceInfo::layout)
    /// and in each channel's `decoder`.
    pub(super) fn label(&self) -> &'static str {
        match self {
            Decoder::TagSample => "tag_sample",
            Decoder::TagBlock => "tag_block",
            Decoder::JsonFields => "json_fields",
            Decoder::ProtobufFields(_) => "protobuf_fields",
            Decoder::Ros2Fields(_) => "ros2_fields",
            Decoder::Unsupported(_) => "unsupported",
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
        let outside = match &cp.decoder {
            Decoder::TagBlock => plan.to_ns.is_some_and(|e| t >= e),
            _ => !plan.in_range(t),
        };
        if outside {
            self.skipped += 1;
            return Ok(());
        }
        match &cp.decoder {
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
            Decoder::ProtobufFields(d) => {
                let (time, fields) = d.decode(&ch.topic, data).map_err(bad)?;
                self.stamped_fields(plan, ch.id, time.unwrap_or(t), fields);
            }
            Decoder::Ros2Fields(d) => {
                let (time, fields) = d.decode(&ch.topic, data).map_err(bad)?;
                self.stamped_fields(plan, ch.id, time.unwrap_or(t), fields);
            }
            Decoder::Unsupported(_) => unreachable!("unsupported channels are never wanted"),
        }
        Ok(())
    }

    /// Fields whose time is the message's own stamp: the message was chosen
    /// by its log time, the stamp must be inside the range too.
    fn stamped_fields(&mut self, plan: &Plan<'_>, channel: u16, t: i64, fields: Vec<(String, f64)>) {
        if plan.in_range(t) {
            self.fields(plan, channel, t, fields);
        } else {
            self.skipped += 1;
        }
    }
}
