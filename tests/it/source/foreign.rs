//! MCAP files of other tools' making: ROS 2 channels written by PyPI
//! `mcap-ros2-support` (CDR bodies, ros2msg schemas with nested types after
//! `====` lines) and protobuf channels written by PyPI
//! `mcap-protobuf-support` (FileDescriptorSet schemas, a message type built
//! at run time), read field by field to the values written; `info` lists
//! every channel, with the reason for those it cannot read.

use std::path::Path;

use crate::common::*;
use forensics::frame::{Quality, RawLog};
use forensics::source::{self, ReadOptions};

const T0: i64 = 1_700_000_000_000_000_000;

const PY_WRITE_ROS2: &str = r#"
import sys
from mcap_ros2.writer import Writer
HEADER = """================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
LOOP = """std_msgs/Header header
float64 pv
float32[3] gains
uint8[] blob
bool auto
geometry_msgs/Vector3[] points
int32 mode
string name
""" + HEADER + """================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
T0 = 1_700_000_000 * 10**9
with open(sys.argv[1], "wb") as f:
    w = Writer(f, chunk_size=4096)
    loop = w.register_msgdef("plant_msgs/msg/Loop", LOOP)
    flt = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
    for k in range(200):
        log = T0 + k * 10**9
        stamp = log - 5_000_000  # acquired 5 ms before it was logged
        w.write_message("/fic101", loop, {
            "header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}, "frame_id": "unit1"},
            "pv": 50.0 + k * 0.25, "gains": [1.5, 0.25, -k], "blob": bytes([k % 256] * 16),
            "auto": k % 2 == 0, "points": [{"x": k, "y": -k, "z": 0.5}] * (1 + k % 2),
            "mode": 3 - k % 3, "name": "FIC101",
        }, log_time=log, publish_time=log, sequence=k)
        w.write_message("/tank/level", flt, {"data": 0.5 * k}, log_time=log + 500_000_000, publish_time=log)
    # A channel in a ROS 2 form we do not read: listed, never decoded.
    s = w._writer.register_schema("plant_msgs/msg/Idl", "ros2idl", b"module plant_msgs { };")
    c = w._writer.register_channel("/idl", "cdr", s)
    for k in range(3):
        w._writer.add_message(c, log_time=T0 + k, publish_time=T0 + k, data=b"\x00\x01\x00\x00")
    w.finish()
"#;

const PY_WRITE_PROTOBUF: &str = r#"
import sys
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from mcap_protobuf.writer import Writer
F = descriptor_pb2.FieldDescriptorProto
fdp = descriptor_pb2.FileDescriptorProto(name="plant/loop.proto", package="plant", syntax="proto3",
                                         dependency=["google/protobuf/timestamp.proto"])
e = fdp.enum_type.add(name="Mode")
for n, v in [("MANUAL", 0), ("AUTO", 1), ("CASCADE", 2)]:
    e.value.add(name=n, number=v)
