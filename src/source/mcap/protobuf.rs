//! Any protobuf channel (message encoding `protobuf`, schema encoding
//! `protobuf`, schema data a FileDescriptorSet and schema name the message's
//! full name, as the MCAP spec asks): its numeric fields as named fields of
//! one time, through prost-reflect's dynamic messages.
//!
//! Flattening, the same as for JSON channels ([`super::json::flatten`]):
//! `<topic>.<field.path>`, repeated fields as `.<i>`, map entries as
//! `.<key>`, booleans as 0/1, enums as their number, strings and bytes
//! ignored. A field without presence (a proto3 scalar) that is absent on
//! the wire holds its default, so it is a sample of 0 like any other; a
//! field with presence (a sub-message, `optional`, a oneof member) that is
//! absent gives no sample. Non-finite floats are missing samples (NaN).
//!
//! Time: a top-level `google.protobuf.Timestamp timestamp` field (the
//! convention of the Foxglove schemas), when set, is the sample time and
//! not a tag; otherwise the message's log time.

use prost_reflect::{DescriptorPool, DynamicMessage, FieldDescriptor, Kind, MapKey, MessageDescriptor, ReflectMessage, Value};

/// Decoder of one protobuf channel.
#[derive(Debug)]
pub(super) struct ProtoFields {
    desc: MessageDescriptor,
    /// The top-level `timestamp` field used as the sample time.
    stamp: Option<FieldDescriptor>,
}

impl ProtoFields {
    /// The decoder for a channel with this schema, or why there is none.
    pub(super) fn new(schema: &::mcap::Schema<'_>) -> Result<ProtoFields, String> {
        let pool =
            DescriptorPool::decode(schema.data.as_ref()).map_err(|e| format!("schema data is not a valid FileDescriptorSet ({e})"))?;
        let desc =
            pool.get_message_by_name(&schema.name).ok_or_else(|| format!("its FileDescriptorSet defines no message '{}'", schema.name))?;
        let stamp = desc
            .get_field_by_name("timestamp")
            .filter(|f| !f.is_list() && matches!(f.kind(), Kind::Message(m) if m.full_name() == "google.protobuf.Timestamp"));
        Ok(ProtoFields { desc, stamp })
    }

    /// The sample time (`None`: the log time) and the numeric fields of one
    /// message.
    pub(super) fn decode(&self, topic: &str, data: &[u8]) -> Result<(Option<i64>, Vec<(String, f64)>), String> {
        let msg = DynamicMessage::decode(self.desc.clone(), data)
            .map_err(|e| format!("not a {} protobuf message: {e}", self.desc.full_name()))?;
        let mut time = None;
        if let Some(f) = &self.stamp
            && msg.has_field(f)
            && let Value::Message(ts) = &*msg.get_field(f)
        {
            let secs = ts.get_field_by_name("seconds").and_then(|v| v.as_i64()).unwrap_or(0);
            let nanos = ts.get_field_by_name("nanos").and_then(|v| v.as_i32()).unwrap_or(0);
            let ns = secs.checked_mul(1_000_000_000).and_then(|s| s.checked_add(i64::from(nanos)));
            time = Some(ns.ok_or_else(|| format!("timestamp {secs} s does not fit signed 64-bit ns"))?);
        }
        let mut out = Vec::new();
        let mut path = topic.to_string();
        walk(&msg, self.stamp.as_ref(), &mut path, &mut out);
        Ok((time, out))
    }
}

/// Every numeric field of `msg` under `path`, but `skip`.
fn walk(msg: &DynamicMessage, skip: Option<&FieldDescriptor>, path: &mut String, out: &mut Vec<(String, f64)>) {
    for f in msg.descriptor().fields() {
        if skip == Some(&f) || (f.supports_presence() && !msg.has_field(&f)) {
            continue;
        }
        let len = path.len();
        path.push('.');
        path.push_str(f.name());
        value(&msg.get_field(&f), path, out);
        path.truncate(len);
    }
}

fn value(v: &Value, path: &mut String, out: &mut Vec<(String, f64)>) {
    let x = match v {
        Value::Bool(b) => f64::from(u8::from(*b)),
        Value::I32(x) | Value::EnumNumber(x) => f64::from(*x),
        Value::I64(x) => *x as f64,
        Value::U32(x) => f64::from(*x),
        Value::U64(x) => *x as f64,
        Value::F32(x) => f64::from(*x),
        Value::F64(x) => *x,
        Value::String(_) | Value::Bytes(_) => return,
        Value::Message(m) => return walk(m, None, path, out),
        Value::List(items) => {
            for (i, item) in items.iter().enumerate() {
                let len = path.len();
                path.push('.');
                path.push_str(&i.to_string());
                value(item, path, out);
                path.truncate(len);
            }
            return;
        }
        Value::Map(entries) => {
            // Sorted by key, so the tags appear in the same order every message.
            let mut keys: Vec<&MapKey> = entries.keys().collect();
            keys.sort();
            for k in keys {
                let len = path.len();
                path.push('.');
                path.push_str(&map_key(k));
                value(&entries[k], path, out);
                path.truncate(len);
            }
            return;
        }
    };
    out.push((path.clone(), if x.is_finite() { x } else { f64::NAN }));
}

fn map_key(k: &MapKey) -> String {
    match k {
        MapKey::Bool(b) => b.to_string(),
        MapKey::I32(x) => x.to_string(),
        MapKey::I64(x) => x.to_string(),
        MapKey::U32(x) => x.to_string(),
        MapKey::U64(x) => x.to_string(),
        MapKey::String(s) => s.clone(),
    }
}
