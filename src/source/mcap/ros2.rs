//! ROS 2 channels (message encoding `cdr`, schema encoding `ros2msg`: the
//! `.msg` text of the type followed by each type it uses, after `====`
//! separator lines and `MSG: pkg/Type` headers, as rosbag2 and the MCAP
//! writers store it): their numeric fields as named fields of one time.
//! The schema is parsed and the CDR body decoded by rerun's `re_ros_msg`
//! and `re_cdr` (the 4-byte encapsulation header chooses the byte order).
//!
//! Flattening, the same as for JSON channels ([`super::json::flatten`]):
//! `<topic>.<field.path>`, array elements as `.<i>`, booleans as 0/1,
//! strings ignored; `uint8`/`byte`/`char` arrays are binary payloads (image
//! and point-cloud data) and are ignored too. Non-finite floats are missing
//! samples (NaN).
//!
//! Time: a top-level `header` holding a `stamp` of `sec` and `nanosec` (a
//! `std_msgs/Header`) is the sample time when non-zero, and its fields are
//! not tags; a zero stamp (never set) and messages without a header take
//! the log time.

use std::collections::{BTreeMap, HashMap};

use re_cdr::{BigEndian, CdrReader, LittleEndian};
use re_ros_msg::MessageSchema;
use re_ros_msg::deserialize::primitive_array::PrimitiveArray;
use re_ros_msg::deserialize::{TypeResolver, Value, decode_message};
use re_ros_msg::message_spec::{BuiltInType, ComplexType, MessageSpecification, Type};

/// Decoder of one ROS 2 channel.
#[derive(Debug)]
pub(super) struct Ros2Fields {
    schema: MessageSchema,
    /// `pkg/Type` (the `msg/` part dropped) → index in `schema.dependencies`.
    by_name: HashMap<String, usize>,
}

/// `pkg/msg/Type` and `pkg/Type` name the same type.
fn canonical(name: &str) -> String {
    match name.split_once('/') {
        Some((pkg, rest)) => format!("{pkg}/{}", rest.strip_prefix("msg/").unwrap_or(rest)),
        None => name.to_string(),
    }
}

impl TypeResolver for Ros2Fields {
    fn resolve(&self, scope: &MessageSpecification, ty: &ComplexType) -> Option<&MessageSpecification> {
        let name = match ty {
            ComplexType::Absolute { package, name } => canonical(&format!("{package}/{name}")),
            ComplexType::Relative { name } => match re_ros_msg::message_spec::message_package(&scope.name) {
                Some(pkg) => format!("{pkg}/{name}"),
                None => name.clone(),
            },
        };
        self.by_name.get(&name).map(|&i| &self.schema.dependencies[i])
    }
}

impl Ros2Fields {
    /// The decoder for a channel with this schema, or why there is none.
    pub(super) fn new(schema: &::mcap::Schema<'_>) -> Result<Ros2Fields, String> {
        let text = std::str::from_utf8(&schema.data).map_err(|e| format!("ros2msg schema is not UTF-8 ({e})"))?;
        let parsed = MessageSchema::parse(&schema.name, text).map_err(|e| format!("ros2msg schema does not parse ({e:#})"))?;
        let by_name = parsed.dependencies.iter().enumerate().map(|(i, d)| (canonical(&d.name), i)).collect();
        let me = Ros2Fields { schema: parsed, by_name };
        // Every type used must be defined, and `wstring` (UTF-16 on the wire,
        // which the decoder does not read) must not occur: refuse the channel
        // now rather than every message later.
        let mut stack = vec![&me.schema.spec];
        let mut seen = 0usize;
        while let Some(spec) = stack.pop() {
            seen += 1;
            if seen > 10_000 {
                return Err("ros2msg schema nests types without end".into());
            }
            for f in &spec.fields {
                let mut ty = &f.ty;
                while let Type::Array { ty: inner, .. } = ty {
                    ty = inner;
                }
                match ty {
                    Type::BuiltIn(BuiltInType::WString(_)) => {
                        return Err(format!("field '{}' of {} is a wstring, which is not decoded", f.name, spec.name));
                    }
                    Type::BuiltIn(_) | Type::Array { .. } => {}
                    Type::Complex(c) => {
                        let dep = me
                            .resolve(spec, c)
                            .ok_or_else(|| format!("type {c:?} of field '{}' of {} is not defined in the schema", f.name, spec.name))?;
                        stack.push(dep);
                    }
                }
            }
        }
        Ok(me)
    }

