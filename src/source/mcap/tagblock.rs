//! `forensics.TagBlock` (`schemas/forensics.TagBlock.proto`): a run of
//! samples of one tag in one protobuf message.
//!
//! The wire format is decoded by hand rather than through generated types:
//! one pass records where each field lies, so a block outside the requested
//! time range is dropped after reading its few header varints and its time
//! deltas, its values never touched; values go straight from the packed bytes
//! into the tag's series; and every error says at which byte of the body it
//! is. Both packed and unpacked repeated fields are accepted, unknown fields
//! skipped and, for singular fields, the last occurrence wins, as protobuf
//! requires of a parser.

use crate::frame::Quality;

/// Schema name of batched tag channels.
pub const SCHEMA: &str = "forensics.TagBlock";
/// The layout version this build writes and reads.
pub const VERSION: u32 = 1;
/// Channel metadata key: the largest last-minus-first sample time (ns) of
/// any block on the channel.
pub const SPAN_KEY: &str = "max_block_span_ns";
/// Channel metadata key: the channel's number of samples, so that a reader
/// can allocate each tag's series once (optional; written by us).
pub const SAMPLES_KEY: &str = "sample_count";
/// The `.proto` text, for reference (the schema record holds the
/// descriptor built by [`file_descriptor_set`]).
pub const PROTO: &str = include_str!("../../../schemas/forensics.TagBlock.proto");

// Field numbers of TagBlock.
const F_VERSION: u32 = 1;
const F_START: u32 = 2;
const F_COUNT: u32 = 3;
const F_PERIOD: u32 = 4;
const F_DELTAS: u32 = 5;
const F_VALUES: u32 = 6;
const F_RUNS: u32 = 7;
// Field numbers of QualityRun.
const R_START: u32 = 1;
const R_LENGTH: u32 = 2;
const R_QUALITY: u32 = 3;

// Wire types.
const VARINT: u8 = 0;
const I64: u8 = 1;
const LEN: u8 = 2;
const I32: u8 = 5;

/// A decoding failure: what, at which byte of the message body.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeError {
    /// Byte offset in the body.
    pub at: usize,
    /// What was wrong.
    pub what: String,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "forensics.TagBlock body, byte {}: {}", self.at, self.what)
    }
}

fn err<T>(at: usize, what: impl Into<String>) -> Result<T, DecodeError> {
    Err(DecodeError { at, what: what.into() })
}

/// One stretch of a repeated field: a packed payload or one unpacked element.
#[derive(Debug, Clone, Copy)]
enum Seg<'a> {
    Packed { at: usize, bytes: &'a [u8] },
    One(u64),
}

/// A block as found in the body, arrays not yet decoded.
#[derive(Debug)]
pub struct Block<'a> {
    /// Layout version (0 = absent).
    pub version: u32,
    /// Time of the first sample, ns.
    pub start_ns: i64,
    /// Declared number of samples.
    pub count: u32,
    /// Period, ns; 0 = irregular.
    pub period_ns: i64,
    deltas: Vec<Seg<'a>>,
    values: Vec<Seg<'a>>,
    /// Non-good quality runs: (start, length, quality), validated.
    runs: Vec<(u32, u32, Quality)>,
}

fn varint(buf: &[u8], pos: &mut usize) -> Result<u64, DecodeError> {
    let at = *pos;
    let mut x = 0u64;
    for shift in (0..70).step_by(7) {
        let Some(&b) = buf.get(*pos) else { return err(at, "truncated varint") };
        *pos += 1;
        if shift == 63 && b > 1 {
            return err(at, "varint longer than 64 bits");
        }
        x |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Ok(x);
        }
    }
    err(at, "varint longer than 10 bytes")
}

fn zigzag(x: u64) -> i64 {
    ((x >> 1) as i64) ^ -((x & 1) as i64)
}

/// The fields of a message body: (field number, wire type, start, payload).
struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Offset of `buf` in the whole body (for errors in nested messages).
    base: usize,
}

enum Val<'a> {
    Int(u64),
    Bytes(&'a [u8]),
}

impl<'a> Fields<'a> {
    fn next(&mut self) -> Option<Result<(u32, u8, usize, Val<'a>), DecodeError>> {
        if self.pos >= self.buf.len() {
            return None;
        }
        Some(self.field())
    }

