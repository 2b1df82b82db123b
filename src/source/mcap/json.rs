//! JSON decoders: `forensics.TagSample` bodies (a fast path for the body
//! our writer emits, serde for any other form) and the numeric leaves of any
//! other JSON channel.

use crate::error::{Error, Result};
use crate::frame::Quality;

/// The body of a `forensics.TagSample` message; fields kept raw so the
/// common case decodes without building a map.
#[derive(serde::Deserialize)]
struct TagSampleBody<'a> {
    // Required and not an Option: serde would read `null` as None.
    #[serde(borrow)]
    pub(super) value: &'a serde_json::value::RawValue,
    #[serde(borrow, default)]
    pub(super) quality: Option<&'a serde_json::value::RawValue>,
}

/// A raw JSON value as a sample value: a number (parsed exactly), null
/// (missing) or a boolean (0/1).
fn raw_number(s: &str) -> Option<f64> {
    match s {
        "null" => Some(f64::NAN),
        "true" => Some(1.0),
        "false" => Some(0.0),
        _ if s.starts_with(|c: char| c == '-' || c.is_ascii_digit()) => s.parse::<f64>().ok().filter(|v| v.is_finite()),
        _ => None,
    }
}

/// Decode a `forensics.TagSample` body (any valid JSON object form).
pub(super) fn tag_sample(data: &[u8], bad: &impl Fn(String) -> Error) -> Result<(f64, Quality)> {
    // Typed decode: no map of the whole body.
    let body: TagSampleBody<'_> = serde_json::from_slice(data).map_err(|e| {
        if e.to_string().starts_with("missing field `value`") {
            bad("no \"value\" field (forensics.TagSample needs one)".into())
        } else {
            bad(format!("not a forensics.TagSample JSON object: {e}"))
        }
    })?;
    let raw = body.value.get();
    let value = raw_number(raw).ok_or_else(|| bad(format!("value {raw} is not numeric")))?;
    let quality = match body.quality.map(|q| q.get()) {
        None | Some("null") => Quality::Good,
        Some(q) if q.starts_with('"') => {
            let label: std::borrow::Cow<'_, str> = serde_json::from_str(q).map_err(|e| bad(format!("quality {q}: {e}")))?;
            Quality::from_label(&label)
        }
        Some(q) => match q.parse::<i64>() {
            Ok(code) => Quality::from_opc(code),
            Err(_) => return Err(bad(format!("quality {q} is neither a label nor an OPC code"))),
        },
    };
    Ok((value, quality))
}

/// The body our writer emits, `{"value":<number|null|bool>}` optionally
/// followed by `,"quality":<"label" without escapes|integer|null>`, decoded
/// without a JSON parser (a third of the per-sample read time went to
/// serde). Anything else, including every error, is `None` and goes to
/// [`tag_sample`], so both give the same result on any input.
pub(super) fn tag_sample_fast(data: &[u8]) -> Option<(f64, Quality)> {
    let rest = data.strip_prefix(b"{\"value\":")?;
    let end = rest.iter().position(|&b| b == b',' || b == b'}')?;
    let (num, rest) = rest.split_at(end);
    let value = match num {
        b"null" => f64::NAN,
        b"true" => 1.0,
        b"false" => 0.0,
        _ if json_number_syntax(num, true) => std::str::from_utf8(num).ok()?.parse::<f64>().ok().filter(|v| v.is_finite())?,
        _ => return None,
    };
    if rest == b"}" {
        return Some((value, Quality::Good));
    }
    let q = rest.strip_prefix(b",\"quality\":")?.strip_suffix(b"}")?;
    let quality = match q {
        b"null" => Quality::Good,
        [b'"', label @ .., b'"'] if !label.iter().any(|&b| b == b'"' || b == b'\\' || b < 0x20) => match label {
            b"good" => Quality::Good,
            _ => Quality::from_label(std::str::from_utf8(label).ok()?),
        },
        _ if json_number_syntax(q, false) => Quality::from_opc(std::str::from_utf8(q).ok()?.parse::<i64>().ok()?),
        _ => return None,
    };
    Some((value, quality))
}