    /// The sample time (`None`: the log time) and the numeric fields of one
    /// message.
    pub(super) fn decode(&self, topic: &str, data: &[u8]) -> Result<(Option<i64>, Vec<(String, f64)>), String> {
        let (head, body) = data.split_at_checked(4).ok_or("shorter than the 4-byte CDR encapsulation header")?;
        // Representation identifier: 0x0000/0x0001 CDR big/little endian,
        // 0x0006..0x000b XCDR2 (plain, delimited, parameter list; even = big).
        let little = match [head[0], head[1]] {
            [0, 1] | [0, 7] | [0, 9] | [0, 0x0b] => true,
            [0, 0] | [0, 6] | [0, 8] | [0, 0x0a] => false,
            id => return Err(format!("encapsulation {:02x}{:02x} is not CDR", id[0], id[1])),
        };
        let spec = &self.schema.spec;
        let decoded = if little {
            decode_message(&mut CdrReader::<LittleEndian>::new(body), spec, self)
        } else {
            decode_message(&mut CdrReader::<BigEndian>::new(body), spec, self)
        }
        .map_err(|e| format!("not a {} CDR message: {e}", self.schema.spec.name))?;
        let Value::Message(mut fields) = decoded else { unreachable!("decode_message yields a message") };
        let time = stamp(&fields);
        if time.is_some() {
            // The stamp is the time, not a tag; the rest of the header stays.
            if let Some(Value::Message(h)) = fields.get_mut("header") {
                h.remove("stamp");
            }
        }
        let mut out = Vec::new();
        let mut path = topic.to_string();
        message(&fields, &mut path, &mut out);
        Ok((time.filter(|&t| t != 0), out))
    }
}

/// `header.stamp` in ns, when the message has one.
fn stamp(fields: &BTreeMap<String, Value>) -> Option<i64> {
    let Some(Value::Message(h)) = fields.get("header") else { return None };
    let Some(Value::Message(s)) = h.get("stamp") else { return None };
    match (s.get("sec"), s.get("nanosec")) {
        (Some(Value::I32(sec)), Some(Value::U32(ns))) => Some(i64::from(*sec) * 1_000_000_000 + i64::from(*ns)),
        _ => None,
    }
}

fn message(fields: &BTreeMap<String, Value>, path: &mut String, out: &mut Vec<(String, f64)>) {
    for (name, v) in fields {
        let len = path.len();
        path.push('.');
        path.push_str(name);
        value(v, path, out);
        path.truncate(len);
    }
}

fn push(path: &str, x: f64, out: &mut Vec<(String, f64)>) {
    out.push((path.to_string(), if x.is_finite() { x } else { f64::NAN }));
}

fn value(v: &Value, path: &mut String, out: &mut Vec<(String, f64)>) {
    let x = match v {
        Value::Bool(b) => f64::from(u8::from(*b)),
        Value::I8(x) => f64::from(*x),
        Value::U8(x) => f64::from(*x),
        Value::I16(x) => f64::from(*x),
        Value::U16(x) => f64::from(*x),
        Value::I32(x) => f64::from(*x),
        Value::U32(x) => f64::from(*x),
        Value::I64(x) => *x as f64,
        Value::U64(x) => *x as f64,
        Value::F32(x) => f64::from(*x),
        Value::F64(x) => *x,
        Value::String(_) => return,
        Value::Message(m) => return message(m, path, out),
        Value::Array(items) | Value::Sequence(items) => return elements(items.iter().map(Elem::Value), path, out),
        Value::PrimitiveArray(a) | Value::PrimitiveSeq(a) => return primitive(a, path, out),
    };
    push(path, x, out);
}

enum Elem<'a> {
    Value(&'a Value),
    Number(f64),
}

fn elements<'a>(items: impl Iterator<Item = Elem<'a>>, path: &mut String, out: &mut Vec<(String, f64)>) {
    for (i, item) in items.enumerate() {
        let len = path.len();
        path.push('.');
        path.push_str(&i.to_string());
        match item {
            Elem::Value(v) => value(v, path, out),
            Elem::Number(x) => push(path, x, out),
        }
        path.truncate(len);
    }
}

fn primitive(a: &PrimitiveArray, path: &mut String, out: &mut Vec<(String, f64)>) {
    fn nums<'a, T: Copy>(v: &'a [T], f: impl Fn(T) -> f64 + 'a) -> impl Iterator<Item = Elem<'static>> + 'a {
        v.iter().map(move |&x| Elem::Number(f(x)))
    }
    match a {
        // Binary payloads (image, point cloud, serialized blobs).
        PrimitiveArray::U8(_) | PrimitiveArray::String(_) => {}
        PrimitiveArray::Bool(v) => elements(nums(v, |b| f64::from(u8::from(b))), path, out),
        PrimitiveArray::I8(v) => elements(nums(v, f64::from), path, out),
        PrimitiveArray::I16(v) => elements(nums(v, f64::from), path, out),
        PrimitiveArray::U16(v) => elements(nums(v, f64::from), path, out),
        PrimitiveArray::I32(v) => elements(nums(v, f64::from), path, out),
        PrimitiveArray::U32(v) => elements(nums(v, f64::from), path, out),
        PrimitiveArray::I64(v) => elements(nums(v, |x| x as f64), path, out),
        PrimitiveArray::U64(v) => elements(nums(v, |x| x as f64), path, out),
        PrimitiveArray::F32(v) => elements(nums(v, f64::from), path, out),
        PrimitiveArray::F64(v) => elements(nums(v, |x| x), path, out),
    }
}