    fn field(&mut self) -> Result<(u32, u8, usize, Val<'a>), DecodeError> {
        let at = self.base + self.pos;
        let mut local = self.pos;
        let key = varint(self.buf, &mut local).map_err(|e| DecodeError { at: self.base + e.at, ..e })?;
        let (number, wire) = (key >> 3, (key & 7) as u8);
        if number == 0 || number > u64::from(u32::MAX >> 3) {
            return err(at, format!("bad field number {number}"));
        }
        let number = number as u32;
        let val = match wire {
            VARINT => Val::Int(varint(self.buf, &mut local).map_err(|e| DecodeError { at: self.base + e.at, ..e })?),
            I64 | I32 => {
                let n = if wire == I64 { 8 } else { 4 };
                let Some(b) = self.buf.get(local..local + n) else {
                    return err(at, format!("field {number}: truncated ({n}-byte value, {} bytes left)", self.buf.len() - local));
                };
                local += n;
                let mut x = [0u8; 8];
                x[..n].copy_from_slice(b);
                Val::Int(u64::from_le_bytes(x))
            }
            LEN => {
                let len = varint(self.buf, &mut local).map_err(|e| DecodeError { at: self.base + e.at, ..e })?;
                let left = self.buf.len() - local;
                let len = usize::try_from(len).ok().filter(|&l| l <= left);
                let Some(len) = len else {
                    return err(at, format!("field {number}: length runs past the end of the body ({left} bytes left): truncated block"));
                };
                let b = &self.buf[local..local + len];
                local += len;
                Val::Bytes(b)
            }
            other => return err(at, format!("field {number}: unsupported wire type {other}")),
        };
        let payload_at = match &val {
            Val::Bytes(b) => self.base + local - b.len(),
            Val::Int(_) => at,
        };
        self.pos = local;
        Ok((number, wire, payload_at, val))
    }
}

fn expect_int(number: u32, wire: u8, want: u8, at: usize, v: Val<'_>) -> Result<u64, DecodeError> {
    match v {
        Val::Int(x) if wire == want => Ok(x),
        _ => err(at, format!("field {number}: wire type {wire}, expected {want}")),
    }
}

