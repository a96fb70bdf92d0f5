//! Writes speed traces as fleet-log MCAP files, one file per trip, in each encoding the reader
//! supports — used by `corridor convert` (real sample data) and `corridor synth-fleet`.
//!
//! | format | topic | schema (encoding) | message | field path |
//! |---|---|---|---|---|
//! | `mcap-json` | `/vehicle/speed` | `corridor.VehicleSpeed` (jsonschema) | `{"speed_mps": x}` | `speed_mps` |
//! | `mcap-protobuf` | `/vehicle/speed` | `corridor.VehicleSpeed` (protobuf FileDescriptorSet) | `double speed_mps = 1` | `speed_mps` |
//! | `mcap-cdr` | `/vehicle/twist` | `geometry_msgs/msg/TwistStamped` (ros2msg) | CDR, `header.stamp` = sample time | `twist.linear.x` |
//! | `mcap-ros1` | `/vehicle/speed` | `std_msgs/Float64` (ros1msg) | ROS 1 | `data` |
//!
//! Every file carries a metadata record `trip` with `vehicle_id` and `trip_id`; log and publish
//! time are the sample time. Values are written as exact `f64` in every encoding, so all formats
//! read back to bit-identical traces. CDR is serialised with the `cdr` crate (serde), which is
//! independent of the hand-written reader in `rosmsg` — the round-trip tests check one against
//! the other.

use crate::ingest::Trace;
use crate::{Error, Result};
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

/// MCAP encoding of a fleet log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum McapEncoding {
    /// JSON messages `{"speed_mps": …}`.
    Json,
    /// Protobuf `corridor.VehicleSpeed { double speed_mps = 1; }`.
    Protobuf,
    /// ROS 2 CDR `geometry_msgs/msg/TwistStamped`, speed in `twist.linear.x`.
    Cdr,
    /// ROS 1 `std_msgs/Float64`.
    Ros1,
}

impl McapEncoding {
    /// Topic the speed is written on.
    pub fn topic(self) -> &'static str {
        match self {
            McapEncoding::Cdr => "/vehicle/twist",
            _ => "/vehicle/speed",
        }
    }
    /// Field path of the speed.
    pub fn field(self) -> &'static str {
        match self {
            McapEncoding::Json | McapEncoding::Protobuf => "speed_mps",
            McapEncoding::Cdr => "twist.linear.x",
            McapEncoding::Ros1 => "data",
        }
    }
    /// `(schema name, schema encoding, message encoding)`.
    pub fn names(self) -> (&'static str, &'static str, &'static str) {
        match self {
            McapEncoding::Json => ("corridor.VehicleSpeed", "jsonschema", "json"),
            McapEncoding::Protobuf => ("corridor.VehicleSpeed", "protobuf", "protobuf"),
            McapEncoding::Cdr => ("geometry_msgs/msg/TwistStamped", "ros2msg", "cdr"),
            McapEncoding::Ros1 => ("std_msgs/Float64", "ros1msg", "ros1"),
        }
    }
}

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum McapCompression {
    /// No compression.
    None,
    /// zstd (the MCAP default).
    #[default]
    Zstd,
    /// lz4 frames.
    Lz4,
}

/// File layout of written MCAP files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McapLayout {
    /// Chunk compression (ignored when `chunked` is false).
    pub compression: McapCompression,
    /// Messages in chunks (default) or directly in the data section.
    pub chunked: bool,
    /// Write the summary section (indexes, statistics); default true.
    pub summary: bool,
}

impl Default for McapLayout {
    fn default() -> Self {
        McapLayout { compression: McapCompression::Zstd, chunked: true, summary: true }
    }
}

const JSON_SCHEMA: &str = r#"{"type":"object","title":"corridor.VehicleSpeed","properties":{"speed_mps":{"type":"number","description":"vehicle speed over ground, m/s"}},"required":["speed_mps"]}"#;

const TWIST_STAMPED_ROS2: &str = "std_msgs/Header header\nTwist twist\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\nMSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular\n\
================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// The FileDescriptorSet of `corridor.VehicleSpeed` (built in code: no protoc needed).
pub fn vehicle_speed_descriptor_set() -> Vec<u8> {
    use prost::Message;
    use prost_types::field_descriptor_proto::{Label, Type};
    use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};
    let file = FileDescriptorProto {
        name: Some("corridor/vehicle_speed.proto".into()),
        package: Some("corridor".into()),
        syntax: Some("proto3".into()),
        message_type: vec![DescriptorProto {
            name: Some("VehicleSpeed".into()),
            field: vec![FieldDescriptorProto {
                name: Some("speed_mps".into()),
                number: Some(1),
                label: Some(Label::Optional as i32),
                r#type: Some(Type::Double as i32),
                json_name: Some("speedMps".into()),
                ..Default::default()
            }],
            ..Default::default()
        }],
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

#[derive(serde::Serialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}
#[derive(serde::Serialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}
#[derive(serde::Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}
#[derive(serde::Serialize)]
struct Twist {
    linear: Vector3,
    angular: Vector3,
}
#[derive(serde::Serialize)]
struct TwistStamped {
    header: Header,
    twist: Twist,
}

/// Serialises one sample as a message payload of `enc`.
pub fn encode_sample(enc: McapEncoding, ts_us: i64, speed_mps: f64) -> Result<Vec<u8>> {
    Ok(match enc {
        McapEncoding::Json => serde_json::to_vec(&serde_json::json!({ "speed_mps": speed_mps }))
            .map_err(|e| Error::Other(format!("JSON encoding: {e}")))?,
        McapEncoding::Protobuf => {
            // Field 1, wire type 1 (64-bit): tag byte 0x09, then the little-endian double.
            let mut b = Vec::with_capacity(9);
            b.push(0x09);
            b.extend_from_slice(&speed_mps.to_le_bytes());
            b
        }
        McapEncoding::Cdr => {
            let sec = i32::try_from(ts_us.div_euclid(1_000_000)).map_err(|_| Error::Other(format!("time {ts_us} µs does not fit a ROS 2 stamp")))?;
            let nanosec = (ts_us.rem_euclid(1_000_000) * 1000) as u32;
            let m = TwistStamped {
                header: Header { stamp: Time { sec, nanosec }, frame_id: "base_link".into() },
                twist: Twist { linear: Vector3 { x: speed_mps, y: 0.0, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: 0.0 } },
            };
            cdr::serialize::<_, _, cdr::CdrLe>(&m, cdr::Infinite).map_err(|e| Error::Other(format!("CDR encoding: {e}")))?
        }
        McapEncoding::Ros1 => speed_mps.to_le_bytes().to_vec(),
    })
}

/// Streams the samples of one trip into an MCAP file.
pub struct McapTripWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channel: u16,
    sequence: u32,
    enc: McapEncoding,
}

