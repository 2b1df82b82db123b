//! Files written by other tools (PyPI mcap, pyarrow) read by us, and ours
//! read by them.

use crate::common::*;
use forensics::source::Format;

const PY_WRITE_MCAP: &str = r#"
import sys, json
from mcap.writer import Writer
with open(sys.argv[1], "wb") as f:
    w = Writer(f)
    w.start(profile="", library="pytest")
    s = w.register_schema(name="forensics.TagSample", encoding="jsonschema", data=b"{}")
    pv = w.register_channel(topic="LC2.pv", message_encoding="json", schema_id=s)
    st = w.register_channel(topic="APP.on", message_encoding="json", schema_id=s)
    s2 = w.register_schema(name="plant.Loop", encoding="jsonschema", data=b"{}")
    lp = w.register_channel(topic="/plant/FC1", message_encoding="json", schema_id=s2)
    t0 = 1_700_000_000 * 10**9
    for k in range(600):
        t = t0 + k * 10**9
        q = "bad" if 100 <= k < 110 else "good"
        w.add_message(pv, log_time=t, publish_time=t, data=json.dumps({"value": 50 + (k % 7) * 0.5, "quality": q}).encode())
        w.add_message(st, log_time=t, publish_time=t, data=json.dumps({"value": 1 if 200 <= k < 500 else 0}).encode())
        if k % 2 == 0:
            w.add_message(lp, log_time=t, publish_time=t, data=json.dumps({"pv": k * 0.1, "op": {"out": 3}}).encode())
    w.finish()
"#;