/// Find the fields of a block; checks wire types and the array lengths,
/// quality runs and version. Does not decode times or values.
pub fn parse(body: &[u8]) -> Result<Block<'_>, DecodeError> {
    let mut b = Block { version: 0, start_ns: 0, count: 0, period_ns: 0, deltas: Vec::new(), values: Vec::new(), runs: Vec::new() };
    let mut fields = Fields { buf: body, pos: 0, base: 0 };
    let mut n_deltas = 0usize;
    let mut n_values = 0usize;
    let mut runs_raw: Vec<(usize, &[u8])> = Vec::new();
    while let Some(f) = fields.next() {
        let (number, wire, at, v) = f?;
        match number {
            F_VERSION => b.version = expect_int(number, wire, VARINT, at, v)? as u32,
            F_START => b.start_ns = expect_int(number, wire, VARINT, at, v)? as i64,
            F_COUNT => {
                let c = expect_int(number, wire, VARINT, at, v)?;
                b.count = u32::try_from(c).or_else(|_| err(at, format!("count {c} does not fit 32 bits")))?;
            }
            F_PERIOD => b.period_ns = expect_int(number, wire, VARINT, at, v)? as i64,
            F_DELTAS => match v {
                Val::Bytes(bytes) => {
                    // Each varint ends with a byte below 0x80.
                    if bytes.last().is_some_and(|&x| x & 0x80 != 0) {
                        return err(at + bytes.len(), "time_deltas_ns: truncated varint at the end of the packed array");
                    }
                    n_deltas += bytes.iter().filter(|&&x| x & 0x80 == 0).count();
                    b.deltas.push(Seg::Packed { at, bytes });
                }
                Val::Int(x) if wire == VARINT => {
                    n_deltas += 1;
                    b.deltas.push(Seg::One(x));
                }
                Val::Int(_) => return err(at, format!("time_deltas_ns: wire type {wire}, expected varint")),
            },
            F_VALUES => match v {
                Val::Bytes(bytes) => {
                    if bytes.len() % 8 != 0 {
                        return err(at, format!("values: packed length {} is not a multiple of 8 bytes", bytes.len()));
                    }
                    n_values += bytes.len() / 8;
                    b.values.push(Seg::Packed { at, bytes });
                }
                Val::Int(x) if wire == I64 => {
                    n_values += 1;
                    b.values.push(Seg::One(x));
                }
                Val::Int(_) => return err(at, format!("values: wire type {wire}, expected 64-bit")),
            },
            F_RUNS => match v {
                Val::Bytes(bytes) => runs_raw.push((at, bytes)),
                Val::Int(_) => return err(at, format!("quality_runs: wire type {wire}, expected a message")),
            },
            _ => {}
        }
    }
    if b.version != VERSION {
        let what = if b.version == 0 {
            format!("no schema version (field 1); this build reads version {VERSION}")
        } else {
            format!("unknown schema version {}; this build reads version {VERSION}", b.version)
        };
        return err(0, what);
    }
    let count = b.count as usize;
    if count == 0 {
        return err(0, "empty block (count 0 or missing)");
    }
    if n_values != count {
        return err(0, format!("values has {n_values} entries, count says {count}"));
    }
    if b.period_ns < 0 {
        return err(0, format!("negative period_ns {}", b.period_ns));
    }
    let want_deltas = if b.period_ns > 0 { 0 } else { count.saturating_sub(1) };
    if n_deltas != want_deltas {
        let why = if b.period_ns > 0 { "none with period_ns > 0" } else { "count - 1 with period_ns = 0" };
        return err(0, format!("time_deltas_ns has {n_deltas} entries, expected {want_deltas} ({why})"));
    }
    let mut next_free = 0u64;
    for (at, bytes) in runs_raw {
        let (mut start, mut length, mut code) = (0u64, 0u64, 0u64);
        let mut rf = Fields { buf: bytes, pos: 0, base: at };
        while let Some(f) = rf.next() {
            let (number, wire, fat, v) = f?;
            match number {
                R_START => start = expect_int(number, wire, VARINT, fat, v)?,
                R_LENGTH => length = expect_int(number, wire, VARINT, fat, v)?,
                R_QUALITY => code = expect_int(number, wire, VARINT, fat, v)?,
                _ => {}
            }
        }
        let end = start.saturating_add(length);
        if length == 0 || end > count as u64 {
            return err(at, format!("quality run {start} + {length} outside the block's {count} samples"));
        }
        if start < next_free {
            return err(at, format!("quality run at sample {start} overlaps or precedes the previous run (ending at {next_free})"));
        }
        next_free = end;
        let q = match code {
            0 => Quality::Good,
            1 => Quality::Uncertain,
            _ => Quality::Bad,
        };
        if q != Quality::Good {
            b.runs.push((start as u32, length as u32, q));
        }
    }
    Ok(b)
}

impl Block<'_> {
    /// Sample times, checked: no overflow, and (unless `allow_unordered`)
    /// strictly increasing. Errors give the sample index in the block.
    pub fn times(&self, out: &mut Vec<i64>, allow_unordered: bool) -> Result<(), DecodeError> {
        out.clear();
        self.append_times(out, allow_unordered)
    }

    /// [`times`](Self::times) appended to `out` (which may hold earlier
    /// samples: the checks and sample indices concern this block only). On
    /// error `out` may hold part of the block.
    pub fn append_times(&self, out: &mut Vec<i64>, allow_unordered: bool) -> Result<(), DecodeError> {
        let count = self.count as usize;
        if count == 0 {
            return Ok(());
        }
        let base = out.len();
        out.reserve(count);
        out.push(self.start_ns);
        if self.period_ns > 0 {
            let last = (count as i64 - 1).checked_mul(self.period_ns).and_then(|d| d.checked_add(self.start_ns));
            if last.is_none() {
                return err(0, format!("{count} samples every {} ns from {} overflow 64-bit ns", self.period_ns, self.start_ns));
            }
            out.extend((1..count as i64).map(|i| self.start_ns + i * self.period_ns));
            return Ok(());
        }
        let mut t = self.start_ns;
        let mut step = |d: i64, at: usize, out: &mut Vec<i64>| -> Result<(), DecodeError> {
            let i = out.len() - base;
            if d <= 0 && !allow_unordered {
                let how = if d == 0 { "repeats" } else { "goes backwards" };
                return err(at, format!("time {how} inside the block at sample {i} (delta {d} ns); hint: pass --sort to reorder"));
            }
            t = t.checked_add(d).ok_or_else(|| DecodeError { at, what: format!("time of sample {i} overflows 64-bit ns") })?;
            out.push(t);
            Ok(())
        };
        for seg in &self.deltas {
            match *seg {
                Seg::One(x) => step(zigzag(x), 0, out)?,
                Seg::Packed { at, bytes } => {
                    let mut pos = 0;
                    while pos < bytes.len() {
                        let here = at + pos;
                        let x = varint(bytes, &mut pos).map_err(|e| DecodeError { at: at + e.at, ..e })?;
                        step(zigzag(x), here, out)?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Values in order; non-finite values (NaN, ±inf) are NaN (missing).
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.values
            .iter()
            .flat_map(|seg| {
                let (one, packed) = match *seg {
                    Seg::One(x) => (Some(x), &[][..]),
                    Seg::Packed { bytes, .. } => (None, bytes),
                };
                one.into_iter().chain(packed.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8]))))
            })
            .map(|bits| {
                let v = f64::from_bits(bits);
                if v.is_finite() { v } else { f64::NAN }
            })
    }

    /// [`values`](Self::values) appended to `out`; the usual single packed
    /// array is converted in one tight loop.
    pub fn append_values(&self, out: &mut Vec<f64>) {
        let finite = |bits: u64| {
            let v = f64::from_bits(bits);
            if v.is_finite() { v } else { f64::NAN }
        };
        if let [Seg::Packed { bytes, .. }] = self.values.as_slice() {
            out.extend(bytes.chunks_exact(8).map(|c| finite(u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))));
        } else {
            out.extend(self.values());
        }
    }

    /// Non-good quality runs: (first sample, length, quality).
    pub fn runs(&self) -> &[(u32, u32, Quality)] {
        &self.runs
    }
}