t = fdp.message_type.add(name="Tuning")
t.field.add(name="kp", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
t.field.add(name="ti", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
m = fdp.message_type.add(name="Loop")
m.field.add(name="timestamp", number=1, type=F.TYPE_MESSAGE, type_name=".google.protobuf.Timestamp", label=F.LABEL_OPTIONAL)
m.field.add(name="pv", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
m.field.add(name="op", number=3, type=F.TYPE_FLOAT, label=F.LABEL_OPTIONAL)
m.field.add(name="auto", number=4, type=F.TYPE_BOOL, label=F.LABEL_OPTIONAL)
m.field.add(name="mode", number=5, type=F.TYPE_ENUM, type_name=".plant.Mode", label=F.LABEL_OPTIONAL)
m.field.add(name="history", number=6, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED)
m.field.add(name="tuning", number=7, type=F.TYPE_MESSAGE, type_name=".plant.Tuning", label=F.LABEL_OPTIONAL)
m.field.add(name="name", number=8, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
m.field.add(name="count", number=9, type=F.TYPE_UINT64, label=F.LABEL_OPTIONAL)
n = fdp.message_type.add(name="Level")
n.field.add(name="height_m", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
pool = descriptor_pool.Default()
pool.Add(fdp)
Loop = message_factory.GetMessageClass(pool.FindMessageTypeByName("plant.Loop"))
Level = message_factory.GetMessageClass(pool.FindMessageTypeByName("plant.Level"))
T0 = 1_700_000_000 * 10**9
with open(sys.argv[1], "wb") as f, Writer(f, chunk_size=4096) as w:
    for k in range(200):
        log = T0 + k * 10**9
        msg = Loop(pv=50.0 + k * 0.25, op=k % 4, auto=k % 2 == 1, mode=k % 3, history=[k, 2 * k],
                   name="FIC101", count=10**12 + k)
        msg.timestamp.FromNanoseconds(log - 5_000_000)
        if k % 10 != 0:  # absent every tenth message: no tuning samples there
            msg.tuning.kp = 0.5 + k
            msg.tuning.ti = 0.0
        w.write_message("/fic101", msg, log_time=log, publish_time=log, sequence=k)
        w.write_message("/tank", Level(height_m=0.5 * k), log_time=log + 500_000_000, publish_time=log)
"#;

fn read(p: &Path) -> RawLog {
    source::read(p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// The samples of `tag` as (time offset from T0 in ns, value).
fn samples(log: &RawLog, tag: &str) -> Vec<(i64, f64)> {
    let s = log.series.iter().find(|s| s.tag == tag).unwrap_or_else(|| panic!("no tag {tag} in {:?}", log.tags()));
    assert!(s.quality.iter().all(|q| *q == Quality::Good), "{tag}");
    s.t_ns.iter().zip(&s.value).map(|(t, v)| (t - T0, *v)).collect()
}

/// Every k of 0..200 at `offset + k s`, with `value(k)`.
fn every(offset: i64, value: impl Fn(i64) -> f64) -> Vec<(i64, f64)> {
    (0..200).map(|k| (offset + k * 1_000_000_000, value(k))).collect()
}

fn info(p: &Path) -> serde_json::Value {
    let out = bin().args(["info", "--json"]).arg(p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    validate_schema("info.schema.json", &j);
    j
}

#[test]
fn ros2_channels_from_the_python_writer() {
    let d = tmp();
    let p = d.path().join("ros2.mcap");
    if python(&["mcap_ros2"], PY_WRITE_ROS2, &[p.to_str().unwrap()]).is_none() {
        return;
    }
    let log = read(&p);
    assert_eq!(
        log.tags(),
        [
            "/fic101.auto",
            "/fic101.gains.0",
            "/fic101.gains.1",
            "/fic101.gains.2",
            "/fic101.mode",
            "/fic101.points.0.x",
            "/fic101.points.0.y",
            "/fic101.points.0.z",
            "/fic101.points.1.x",
            "/fic101.points.1.y",
            "/fic101.points.1.z",
            "/fic101.pv",
            "/tank/level.data",
        ]
    );
    // header.stamp is the time (5 ms before the log time); its fields, the
    // frame_id, the uint8[] blob and the name are not tags.
    let at = -5_000_000;
    assert_eq!(samples(&log, "/fic101.pv"), every(at, |k| 50.0 + k as f64 * 0.25));
    assert_eq!(samples(&log, "/fic101.gains.1"), every(at, |_| 0.25));
    assert_eq!(samples(&log, "/fic101.gains.2"), every(at, |k| -k as f64));
    assert_eq!(samples(&log, "/fic101.auto"), every(at, |k| f64::from(k % 2 == 0)));
    assert_eq!(samples(&log, "/fic101.mode"), every(at, |k| (3 - k % 3) as f64));
    assert_eq!(samples(&log, "/fic101.points.0.y"), every(at, |k| -k as f64));
    // The second point exists in odd messages only.
    let odd: Vec<(i64, f64)> = every(at, |k| k as f64).into_iter().filter(|(t, _)| (t - at) / 1_000_000_000 % 2 == 1).collect();
    assert_eq!(samples(&log, "/fic101.points.1.x"), odd);
    // No header: the log time.
    assert_eq!(samples(&log, "/tank/level.data"), every(500_000_000, |k| 0.5 * k as f64));

    let j = info(&p);
    assert_eq!(j["layout"], "ros2_fields");
    let ch: Vec<(&str, &str, &str, u64, &str)> = j["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().unwrap(),
                c["message_encoding"].as_str().unwrap(),
                c["schema"].as_str().unwrap(),
                c["messages"].as_u64().unwrap(),
                c["decoder"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        ch,
        [
            ("/fic101", "cdr", "plant_msgs/msg/Loop", 200, "ros2_fields"),
            ("/tank/level", "cdr", "std_msgs/msg/Float64", 200, "ros2_fields"),
            ("/idl", "cdr", "plant_msgs/msg/Idl", 3, "unsupported"),
        ]
    );
    assert!(j["channels"][2]["unsupported"].as_str().unwrap().contains("ros2msg"), "{}", j["channels"][2]);
    assert_eq!(j["channels"][0]["unsupported"], serde_json::Value::Null);

    // A time range selects by the stamp too: [10 s, 20 s) holds k = 10..19
    // of /fic101 (stamps 9.995 s … are before it: k = 11..20).
    let mut o = ReadOptions::default();
    o.from_ns = Some(T0 + 10_000_000_000);
    o.to_ns = Some(T0 + 20_000_000_000);
    let r = source::read(&p, &o).unwrap();
    let pv = &r.series.iter().find(|s| s.tag == "/fic101.pv").unwrap().t_ns;
    assert_eq!(pv.first().map(|t| t - T0), Some(11 * 1_000_000_000 - 5_000_000));
    assert!(pv.iter().all(|t| (T0 + 10_000_000_000..T0 + 20_000_000_000).contains(t)), "{pv:?}");
}

#[test]
fn protobuf_channels_from_the_python_writer() {
    let d = tmp();
    let p = d.path().join("proto.mcap");
    if python(&["mcap_protobuf", "google.protobuf"], PY_WRITE_PROTOBUF, &[p.to_str().unwrap()]).is_none() {
        return;
    }
    let log = read(&p);
    assert_eq!(
        log.tags(),
        [
            "/fic101.auto",
            "/fic101.count",
            "/fic101.history.0",
            "/fic101.history.1",
            "/fic101.mode",
            "/fic101.op",
            "/fic101.pv",
            "/fic101.tuning.kp",
            "/fic101.tuning.ti",
            "/tank.height_m",
        ]
    );
    // The Timestamp field is the time; proto3 defaults (auto = false,
    // mode = MANUAL, op = 0, not on the wire) are samples like any other.
    let at = -5_000_000;
    assert_eq!(samples(&log, "/fic101.pv"), every(at, |k| 50.0 + k as f64 * 0.25));
    assert_eq!(samples(&log, "/fic101.op"), every(at, |k| (k % 4) as f64));
    assert_eq!(samples(&log, "/fic101.auto"), every(at, |k| f64::from(k % 2 == 1)));
    assert_eq!(samples(&log, "/fic101.mode"), every(at, |k| (k % 3) as f64));
    assert_eq!(samples(&log, "/fic101.history.1"), every(at, |k| 2.0 * k as f64));
    assert_eq!(samples(&log, "/fic101.count"), every(at, |k| 1e12 + k as f64));
    // An absent sub-message gives no samples; inside a present one, a zero
    // field is a sample of 0.
    let kp: Vec<(i64, f64)> = every(at, |k| 0.5 + k as f64).into_iter().enumerate().filter(|(k, _)| k % 10 != 0).map(|x| x.1).collect();
    assert_eq!(samples(&log, "/fic101.tuning.kp"), kp);
    assert_eq!(samples(&log, "/fic101.tuning.ti").len(), 180);
    // No timestamp field: the log time.
    assert_eq!(samples(&log, "/tank.height_m"), every(500_000_000, |k| 0.5 * k as f64));

    let j = info(&p);
    assert_eq!(j["layout"], "protobuf_fields");
    let ch = &j["channels"];
    assert_eq!(
        (ch[0]["topic"].as_str(), ch[0]["schema"].as_str(), ch[0]["messages"].as_u64()),
        (Some("/fic101"), Some("plant.Loop"), Some(200))
    );
    assert_eq!((ch[0]["schema_encoding"].as_str(), ch[0]["decoder"].as_str()), (Some("protobuf"), Some("protobuf_fields")));
    assert_eq!(ch[1]["schema"], "plant.Level");
}

/// A ROS 2 bag as rosbag2 lays it out (a folder with `metadata.yaml` and
/// the MCAP file), written by PyPI `rosbags` with its own CDR serializer and
/// the standard Humble message definitions (sensor_msgs/msg/Imu with its
/// nested Header, Time, Quaternion and Vector3).
const PY_WRITE_ROSBAGS: &str = r#"
import sys
from pathlib import Path
import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_HUMBLE)
T = ts.types
Imu, Header, Time = T["sensor_msgs/msg/Imu"], T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
Quat, Vec3 = T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
T0 = 1_700_000_000 * 10**9
with Writer(Path(sys.argv[1]), version=8, storage_plugin=StoragePlugin.MCAP) as w:
    c = w.add_connection("/imu", Imu.__msgtype__, typestore=ts)
    for k in range(50):
        t = T0 + k * 10**8
        m = Imu(header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="imu"),
                orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.arange(9, dtype=np.float64),
                angular_velocity=Vec3(x=k * 0.1, y=0.0, z=-1.0), angular_velocity_covariance=np.zeros(9),
                linear_acceleration=Vec3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))
        w.write(c, t + 2_000_000, ts.serialize_cdr(m, Imu.__msgtype__))
"#;

#[test]
fn ros2_bag_from_rosbags() {
    let d = tmp();
    let bag = d.path().join("bag");
    if python(&["rosbags", "numpy"], PY_WRITE_ROSBAGS, &[bag.to_str().unwrap()]).is_none() {
        return;
    }
    let p = bag.join("bag.mcap");
    let log = read(&p);
    assert_eq!(log.tags().len(), 3 + 4 + 3 * 9 + 3, "{:?}", log.tags());
    let at = |k: i64| k * 100_000_000;
    let want = |f: fn(i64) -> f64| (0..50).map(|k| (at(k), f(k))).collect::<Vec<_>>();
    assert_eq!(samples(&log, "/imu.angular_velocity.x"), want(|k| k as f64 * 0.1));
    assert_eq!(samples(&log, "/imu.angular_velocity.z"), want(|_| -1.0));
    assert_eq!(samples(&log, "/imu.linear_acceleration.z"), want(|_| 9.81));
    assert_eq!(samples(&log, "/imu.orientation.w"), want(|_| 1.0));
    assert_eq!(samples(&log, "/imu.orientation_covariance.7"), want(|_| 7.0));
    let j = info(&p);
    assert_eq!(j["channels"][0]["schema"], "sensor_msgs/msg/Imu");
    assert_eq!(j["channels"][0]["messages"], 50);
}

/// A file with no channel we can read is one line naming a channel, the
/// reason and what is read.
#[test]
fn unreadable_channels_are_refused_with_the_reason() {
    let d = tmp();
    let p = d.path().join("ros1.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&p).unwrap())).unwrap();
    let s = w.add_schema("std_msgs/Float64", "ros1msg", b"float64 data").unwrap();
    let c = w.add_channel(s, "/level", "ros1", &Default::default()).unwrap();
    let h = mcap::records::MessageHeader { channel_id: c, sequence: 0, log_time: 1, publish_time: 1 };
    w.write_to_known_channel(&h, &0.5f64.to_le_bytes()).unwrap();
    w.finish().unwrap();
    drop(w);
    assert_bad_input(bin().arg("info").arg(&p), &["ros1.mcap", "/level", "message encoding 'ros1' is not read", "ros2msg"]);
}
