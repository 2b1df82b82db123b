//! What decoding needs to know of each channel, fixed when the channel is
//! first seen and shared read-only by the threads that decode chunks.

use std::collections::HashMap;
use std::sync::Arc;

use super::decode::Decoder;
use crate::source::TagFilter;

/// How the messages of one channel are decoded, fixed when the channel is
/// first seen.
pub(super) struct ChanPlan {
    pub(super) channel: Arc<::mcap::Channel<'static>>,
    pub(super) decoder: Decoder,
    /// Decoded; otherwise counted (linear scans) or left unread (indexed).
    pub(super) wanted: bool,
    /// Slot of a selected TagSample/TagBlock topic.
    pub(super) slot: Option<u32>,
}

/// What decoding a chunk needs: shared read-only by the threads that
/// decode chunks in parallel.
pub(super) struct Plan<'f> {
    pub(super) filter: &'f TagFilter,
    pub(super) from_ns: Option<i64>,
    pub(super) to_ns: Option<i64>,
    /// `--sort`: times inside a TagBlock may go backwards (sorted later).
    pub(super) sort: bool,
    /// Channel id → index in `chans` (`u32::MAX`: not seen).
    pub(super) index: Vec<u32>,
    pub(super) chans: Vec<ChanPlan>,
    /// Slots of selected TagSample/TagBlock topics, by name, so that a JSON
    /// field of the same name lands in the same series.
    pub(super) topic_slots: HashMap<String, u32>,
    /// Linear scans count the messages of channels they do not decode; the
    /// indexed read leaves them out, as it always has.
    pub(super) count_unwanted: bool,
}

impl Plan<'_> {
    pub(super) fn index_of(&self, id: u16) -> Option<u32> {
        self.index.get(usize::from(id)).copied().filter(|&i| i != u32::MAX)
    }

    pub(super) fn in_range(&self, t: i64) -> bool {
        self.from_ns.is_none_or(|f| t >= f) && self.to_ns.is_none_or(|e| t < e)
    }
}