fn put_varint(out: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        out.push((x as u8) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

fn put_key(out: &mut Vec<u8>, number: u32, wire: u8) {
    put_varint(out, (u64::from(number) << 3) | u64::from(wire));
}

fn put_len(out: &mut Vec<u8>, number: u32, payload: &[u8]) {
    put_key(out, number, LEN);
    put_varint(out, payload.len() as u64);
    out.extend_from_slice(payload);
}

/// Encode a block (canonical proto3: fields in number order, zero scalars
/// and empty arrays left out). `period_ns` > 0: regular, the caller
/// guarantees `t[i] = t[0] + i * period_ns`; 0: deltas are written.
/// Non-finite values are written as NaN.
///
/// # Panics
/// When the slices differ in length or are longer than `u32::MAX` (caller
/// bugs).
#[track_caller]
pub fn encode(out: &mut Vec<u8>, t: &[i64], v: &[f64], q: &[Quality], period_ns: i64, scratch: &mut Vec<u8>) {
    assert!(t.len() == v.len() && t.len() == q.len(), "times, values and qualities differ in length");
    let count = u32::try_from(t.len()).expect("a block holds at most u32::MAX samples");
    out.clear();
    put_key(out, F_VERSION, VARINT);
    put_varint(out, u64::from(VERSION));
    if let Some(&t0) = t.first().filter(|&&t0| t0 != 0) {
        put_key(out, F_START, VARINT);
        put_varint(out, t0 as u64);
    }
    if count > 0 {
        put_key(out, F_COUNT, VARINT);
        put_varint(out, u64::from(count));
    }
    if period_ns > 0 {
        put_key(out, F_PERIOD, VARINT);
        put_varint(out, period_ns as u64);
    } else if t.len() > 1 {
        scratch.clear();
        for w in t.windows(2) {
            let d = w[1].wrapping_sub(w[0]);
            put_varint(scratch, ((d << 1) ^ (d >> 63)) as u64);
        }
        put_len(out, F_DELTAS, scratch);
    }
    if !v.is_empty() {
        put_key(out, F_VALUES, LEN);
        put_varint(out, v.len() as u64 * 8);
        for &x in v {
            let x = if x.is_finite() { x } else { f64::NAN };
            out.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
    let mut i = 0;
    while i < q.len() {
        if q[i] == Quality::Good {
            i += 1;
            continue;
        }
        let j = i + q[i..].iter().take_while(|&&x| x == q[i]).count();
        scratch.clear();
        if i > 0 {
            put_key(scratch, R_START, VARINT);
            put_varint(scratch, i as u64);
        }
        put_key(scratch, R_LENGTH, VARINT);
        put_varint(scratch, (j - i) as u64);
        put_key(scratch, R_QUALITY, VARINT);
        put_varint(scratch, if q[i] == Quality::Uncertain { 1 } else { 2 });
        put_len(out, F_RUNS, scratch);
        i = j;
    }
}

/// The serialized `google.protobuf.FileDescriptorSet` of
/// `schemas/forensics.TagBlock.proto`, the MCAP schema record's data.
pub fn file_descriptor_set() -> Vec<u8> {
    use prost::Message as _;
    use prost_types::field_descriptor_proto::{Label, Type};
    use prost_types::{
        DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet,
    };
    let field = |name: &str, json: &str, number: i32, label: Label, ty: Type, type_name: Option<&str>| FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(label as i32),
        r#type: Some(ty as i32),
        type_name: type_name.map(Into::into),
        json_name: Some(json.into()),
        ..Default::default()
    };
    let (o, r) = (Label::Optional, Label::Repeated);
    let quality = EnumDescriptorProto {
        name: Some("Quality".into()),
        value: ["QUALITY_GOOD", "QUALITY_UNCERTAIN", "QUALITY_BAD"]
            .iter()
            .enumerate()
            .map(|(i, n)| EnumValueDescriptorProto { name: Some((*n).into()), number: Some(i as i32), ..Default::default() })
            .collect(),
        ..Default::default()
    };
    let run = DescriptorProto {
        name: Some("QualityRun".into()),
        field: vec![
            field("start", "start", 1, o, Type::Uint32, None),
            field("length", "length", 2, o, Type::Uint32, None),
            field("quality", "quality", 3, o, Type::Enum, Some(".forensics.Quality")),
        ],
        ..Default::default()
    };
    let block = DescriptorProto {
        name: Some("TagBlock".into()),
        field: vec![
            field("version", "version", 1, o, Type::Uint32, None),
            field("start_time_ns", "startTimeNs", 2, o, Type::Int64, None),
            field("count", "count", 3, o, Type::Uint32, None),
            field("period_ns", "periodNs", 4, o, Type::Int64, None),
            field("time_deltas_ns", "timeDeltasNs", 5, r, Type::Sint64, None),
            field("values", "values", 6, r, Type::Double, None),
            field("quality_runs", "qualityRuns", 7, r, Type::Message, Some(".forensics.QualityRun")),
        ],
        ..Default::default()
    };
    let file = FileDescriptorProto {
        name: Some("forensics.TagBlock.proto".into()),
        package: Some("forensics".into()),
        message_type: vec![run, block],
        enum_type: vec![quality],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(t: &[i64], v: &[f64], q: &[Quality], period: i64) -> Vec<u8> {
        let mut out = Vec::new();
        encode(&mut out, t, v, q, period, &mut Vec::new());
        out
    }

    #[test]
    fn regular_and_irregular_round_trip() {
        let q = [Quality::Good, Quality::Bad, Quality::Bad, Quality::Uncertain, Quality::Good];
        let v = [1.5, f64::NAN, -0.0, 1e-300, f64::INFINITY];
        for (t, period) in [([10, 20, 30, 40, 50], 10), ([10, 11, 30, 31, 1_000_000_000_000], 0)] {
            let body = block(&t, &v, &q, period);
            let b = parse(&body).unwrap();
            let mut times = Vec::new();
            b.times(&mut times, false).unwrap();
            assert_eq!(times, t);
            let back: Vec<f64> = b.values().collect();
            assert_eq!(back[0], 1.5);
            assert!(back[1].is_nan() && back[4].is_nan());
            assert_eq!(back[2].to_bits(), (-0.0f64).to_bits());
            assert_eq!(b.runs(), [(1, 2, Quality::Bad), (3, 1, Quality::Uncertain)]);
        }
    }

    #[test]
    fn bad_blocks_are_errors_with_positions() {
        let t = [10, 20, 30];
        let v = [1.0, 2.0, 3.0];
        let q = [Quality::Good; 3];
        let good = block(&t, &v, &q, 10);
        // Truncated anywhere: an error (or, cut between fields, a length mismatch).
        for n in 0..good.len() {
            assert!(parse(&good[..n]).is_err(), "cut at {n}");
        }
        // Wrong version.
        let mut b = good.clone();
        b[1] = 2;
        assert!(parse(&b).unwrap_err().what.contains("unknown schema version 2"));
        // Backwards time inside an irregular block.
        let body = block(&[10, 30, 20], &v, &q, 0);
        let e = parse(&body).unwrap().times(&mut Vec::new(), false).unwrap_err();
        assert!(e.what.contains("backwards inside the block at sample 2"), "{e}");
        parse(&body).unwrap().times(&mut Vec::new(), true).unwrap();
        // Values array shorter than count.
        let mut short = Vec::new();
        put_key(&mut short, F_VERSION, VARINT);
        put_varint(&mut short, 1);
        put_key(&mut short, F_COUNT, VARINT);
        put_varint(&mut short, 3);
        put_key(&mut short, F_PERIOD, VARINT);
        put_varint(&mut short, 5);
        put_len(&mut short, F_VALUES, &[0u8; 16]);
        assert!(parse(&short).unwrap_err().what.contains("values has 2 entries, count says 3"));
    }

    #[test]
    fn unpacked_fields_and_unknown_fields_are_accepted() {
        let mut b = Vec::new();
        put_key(&mut b, 99, VARINT);
        put_varint(&mut b, 7);
        put_key(&mut b, F_VERSION, VARINT);
        put_varint(&mut b, 1);
        put_key(&mut b, F_COUNT, VARINT);
        put_varint(&mut b, 2);
        put_key(&mut b, F_START, VARINT);
        put_varint(&mut b, 100);
        put_key(&mut b, F_DELTAS, VARINT);
        put_varint(&mut b, 6); // zigzag 3
        for x in [1.0f64, 2.0] {
            put_key(&mut b, F_VALUES, I64);
            b.extend_from_slice(&x.to_bits().to_le_bytes());
        }
        let blk = parse(&b).unwrap();
        let mut t = Vec::new();
        blk.times(&mut t, false).unwrap();
        assert_eq!(t, [100, 103]);
        assert_eq!(blk.values().collect::<Vec<_>>(), [1.0, 2.0]);
    }

    /// The descriptor written into files matches `schemas/forensics.TagBlock.proto`,
    /// and prost-reflect decodes our bytes through it to the same numbers.
    #[test]
    fn descriptor_matches_the_proto_file_and_the_codec() {
        use prost_reflect::{DescriptorPool, DynamicMessage, Value};
        let pool = DescriptorPool::decode(file_descriptor_set().as_slice()).unwrap();
        // Fields declared in the .proto: `[repeated] type name = N;` inside a message.
        let mut declared = Vec::new();
        let mut message = None;
        for line in PROTO.lines().map(str::trim) {
            if let Some(rest) = line.strip_prefix("message ") {
                message = rest.split_whitespace().next().map(str::to_string);
            } else if line == "}" {
                message = None;
            } else if let (Some(m), false) = (&message, line.starts_with("//")) {
                let words: Vec<&str> = line.trim_end_matches(';').split_whitespace().collect();
                if let [.., ty, name, "=", n] = words.as_slice() {
                    declared.push(format!("{m}.{} {ty} {name} {n}", words[0] == "repeated"));
                }
            }
        }
        let mut described = Vec::new();
        for m in pool.all_messages() {
            for f in m.fields() {
                let ty = match f.kind() {
                    prost_reflect::Kind::Message(d) => d.name().to_string(),
                    prost_reflect::Kind::Enum(e) => e.name().to_string(),
                    k => format!("{k:?}").to_lowercase(),
                };
                described.push(format!("{}.{} {ty} {} {}", m.name(), f.is_list(), f.name(), f.number()));
            }
        }
        declared.sort();
        described.sort();
        assert_eq!(declared, described);

        let desc = pool.get_message_by_name(SCHEMA).unwrap();
        let body = block(&[5, 7, 12], &[1.0, 2.5, f64::NAN], &[Quality::Good, Quality::Uncertain, Quality::Uncertain], 0);
        let m = DynamicMessage::decode(desc, body.as_slice()).unwrap();
        assert_eq!(m.get_field_by_name("version").unwrap().as_u32(), Some(1));
        assert_eq!(m.get_field_by_name("start_time_ns").unwrap().as_i64(), Some(5));
        assert_eq!(m.get_field_by_name("count").unwrap().as_u32(), Some(3));
        let deltas: Vec<i64> =
            m.get_field_by_name("time_deltas_ns").unwrap().as_list().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
        assert_eq!(deltas, [2, 5]);
        let runs = m.get_field_by_name("quality_runs").unwrap();
        let runs = runs.as_list().unwrap();
        assert_eq!(runs.len(), 1);
        let run = runs[0].as_message().unwrap();
        assert_eq!(run.get_field_by_name("start").unwrap().as_u32(), Some(1));
        assert_eq!(run.get_field_by_name("length").unwrap().as_u32(), Some(2));
        assert_eq!(*run.get_field_by_name("quality").unwrap(), Value::EnumNumber(1));
    }
}