#[test]
fn mcap_from_python_writer() {
    let d = tmp();
    let p = d.path().join("py.mcap");
    if python(&["mcap"], PY_WRITE_MCAP, &[p.to_str().unwrap()]).is_none() {
        return;
    }
    let out = bin().args(["info", "--json"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    assert_eq!(j["period_s"], 1.0);
    assert_eq!(j["start"], "2023-11-14T22:13:20Z");
    let tags: Vec<&str> = j["tags"].as_array().unwrap().iter().map(|t| t["tag"].as_str().unwrap()).collect();
    assert_eq!(tags, ["/plant/FC1.op.out", "/plant/FC1.pv", "APP.on", "LC2.pv"]);
    let lc2 = &j["tags"][3];
    assert_eq!((lc2["samples"].as_u64(), lc2["valid"].as_u64(), lc2["bad_quality"].as_u64()), (Some(600), Some(590), Some(10)));
    // Every other second on the JSON channel (k = 0, 2, …, 598) while the
    // grid runs to k = 599: 300 gaps of one point.
    assert_eq!(j["tags"][1]["gaps"], 300);

    let plant = d.path().join("py.plant.toml");
    std::fs::write(&plant, "[[mpc]]\nname = \"APP\"\nstatus = \"APP.on\"\ncontrol_interval_s = 1\nprediction_horizon = 5\n").unwrap();
    let out = bin().args(["segment", "--json"]).arg(&p).arg("--plant").arg(&plant).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    assert_eq!(j["mpc"][0]["service_factor_pct"], 50.0);
    assert_eq!(j["mpc"][0]["longest_on_s"], 300.0);
    let on: Vec<&serde_json::Value> = j["periods"].as_array().unwrap().iter().filter(|p| p["kind"] == "mpc_on").collect();
    assert_eq!(on.len(), 1);
    assert_eq!(on[0]["start"], "2023-11-14T22:16:40Z");
    assert!(j["periods"].as_array().unwrap().iter().any(|p| p["kind"] == "bad_data" && p["tag"] == "LC2.pv" && p["samples"] == 10));
}

const PY_READ_MCAP: &str = r#"
import sys, json
from mcap.reader import make_reader
counts, first = {}, {}
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    for schema, channel, message in r.iter_messages():
        assert schema.name == "forensics.TagSample" and channel.message_encoding == "json"
        body = json.loads(message.data)
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        first.setdefault(channel.topic, (message.log_time, body["value"], body["quality"]))
print(json.dumps({"counts": counts, "first": first}))
"#;

#[test]
fn our_mcap_reads_in_python() {
    let d = tmp();
    let log = small_log(250);
    let p = write(d.path(), "ours.mcap", &log, Format::Mcap);
    let Some(out) = python(&["mcap"], PY_READ_MCAP, &[p.to_str().unwrap()]) else { return };
    let j = json(&out);
    for s in &log.series {
        assert_eq!(j["counts"][&s.tag].as_u64(), Some(s.len() as u64), "{}", s.tag);
        assert_eq!(j["first"][&s.tag][0].as_i64(), Some(s.t_ns[0]));
        assert_eq!(j["first"][&s.tag][1].as_f64(), Some(s.value[0]));
    }
}

const PY_WRITE_PARQUET: &str = r#"
import sys
import pyarrow as pa, pyarrow.parquet as pq
n = 1440
t0 = 1_700_000_000_000
ts = pa.array([t0 + k * 60_000 for k in range(n)], type=pa.timestamp("ms", tz="UTC"))
wide = pa.table({"timestamp": ts,
                 "FC1.pv": pa.array([float(k % 10) if k != 5 else None for k in range(n)]),
                 "KHU.on": pa.array([int(k >= 720) for k in range(n)], type=pa.int8())})
pq.write_table(wide, sys.argv[1])
tags = pa.array(["A", "B"] * n).dictionary_encode()
tl = pa.array([t0 * 1000 + (k // 2) * 60_000_000 for k in range(2 * n)], type=pa.timestamp("us"))
vals = pa.array([float(k) for k in range(2 * n)], type=pa.float32())
qual = pa.array([192 if k % 100 else 0 for k in range(2 * n)], type=pa.int32())
pq.write_table(pa.table({"timestamp": tl, "tag": tags, "value": vals, "quality": qual}), sys.argv[2])
"#;

#[test]
fn parquet_from_pyarrow_wide_and_long() {
    let d = tmp();
    let (w, l) = (d.path().join("wide.parquet"), d.path().join("long.parquet"));
    if python(&["pyarrow"], PY_WRITE_PARQUET, &[w.to_str().unwrap(), l.to_str().unwrap()]).is_none() {
        return;
    }
    let j = json(&bin().args(["info", "--json"]).arg(&w).output().unwrap());
    assert_eq!((j["layout"].as_str(), j["period_s"].as_f64(), j["grid_points"].as_u64()), (Some("wide"), Some(60.0), Some(1440)));
    assert_eq!(j["start"], "2023-11-14T22:13:20Z");
    assert_eq!(j["tags"][0]["tag"], "FC1.pv");
    assert_eq!((j["tags"][0]["valid"].as_u64(), j["tags"][0]["gaps"].as_u64()), (Some(1439), Some(1)));
    let plant = d.path().join("p.toml");
    std::fs::write(&plant, "[[mpc]]\nname = \"KHU\"\nstatus = \"KHU.on\"\ncontrol_interval_s = 60\nprediction_horizon = 30\n").unwrap();
    let s = json(&bin().args(["segment", "--json"]).arg(&w).arg("--plant").arg(&plant).output().unwrap());
    assert_eq!(s["mpc"][0]["service_factor_pct"], 50.0);
    assert_eq!(s["mpc"][0]["longest_on_s"], 720.0 * 60.0);

    let j = json(&bin().args(["info", "--json"]).arg(&l).output().unwrap());
    assert_eq!(j["layout"], "long");
    assert_eq!(j["tags"].as_array().unwrap().len(), 2);
    assert_eq!(j["tags"][0]["samples"], 1440);
    // OPC code 0 (bad) on every 100th row: rows 0, 100, …, 2800, all tag A.
    assert_eq!(j["tags"][0]["bad_quality"], 29);
    assert_eq!(j["tags"][1]["bad_quality"], 0);
}
