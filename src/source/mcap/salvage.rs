//! Damage and what it costs: [`Damage`] and [`Lost`] stretches, and the
//! linear scan of a file without a usable summary, which skips a damaged
//! chunk whole, keeps a torn last chunk's complete records and goes on.

use std::collections::BTreeSet;

use super::collect::Collector;
use super::records::{bounded_chunk, parse_record, record_limit};
use super::stage::Stage;
use crate::error::{Error, Result};

fn corrupt(messages_read: u64, detail: String) -> Error {
    Error::CorruptMcap { messages_read, detail }
}

/// Damage found while reading; an error unless salvaging.
#[derive(Default)]
pub(super) struct Damage {
    /// Damaged stretches of the data section (channel ids resolved later).
    pub(super) lost: Vec<Lost>,
    /// Damage outside the data (footer, summary): nothing lost by itself.
    pub(super) structural: Vec<String>,
    /// Messages read before the first damage in the data section.
    messages_before: Option<u64>,
}

pub(super) struct Lost {
    pub(super) from_ns: i64,
    pub(super) to_ns: Option<i64>,
    /// Channel ids that may have lost messages; `None` = every channel.
    pub(super) channels: Option<BTreeSet<u16>>,
    pub(super) channels_exact: bool,
    pub(super) messages: Option<u64>,
    pub(super) offset: u64,
    pub(super) cause: String,
}

impl Damage {
    pub(super) fn lose(&mut self, col: &Collector<'_>, lost: Lost) {
        self.messages_before.get_or_insert(col.messages);
        self.lost.push(lost);
    }

    /// The error to give without `--salvage`, if any.
    pub(super) fn error(&self, messages: u64) -> Option<Error> {
        let first = self.lost.first().map(|l| format!("{} at byte {}", l.cause, l.offset)).or_else(|| self.structural.first().cloned())?;
        Some(corrupt(self.messages_before.unwrap_or(messages), first))
    }
}

/// Scan the file record by record (no usable summary). Chunks that fail
/// are skipped whole and the scan goes on with the next record; a torn
/// record (the file cut inside it) ends the scan. Returns the chunk
/// compressions seen.
pub(super) fn read_linear(buf: &[u8], col: &mut Collector<'_>, dmg: &mut Damage) -> Result<BTreeSet<String>> {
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
