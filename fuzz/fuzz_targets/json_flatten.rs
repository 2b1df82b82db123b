//! The JSON-channel field flattener on arbitrary JSON. serde_json bounds
//! the nesting depth at 128 (its default recursion limit), so `flatten`'s
//! recursion is bounded too.
#![no_main]
use forensics::source::mcap::flatten;
use libfuzzer_sys::fuzz_target;

fn nodes(v: &serde_json::Value) -> usize {
    match v {
        serde_json::Value::Object(m) => 1 + m.values().map(nodes).sum::<usize>(),
        serde_json::Value::Array(a) => 1 + a.iter().map(nodes).sum::<usize>(),
        _ => 1,
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) else { return };
    let mut out = Vec::new();
    flatten("t", &v, &mut out);
    // At most one sample per leaf; each a finite number, or NaN for null.
    assert!(out.len() <= nodes(&v));
    for (tag, x) in &out {
        assert!(tag == "t" || tag.starts_with("t."), "{tag}");
        assert!(x.is_finite() || x.is_nan(), "{tag}: {x}");
    }
});
