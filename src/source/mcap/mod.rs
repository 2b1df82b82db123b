//! MCAP logs.
//!
//! Contract (`schemas/forensics.TagSample.json`): one channel per tag,
//! topic = tag, message encoding `json`, schema `forensics.TagSample`, body
//! `{"value": number|null, "quality": "good"|…}`, `log_time` = sample time.
//! Any other JSON channel contributes each numeric leaf as tag
//! `<topic>.<field.path>` (array elements as `<field>.<i>`; booleans as 0/1).
//!
//! Protobuf channels of any other schema (a FileDescriptorSet) and ROS 2
//! channels (`cdr` with a `ros2msg` schema) contribute their numeric fields
//! the same way, timed by their own stamp where they carry one
//! (`protobuf.rs`, `ros2.rs`). Every other channel is listed with the
//! reason it is not read.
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
//!
//! One concept per file:
//!
//! | file | holds |
//! | --- | --- |
//! | `mod.rs` | [`read`], [`read_bytes`]: the summary or the scan, then the log |
//! | `index.rs` | the indexed read: summary CRC, chunk selection, reservation, parallel decoding |
//! | `salvage.rs` | damage and lost stretches, the linear scan (torn chunks kept to their last record) |
//! | `records.rs` | records out of the mcap crate with a length limit (chunks) and checked attachments |
//! | `plan.rs` | what decoding knows of each channel, shared by the decoding threads |
//! | `decode.rs` | the decode seam: channel encoding and schema → `Decoder`, and the dispatch |
//! | `json.rs` | TagSample bodies and the numeric leaves of other JSON ([`flatten`]) |
//! | `protobuf.rs` | the numeric fields of any protobuf message, through prost-reflect |
//! | `ros2.rs` | the numeric fields of ROS 2 CDR messages, through re_ros_msg |
//! | [`tagblock`] | the TagBlock protobuf codec and descriptor |
//! | `stage.rs` | samples decoded per chunk, not yet appended |
//! | `collect.rs` | stages appended in file order, channel listing, the finished log |
//! | `write.rs` | [`write()`]: TagSample or TagBlock channels, interleaved in time |

mod collect;
mod decode;
mod index;
mod json;
mod plan;
mod protobuf;
mod records;
mod ros2;
mod salvage;
mod stage;
pub mod tagblock;
mod write;

use std::collections::BTreeSet;
use std::path::Path;

use collect::Collector;
use index::{check_summary_crc, read_indexed};
use salvage::{Damage, read_linear};

pub use json::flatten;
pub use write::{DEFAULT_BLOCK_SAMPLES, Encoding, WriteOptions, write};

use crate::error::Result;
use crate::frame::{RawLog, SourceInfo};
use crate::source::{ReadOptions, TagFilter};

/// Schema name of per-sample tag channels.
pub const TAG_SAMPLE_SCHEMA: &str = "forensics.TagSample";
/// JSON Schema of [`TAG_SAMPLE_SCHEMA`], written into every file we make.
pub const TAG_SAMPLE_JSONSCHEMA: &[u8] = include_bytes!("../../../schemas/forensics.TagSample.json");

/// Schema name of batched tag channels.
pub const TAG_BLOCK_SCHEMA: &str = tagblock::SCHEMA;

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
/// [`crate::Error::CorruptMcap`] unless [`ReadOptions::salvage`] is set; then every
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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::frame::Quality;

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
}
