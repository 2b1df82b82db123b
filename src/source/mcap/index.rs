//! The indexed read: the summary checked (its CRC, which the mcap crate
//! does not), the chunks whose time span and message index touch the wanted
//! channels and range selected, each tag's samples reserved, and the chunks
//! decoded in parallel and appended in file order.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use super::collect::Collector;
use super::decode::Decoder;
use super::plan::Plan;
use super::records::{bounded_chunk, parse_record, record_limit};
use super::salvage::{Damage, Lost};
use super::stage::Stage;
use super::tagblock;
use crate::error::Result;
use crate::source::ReadOptions;

/// Check the summary section's CRC (footer field; 0 = not written).
pub(super) fn check_summary_crc(buf: &[u8], f: &::mcap::records::Footer) -> std::result::Result<(), String> {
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

pub(super) fn read_indexed(
    buf: &[u8],
    summary: &::mcap::Summary,
    opts: &ReadOptions,
    col: &mut Collector<'_>,
    dmg: &mut Damage,
) -> Result<()> {
    let wanted: BTreeSet<u16> = {
        let mut ids: Vec<(u16, Arc<::mcap::Channel<'static>>)> = summary.channels.iter().map(|(id, c)| (*id, c.clone())).collect();
        ids.sort_by_key(|(id, _)| *id);
        ids.into_iter().filter(|(_, c)| col.wants(c)).map(|(id, _)| id).collect()
    };
    // Every channel is listed by `info`; `messages` counts what was read,
    // and for a channel no decoder reads, the file's count (statistics).
    let mut all: Vec<&Arc<::mcap::Channel<'static>>> = summary.channels.values().collect();
    all.sort_by_key(|c| c.id);
    for c in all {
        let undecodable = matches!(col.decoder(c), Decoder::Unsupported(_));
        let info = col.info(c);
        if undecodable && let Some(n) = summary.stats.as_ref().and_then(|s| s.channel_message_counts.get(&c.id)) {
            info.messages = *n;
        }
    }
    // How far past a chunk's last log time its blocks may reach: the wanted
    // TagBlock channels' declared span (None: one of them does not say).
    let reach: Option<i64> = wanted
        .iter()
        .filter_map(|id| summary.channels.get(id))
        .filter(|c| matches!(col.decoder(c), Decoder::TagBlock))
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
        let n = match &cp.decoder {
            Decoder::TagSample => stats.and_then(|s| s.channel_message_counts.get(&cp.channel.id).copied()),
            Decoder::TagBlock => cp.channel.metadata.get(tagblock::SAMPLES_KEY).and_then(|v| v.parse::<u64>().ok()),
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