fn mcap_err(path: &Path, e: mcap::McapError) -> Error {
    Error::Other(format!("{}: writing MCAP: {e}", path.display()))
}

impl<W: Write + Seek> McapTripWriter<W> {
    /// Starts a file: header, schema, channel and the `trip` metadata record. `path` is only used
    /// in error messages.
    pub fn new(w: W, path: &Path, enc: McapEncoding, layout: McapLayout, vehicle_id: &str, trip_id: &str) -> Result<Self> {
        let compression = match (layout.chunked, layout.compression) {
            (false, _) | (_, McapCompression::None) => None,
            (true, McapCompression::Zstd) => Some(mcap::Compression::Zstd),
            (true, McapCompression::Lz4) => Some(mcap::Compression::Lz4),
        };
        let mut opts = mcap::WriteOptions::new()
            .compression(compression)
            .use_chunks(layout.chunked)
            .profile(if matches!(enc, McapEncoding::Cdr) { "ros2" } else if matches!(enc, McapEncoding::Ros1) { "ros1" } else { "" })
            .library(format!("corridor {}", env!("CARGO_PKG_VERSION")))
            .compression_threads(0);
        if !layout.summary {
            opts = opts.emit_summary_records(false).emit_summary_offsets(false).emit_message_indexes(false);
        }
        let mut writer = opts.create(w).map_err(|e| mcap_err(path, e))?;
        let (schema_name, schema_enc, msg_enc) = enc.names();
        let schema_data: Vec<u8> = match enc {
            McapEncoding::Json => JSON_SCHEMA.as_bytes().to_vec(),
            McapEncoding::Protobuf => vehicle_speed_descriptor_set(),
            McapEncoding::Cdr => TWIST_STAMPED_ROS2.as_bytes().to_vec(),
            McapEncoding::Ros1 => b"float64 data\n".to_vec(),
        };
        let schema_id = writer.add_schema(schema_name, schema_enc, &schema_data).map_err(|e| mcap_err(path, e))?;
        let channel = writer.add_channel(schema_id, enc.topic(), msg_enc, &BTreeMap::new()).map_err(|e| mcap_err(path, e))?;
        let meta = mcap::records::Metadata {
            name: "trip".into(),
            metadata: BTreeMap::from([("vehicle_id".to_string(), vehicle_id.to_string()), ("trip_id".to_string(), trip_id.to_string())]),
        };
        writer.write_metadata(&meta).map_err(|e| mcap_err(path, e))?;
        Ok(McapTripWriter { writer, channel, sequence: 0, enc })
    }

    /// Appends one sample (µs since the epoch, must be ≥ 0).
    pub fn write(&mut self, path: &Path, ts_us: i64, speed_mps: f64) -> Result<()> {
        let t_ns = u64::try_from(ts_us).map_err(|_| Error::Other(format!("{}: negative time {ts_us} µs", path.display())))? * 1000;
        let data = encode_sample(self.enc, ts_us, speed_mps)?;
        let header = mcap::records::MessageHeader { channel_id: self.channel, sequence: self.sequence, log_time: t_ns, publish_time: t_ns };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(&header, &data).map_err(|e| mcap_err(path, e))
    }

    /// Writes the summary and footer.
    pub fn finish(mut self, path: &Path) -> Result<()> {
        self.writer.finish().map_err(|e| mcap_err(path, e))?;
        self.writer.into_inner().flush().map_err(|e| Error::io(path, e))
    }
}

/// Writes one trace as an MCAP file at `path`, atomically (temp file + rename).
pub fn write_trace_mcap(path: &Path, trace: &Trace, enc: McapEncoding, layout: McapLayout) -> Result<()> {
    crate::io::write_atomic(path, |f| {
        let mut w = McapTripWriter::new(std::io::BufWriter::new(&mut *f), path, enc, layout, &trace.vehicle_id, &trace.trip_id)?;
        for (&t, &v) in trace.ts_us.iter().zip(&trace.speed_mps) {
            w.write(path, t, v)?;
        }
        w.finish(path)
    })
}