/// Whether `s` is a JSON number (`-?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?`);
/// without `real`, an integer only.
fn json_number_syntax(s: &[u8], real: bool) -> bool {
    let digits = |s: &[u8]| s.iter().take_while(|b| b.is_ascii_digit()).count();
    let s = s.strip_prefix(b"-").unwrap_or(s);
    let n = digits(s);
    if n == 0 || (n > 1 && s[0] == b'0') {
        return false;
    }
    let mut s = &s[n..];
    if !real {
        return s.is_empty();
    }
    if let Some(f) = s.strip_prefix(b".") {
        let n = digits(f);
        if n == 0 {
            return false;
        }
        s = &f[n..];
    }
    if let Some(e) = s.strip_prefix(b"e").or_else(|| s.strip_prefix(b"E")) {
        let e = e.strip_prefix(b"+").or_else(|| e.strip_prefix(b"-")).unwrap_or(e);
        let n = digits(e);
        return n > 0 && n == e.len();
    }
    s.is_empty()
}

/// A JSON value as a sample value: numbers, null (missing) and booleans (0/1).
fn json_number(v: &serde_json::Value) -> Option<f64> {
    match v {
        serde_json::Value::Null => Some(f64::NAN),
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// The numeric leaves of a JSON message body on `topic`, named
/// `<topic>.<path>` ([`flatten`]); the error says why the body is not JSON.
pub(super) fn leaves(topic: &str, data: &[u8]) -> std::result::Result<Vec<(String, f64)>, String> {
    let body: serde_json::Value = serde_json::from_slice(data).map_err(|e| format!("not valid JSON: {e}"))?;
    let mut out = Vec::new();
    flatten(topic, &body, &mut out);
    Ok(out)
}

/// Numeric leaves of a JSON document as `(prefix.path, value)`; strings and
/// other non-numeric leaves are ignored.
pub fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, f64)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(&format!("{prefix}.{k}"), x, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}.{i}"), x, out);
            }
        }
        other => {
            if let Some(x) = json_number(other) {
                out.push((prefix.to_string(), x));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flatten_names_leaves_by_path() {
        let v: serde_json::Value = serde_json::from_str(r#"{"pv":1.5,"op":{"a":2,"b":[3,true]},"name":"x","n":null}"#).unwrap();
        let mut out = Vec::new();
        flatten("/plant/LC2", &v, &mut out);
        let names: Vec<&str> = out.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["/plant/LC2.n", "/plant/LC2.op.a", "/plant/LC2.op.b.0", "/plant/LC2.op.b.1", "/plant/LC2.pv"]);
        assert!(out[0].1.is_nan());
        assert_eq!(out[3].1, 1.0);
    }

    /// The fast TagSample decoder agrees with serde wherever it answers, and
    /// declines whatever it does not handle exactly.
    #[test]
    fn fast_tag_sample_agrees_with_serde() {
        let bad = |d: String| Error::BadMessage { topic: "x".into(), log_time_ns: 0, detail: d };
        let cases = [
            r#"{"value":1.5,"quality":"good"}"#,
            r#"{"value":-0.0}"#,
            r#"{"value":1e-300,"quality":"Bad"}"#,
            r#"{"value":null,"quality":"uncertain"}"#,
            r#"{"value":true,"quality":192}"#,
            r#"{"value":false,"quality":-3}"#,
            r#"{"value":12,"quality":null}"#,
            r#"{"value":1E+2}"#,
            r#"{"value":01}"#,
            r#"{"value":1.}"#,
            r#"{"value":.5}"#,
            r#"{"value":1e999}"#,
            r#"{"value":"1"}"#,
            r#"{"value":1,"quality":1.0}"#,
            r#"{"value":1,"quality":"go"od"}"#,
            r#"{"value":1}}"#,
            r#"{"value":1,"quality":"good"} "#,
            r#"{"value":+1}"#,
            r#"{"value":-}"#,
            r#"{"value":1,"quality":99999999999999999999}"#,
            r#"{"value":1,"quality":"ok"}"#,
            r#"{"value":2.5e3,"quality":"g"}"#,
        ];
        let mut fast = 0;
        for c in cases {
            let slow = tag_sample(c.as_bytes(), &bad);
            match tag_sample_fast(c.as_bytes()) {
                Some((v, q)) => {
                    fast += 1;
                    let (sv, sq) = slow.unwrap_or_else(|e| panic!("{c}: fast path accepted what serde refuses: {e}"));
                    assert!(v.to_bits() == sv.to_bits() || (v.is_nan() && sv.is_nan()), "{c}");
                    assert_eq!(q, sq, "{c}");
                }
                None => assert!(!matches!(c, r#"{"value":1.5,"quality":"good"}"# | r#"{"value":null,"quality":"uncertain"}"#), "{c}"),
            }
        }
        assert_eq!(fast, 10);
    }
}
