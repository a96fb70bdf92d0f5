//! MCAP fleet logs: speed from a topic and a field path, for `json`, `protobuf`, ROS 2 `cdr`
//! and ROS 1 message encodings (issue 2, point 3). Sits in the ingest stage: one MCAP file in,
//! one [`Trace`] per trip out, handed to segmentation / filtering (thesis ch. 3.2).
//!
//! - **Topic**: [`McapOptions::topic`], or, when unset, the only topic whose schema is a known
//!   speed message (`std_msgs/Float32|Float64`, `geometry_msgs/Twist|TwistStamped`,
//!   `nav_msgs/Odometry`, or a JSON / protobuf schema with a `speed_mps` field). A file without
//!   the topic is rejected with the list of its topics and schemas.
//! - **Field**: a dotted path (`speed_mps`, `twist.linear.x`, `data`); a path to a Vector3-like
//!   message gives its norm. Unset: the natural speed ([`value::natural_speed`]): `speed_mps`,
//!   `data`, or the norm of `twist.twist.linear` / `twist.linear` / `linear`.
//! - **Encodings**: `json` (serde_json); `protobuf`, decoded with prost-reflect from the schema's
//!   FileDescriptorSet; `cdr` with `ros2msg` schemas and `ros1` with `ros1msg` schemas, decoded by
//!   the schema-driven decoder in [`rosmsg`].
//! - **Time**: the message log time, or with [`TimeSource::HeaderStamp`] the `header.stamp` of
//!   messages that have one.
//! - **Identity**: `vehicle_id` / `trip_id` from a metadata record named `trip` with those keys,
//!   else the file stem for both.
//! - **Reading** is linear and streaming (`mcap::sans_io::LinearReader` over a buffered file), so
//!   chunked and unchunked files, zstd and lz4 chunks, with or without a summary section, all
//!   read the same way and memory holds only the decoded samples. Chunk CRCs are checked.
//! - **Damage policy**: a truncated or corrupt file is *rejected* with the reason, the number of
//!   messages read before the damage and the last good log time (a half trip would bias the
//!   statistics silently). `read_mcap_with(…, accept_truncated = true)` keeps the messages before the damage
//!   instead
//!   ([`read_mcap_with`]). Nothing here panics on bad bytes.
//!
//! [`write`] writes the fleet-log MCAP variants used by `corridor convert` and `synth-fleet`.

mod rosmsg;
pub mod value;
pub mod write;

use super::Trace;
use crate::{Error, Result};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use rosmsg::{Dialect, MsgSchema};
use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::Path;
use value::Val;

/// Which clock stamps a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeSource {
    /// The MCAP message log time.
    #[default]
    LogTime,
    /// The message's `header.stamp` where it has one (else the log time).
    HeaderStamp,
}

/// How to find the speed in an MCAP file.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct McapOptions {
    /// Topic holding the speed; `None`: the only topic whose schema is a known speed message.
    pub topic: Option<String>,
    /// Field path inside the message (`speed_mps`, `twist.linear.x`); `None`: the message's
    /// natural speed (`data` of Float32/64, norm of `twist.linear` for Twist/TwistStamped/Odometry).
    pub field: Option<String>,
    /// Clock used for `ts_us`.
    pub time_source: TimeSource,
    /// Speed unit of the field.
    pub speed_unit_kmh: bool,
}

/// Schema names (last path segment) whose messages carry a natural speed.
const SPEED_TYPES: [&str; 6] = ["Float32", "Float64", "Twist", "TwistStamped", "Odometry", "VehicleSpeed"];

struct SchemaRec {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct ChannelRec {
    topic: String,
    encoding: String,
    schema_id: u16,
}

enum Decoder {
    Json,
    Protobuf(prost_reflect::MessageDescriptor),
    Ros(MsgSchema),
}

impl Decoder {
    fn decode(&self, data: &[u8]) -> std::result::Result<Val, String> {
        match self {
            Decoder::Json => serde_json::from_slice::<serde_json::Value>(data)
                .map(|v| value::from_json(&v))
                .map_err(|e| format!("bad JSON message: {e}")),
            Decoder::Protobuf(desc) => prost_reflect::DynamicMessage::decode(desc.clone(), data)
                .map(|m| value::from_protobuf(&m))
                .map_err(|e| format!("bad protobuf message: {e}")),
            Decoder::Ros(s) => s.decode(data),
        }
    }
}

fn schema_label(s: Option<&SchemaRec>) -> String {
    match s {
        Some(s) => format!("{} [{}]", s.name, s.encoding),
        None => "no schema".to_string(),
    }
}

/// Builds the decoder of a channel, or says why its encoding is not supported.
fn make_decoder(ch: &ChannelRec, schema: Option<&SchemaRec>) -> std::result::Result<Decoder, String> {
    let need = |enc: &str| -> std::result::Result<&SchemaRec, String> {
        match schema {
            Some(s) if s.encoding == enc => Ok(s),
            other => Err(format!(
                "topic `{}` has message encoding `{}` but schema {} (expected a `{enc}` schema)",
                ch.topic,
                ch.encoding,
                schema_label(other)
            )),
        }
    };
    match ch.encoding.as_str() {
        "json" => Ok(Decoder::Json),
        "protobuf" => {
            let s = need("protobuf")?;
            let pool = prost_reflect::DescriptorPool::decode(s.data.as_slice())
                .map_err(|e| format!("topic `{}`: bad FileDescriptorSet in schema `{}`: {e}", ch.topic, s.name))?;
            let desc = pool
                .get_message_by_name(&s.name)
                .ok_or_else(|| format!("topic `{}`: schema FileDescriptorSet does not define message `{}`", ch.topic, s.name))?;
            Ok(Decoder::Protobuf(desc))
        }
        "cdr" => {
            let s = need("ros2msg")?;
            MsgSchema::parse(&s.name, &s.data, Dialect::Ros2).map(Decoder::Ros).map_err(|e| format!("topic `{}`: schema `{}`: {e}", ch.topic, s.name))
        }
        "ros1" => {
            let s = need("ros1msg")?;
            MsgSchema::parse(&s.name, &s.data, Dialect::Ros1).map(Decoder::Ros).map_err(|e| format!("topic `{}`: schema `{}`: {e}", ch.topic, s.name))
        }
        other => Err(format!(
            "topic `{}`: message encoding `{other}` is not supported (supported: json, protobuf, cdr, ros1)",
            ch.topic
        )),
    }
}

/// Whether a channel's schema is a known speed message (used when no topic is given).
fn is_speed_channel(ch: &ChannelRec, schema: Option<&SchemaRec>) -> bool {
    let Some(s) = schema else { return false };
    let last = s.name.rsplit(['/', '.']).next().unwrap_or("");
    if SPEED_TYPES.contains(&last) {
        return true;
    }
    match ch.encoding.as_str() {
        "json" | "protobuf" => s.data.windows(9).any(|w| w == b"speed_mps"),
        _ => false,
    }
}

/// Why a walk over the records stopped early.
enum Stop {
    /// The file is damaged (truncated, bad CRC, bad record).
    Damage(String),
    /// The callback refused a record (bad message, unsupported encoding).
    Refused(String),
}

/// Walks every record of an MCAP file in order (chunks decompressed), calling `f`. Returns what
/// stopped the walk early, if anything.
fn walk(path: &Path, mut f: impl FnMut(Record<'_>) -> std::result::Result<(), String>) -> Result<Option<Stop>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Err(Error::Rejected { path: path.into(), reason: "empty file (0 bytes)".into() });
    }
    let mut file = std::io::BufReader::with_capacity(1 << 20, file);
    let limit = usize::try_from(len).unwrap_or(usize::MAX).max(1 << 16);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(limit).with_validate_chunk_crcs(true),
    );
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need);
                let n = file.read(buf).map_err(|e| Error::io(path, e))?;
                reader.notify_read(n);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                let rec = match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(e) => return Ok(Some(Stop::Damage(format!("bad record (opcode {opcode:#04x}): {e}")))),
                };
                if let Err(e) = f(rec) {
                    return Ok(Some(Stop::Refused(e)));
                }
            }
            Err(e) => return Ok(Some(Stop::Damage(describe_mcap_error(&e)))),
        }
    }
    Ok(None)
}

fn describe_mcap_error(e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::UnexpectedEof => "file is truncated: it ends in the middle of a record or before the footer/end magic".into(),
        mcap::McapError::BadMagic => "not an MCAP file (bad magic bytes)".into(),
        other => format!("corrupt MCAP: {other}"),
    }
}

/// Reads every trip's speed samples from one MCAP file. Errors name the file and the reason
/// (a missing topic lists the file's topics and schemas). A truncated or corrupt file is
/// rejected (see [`read_mcap_with`] to keep the part before the damage).
pub fn read_mcap(path: &Path, opts: &McapOptions) -> Result<Vec<Trace>> {
    read_mcap_with(path, opts, false)
}

/// [`read_mcap`], and with `accept_truncated` the messages before the damage of a truncated or
/// corrupt file are returned instead of rejecting it (a file with none is still rejected).
pub fn read_mcap_with(path: &Path, opts: &McapOptions, accept_truncated: bool) -> Result<Vec<Trace>> {
    let reject = |reason: String| Error::Rejected { path: path.into(), reason };
    let mut schemas: HashMap<u16, SchemaRec> = HashMap::new();
    let mut channels: HashMap<u16, ChannelRec> = HashMap::new();
    // Per selected channel: its decoder; unselected channels are absent.
    let mut decoders: HashMap<u16, Decoder> = HashMap::new();
    // Samples per topic (several candidate topics are possible when no topic is given).
    let mut samples: BTreeMap<String, (Vec<i64>, Vec<f64>)> = BTreeMap::new();
    let mut trip: Option<BTreeMap<String, String>> = None;
    let mut n_messages: u64 = 0;
    let mut last_log_time: Option<u64> = None;
    let scale = if opts.speed_unit_kmh { 1.0 / 3.6 } else { 1.0 };

    let damage = walk(path, |rec| {
        match rec {
            Record::Schema { header, data } => {
                schemas.insert(header.id, SchemaRec { name: header.name, encoding: header.encoding, data: data.into_owned() });
            }
            Record::Channel(ch) => {
                let rec = ChannelRec { topic: ch.topic, encoding: ch.message_encoding, schema_id: ch.schema_id };
                if decoders.contains_key(&ch.id) || channels.contains_key(&ch.id) {
                    return Ok(());
                }
                let schema = schemas.get(&rec.schema_id);
                let selected = match &opts.topic {
                    Some(t) => &rec.topic == t,
                    None => is_speed_channel(&rec, schema),
                };
                if selected {
                    let d = make_decoder(&rec, schema)?;
                    decoders.insert(ch.id, d);
                    samples.entry(rec.topic.clone()).or_default();
                }
                channels.insert(ch.id, rec);
            }
            Record::Message { header, data } => {
                n_messages += 1;
                last_log_time = Some(header.log_time);
                let Some(dec) = decoders.get(&header.channel_id) else { return Ok(()) };
                let ch = &channels[&header.channel_id];
                let fail = |why: String| {
                    format!(
                        "topic `{}` message #{} (log time {} ns): {why}",
                        ch.topic, header.sequence, header.log_time
                    )
                };
                let msg = dec.decode(&data).map_err(fail)?;
                let speed = match &opts.field {
                    Some(f) => msg.path(f).and_then(Val::speed).ok_or_else(|| {
                        let what = if msg.path(f).is_some() { "is not a number" } else { "not found" };
                        fail(format!("field `{f}` {what}; fields of {}: {}", schema_label(schemas.get(&ch.schema_id)), msg.field_names().join(", ")))
                    })?,
                    None => value::natural_speed(&msg).ok_or_else(|| {
                        fail(format!(
                            "no speed field ({}) in {}; pass --field (fields: {})",
                            value::NATURAL_SPEED_PATHS.join(", "),
                            schema_label(schemas.get(&ch.schema_id)),
                            msg.field_names().join(", ")
                        ))
                    })?,
                };
                let log_us = i64::try_from(header.log_time / 1000).map_err(|_| fail("log time out of range".into()))?;
                let ts = match opts.time_source {
                    TimeSource::LogTime => log_us,
                    TimeSource::HeaderStamp => msg.path("header.stamp").and_then(Val::stamp_us).unwrap_or(log_us),
                };
                let s = samples.entry(ch.topic.clone()).or_default();
                s.0.push(ts);
                s.1.push(speed * scale);
            }
            Record::Metadata(m) if m.name == "trip" => trip = Some(m.metadata),
            _ => {}
        }
        Ok(())
    })?;

    // Bad messages and unsupported encodings are reported as such; file damage separately.
    match damage {
        None => {}
        Some(Stop::Refused(reason)) => return Err(reject(reason)),
        Some(Stop::Damage(reason)) => {
        let read: usize = samples.values().map(|s| s.0.len()).sum();
        if !accept_truncated || read == 0 {
            let at = last_log_time.map(|t| format!(", last good log time {t} ns")).unwrap_or_default();
            return Err(reject(format!(
                "{reason} (after {n_messages} messages, {read} speed samples{at}); the file is rejected"
            )));
        }
        }
    }

    let topics_listing = || {
        let mut v: Vec<String> = channels
            .values()
            .map(|c| format!("{} ({}, {})", c.topic, schema_label(schemas.get(&c.schema_id)), c.encoding))
            .collect();
        v.sort();
        v.dedup();
        if v.is_empty() { "none".to_string() } else { v.join("; ") }
    };
    if samples.is_empty() {
        return Err(reject(match &opts.topic {
            Some(t) => format!("no topic `{t}`; topics: {}", topics_listing()),
            None => format!("no speed topic found (pass --topic); topics: {}", topics_listing()),
        }));
    }
    if samples.len() > 1 {
        let names: Vec<&str> = samples.keys().map(String::as_str).collect();
        return Err(reject(format!("several speed topics ({}); choose one with --topic", names.join(", "))));
    }
    let (topic, (ts_us, speed_mps)) = samples.into_iter().next().expect("one topic");
    if ts_us.is_empty() {
        return Err(reject(format!("topic `{topic}` has no messages")));
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let meta = trip.unwrap_or_default();
    let vehicle_id = meta.get("vehicle_id").cloned().unwrap_or_else(|| stem.clone());
    let trip_id = meta.get("trip_id").cloned().unwrap_or(stem);
    Ok(vec![Trace { vehicle_id, trip_id, ts_us, speed_mps }])
}

#[derive(Default)]
struct ChannelStats {
    count: u64,
    first_ns: Option<u64>,
    last_ns: Option<u64>,
}

/// Human-readable description of an MCAP file (topics, schemas, encodings, message counts,
/// duration, rate) for `corridor inspect`.
pub fn inspect_mcap(path: &Path) -> Result<String> {
    let mut schemas: HashMap<u16, SchemaRec> = HashMap::new();
    let mut channels: BTreeMap<u16, ChannelRec> = BTreeMap::new();
    let mut stats: HashMap<u16, ChannelStats> = HashMap::new();
    let mut metadata: Vec<(String, BTreeMap<String, String>)> = Vec::new();
    let mut header: Option<(String, String)> = None;
    let mut has_summary = false;
    let damage = walk(path, |rec| {
        match rec {
            Record::Header(h) => header = Some((h.profile, h.library)),
            Record::Schema { header, data } => {
                schemas.entry(header.id).or_insert(SchemaRec { name: header.name, encoding: header.encoding, data: data.into_owned() });
            }
            Record::Channel(ch) => {
                channels.entry(ch.id).or_insert(ChannelRec { topic: ch.topic, encoding: ch.message_encoding, schema_id: ch.schema_id });
            }
            Record::Message { header, .. } => {
                let s = stats.entry(header.channel_id).or_default();
                s.count += 1;
                s.first_ns = Some(s.first_ns.map_or(header.log_time, |f| f.min(header.log_time)));
                s.last_ns = Some(s.last_ns.map_or(header.log_time, |l| l.max(header.log_time)));
            }
            Record::Metadata(m) => metadata.push((m.name, m.metadata)),
            Record::Statistics(_) | Record::ChunkIndex(_) | Record::MetadataIndex(_) | Record::SummaryOffset(_) => has_summary = true,
            _ => {}
        }
        Ok(())
    })?;
    let mut out = format!("MCAP file {}\n", path.display());
    if let Some((profile, library)) = &header {
        out.push_str(&format!("  profile: `{profile}`, library: `{library}`\n"));
    }
    out.push_str(&format!("  summary section: {}\n", if has_summary { "yes" } else { "no" }));
    out.push_str("  topics:\n");
    for (id, ch) in &channels {
        let s = stats.get(id);
        let count = s.map_or(0, |s| s.count);
        let (dur, rate) = match s.and_then(|s| Some((s.first_ns?, s.last_ns?))) {
            Some((a, b)) if b > a && count > 1 => {
                let d = (b - a) as f64 * 1e-9;
                (format!("{d:.1} s"), format!("{:.2} Hz", (count - 1) as f64 / d))
            }
            _ => ("-".into(), "-".into()),
        };
        out.push_str(&format!(
            "    {} : {} / {} : {count} messages, duration {dur}, rate {rate}\n",
            ch.topic,
            schema_label(schemas.get(&ch.schema_id)),
            ch.encoding
        ));
    }
    if channels.is_empty() {
        out.push_str("    (none)\n");
    }
    for (name, kv) in &metadata {
        let kv: Vec<String> = kv.iter().map(|(k, v)| format!("{k}={v}")).collect();
        out.push_str(&format!("  metadata `{name}`: {}\n", kv.join(", ")));
    }
    if let Some(Stop::Damage(reason) | Stop::Refused(reason)) = damage {
        return Err(Error::Rejected { path: path.into(), reason: format!("{reason}; readable part:\n{out}") });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::write::{McapCompression, McapEncoding, McapLayout, encode_sample, write_trace_mcap};
    use super::*;
    use std::path::PathBuf;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("corridor-mcap-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn foreign(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample-data/mcap/foreign").join(name)
    }

    fn trace() -> Trace {
        let ts_us: Vec<i64> = (0..500).map(|i| 1_600_000_000_000_000 + i * 50_000).collect();
        let speed_mps = (0..500).map(|i| 10.0 + (f64::from(i) * 0.05).sin() * 3.0 + 1e-9 * f64::from(i)).collect();
        Trace { vehicle_id: "truck-7".into(), trip_id: "trip-42".into(), ts_us, speed_mps }
    }

    fn opts(topic: Option<&str>, field: Option<&str>) -> McapOptions {
        McapOptions { topic: topic.map(Into::into), field: field.map(Into::into), ..Default::default() }
    }

    fn reason(e: Error) -> String {
        match e {
            Error::Rejected { reason, .. } => reason,
            other => panic!("expected a rejection, got {other}"),
        }
    }

    /// Every encoding × layout round-trips bit-identically, with the field path given, with the
    /// natural speed and with topic auto-detection; ids come from the `trip` metadata record.
    #[test]
    fn every_encoding_and_layout_round_trips() {
        let dir = tmp("roundtrip");
        let t = trace();
        let layouts = [
            McapLayout::default(),
            McapLayout { compression: McapCompression::Lz4, ..McapLayout::default() },
            McapLayout { compression: McapCompression::None, ..McapLayout::default() },
            McapLayout { chunked: false, ..McapLayout::default() },
            McapLayout { summary: false, ..McapLayout::default() },
            McapLayout { compression: McapCompression::Lz4, chunked: true, summary: false },
        ];
        for enc in [McapEncoding::Json, McapEncoding::Protobuf, McapEncoding::Cdr, McapEncoding::Ros1] {
            for (li, layout) in layouts.iter().enumerate() {
                let p = dir.join(format!("{enc:?}-{li}.mcap"));
                write_trace_mcap(&p, &t, enc, *layout).unwrap();
                for o in [opts(Some(enc.topic()), Some(enc.field())), opts(None, None), opts(Some(enc.topic()), None)] {
                    let got = read_mcap(&p, &o).unwrap_or_else(|e| panic!("{enc:?} {layout:?} {o:?}: {e}"));
                    assert_eq!(got, vec![t.clone()], "{enc:?} {layout:?} {o:?}");
                }
                let kmh = McapOptions { speed_unit_kmh: true, ..opts(None, None) };
                let got = read_mcap(&p, &kmh).unwrap();
                assert!((got[0].speed_mps[3] - t.speed_mps[3] / 3.6).abs() < 1e-12);
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Writes a file with one channel by hand (custom schema/encoding), `log_offset_us` added to
    /// the log time relative to the sample time.
    fn write_custom(p: &Path, schema: (&str, &str, &[u8]), topic: &str, enc: &str, msgs: &[(i64, Vec<u8>)], meta: bool) {
        let f = std::fs::File::create(p).unwrap();
        let mut w = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).create(std::io::BufWriter::new(f)).unwrap();
        let sid = w.add_schema(schema.0, schema.1, schema.2).unwrap();
        let ch = w.add_channel(sid, topic, enc, &BTreeMap::new()).unwrap();
        if meta {
            w.write_metadata(&mcap::records::Metadata {
                name: "trip".into(),
                metadata: BTreeMap::from([("vehicle_id".into(), "veh".into()), ("trip_id".into(), "tr".into())]),
            })
            .unwrap();
        }
        for (i, (t_us, data)) in msgs.iter().enumerate() {
            let h = mcap::records::MessageHeader { channel_id: ch, sequence: i as u32, log_time: *t_us as u64 * 1000, publish_time: 0 };
            w.write_to_known_channel(&h, data).unwrap();
        }
        w.finish().unwrap();
    }

    #[test]
    fn header_stamp_versus_log_time() {
        let dir = tmp("stamp");
        let p = dir.join("stamped.mcap");
        let ts = [1_000_000i64, 1_050_000, 1_100_000];
        // Log time 7 ms after the stamp.
        let msgs: Vec<(i64, Vec<u8>)> = ts.iter().map(|&t| (t + 7_000, encode_sample(McapEncoding::Cdr, t, 4.0).unwrap())).collect();
        let schema = "std_msgs/Header header\nTwist twist\n";
        write_custom(&p, ("geometry_msgs/msg/TwistStamped", "ros2msg", schema.as_bytes()), "/twist", "cdr", &msgs, false);
        let log = read_mcap(&p, &opts(None, Some("twist.linear.x"))).unwrap();
        assert_eq!(log[0].ts_us, vec![1_007_000, 1_057_000, 1_107_000]);
        assert_eq!(log[0].vehicle_id, "stamped");
        assert_eq!(log[0].trip_id, "stamped");
        let hs = read_mcap(&p, &McapOptions { time_source: TimeSource::HeaderStamp, ..opts(None, None) }).unwrap();
        assert_eq!(hs[0].ts_us, ts.to_vec());
        assert_eq!(hs[0].speed_mps, vec![4.0; 3]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// CDR bytes of nav_msgs/Odometry written with explicit alignment (independent of the reader).
    fn cdr_odometry(sec: i32, vx: f64, vy: f64) -> Vec<u8> {
        let mut b: Vec<u8> = vec![0, 1, 0, 0];
        let pad = |b: &mut Vec<u8>, n: usize| {
            while (b.len() - 4) % n != 0 {
                b.push(0);
            }
        };
        b.extend(sec.to_le_bytes());
        b.extend(0u32.to_le_bytes());
        for s in ["odom", "base_link"] {
            pad(&mut b, 4);
            b.extend((s.len() as u32 + 1).to_le_bytes());
            b.extend(s.as_bytes());
            b.push(0);
        }
        pad(&mut b, 8);
        for x in [0.0f64; 7].iter().chain([0.1f64; 36].iter()) {
            b.extend(x.to_le_bytes());
        }
        for x in [vx, vy, 0.0, 0.0, 0.0, 0.0].iter().chain([0.2f64; 36].iter()) {
            b.extend(x.to_le_bytes());
        }
        b
    }

    #[test]
    fn odometry_and_float32_natural_speed() {
        let dir = tmp("odom");
        // ROS 2 Odometry, schema with only the top-level definition: built-ins fill in the rest.
        let p = dir.join("odom.mcap");
        let msgs: Vec<(i64, Vec<u8>)> = (0..3).map(|i| (i64::from(i) * 100_000 + 1, cdr_odometry(i, 3.0, 4.0))).collect();
        let def = "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
        write_custom(&p, ("nav_msgs/msg/Odometry", "ros2msg", def.as_bytes()), "/odom", "cdr", &msgs, true);
        let got = read_mcap(&p, &opts(None, None)).unwrap();
        assert_eq!(got[0].speed_mps, vec![5.0; 3]);
        assert_eq!((got[0].vehicle_id.as_str(), got[0].trip_id.as_str()), ("veh", "tr"));
        let x = read_mcap(&p, &opts(Some("/odom"), Some("twist.twist.linear.y"))).unwrap();
        assert_eq!(x[0].speed_mps, vec![4.0; 3]);
        let hs = read_mcap(&p, &McapOptions { time_source: TimeSource::HeaderStamp, ..opts(None, None) }).unwrap();
        assert_eq!(hs[0].ts_us, vec![0, 1_000_000, 2_000_000]);

        // ROS 2 Float32 serialised by the `cdr` crate.
        #[derive(serde::Serialize)]
        struct F32 {
            data: f32,
        }
        let p = dir.join("f32.mcap");
        let msgs: Vec<(i64, Vec<u8>)> = (0..4).map(|i| (i64::from(i) * 50_000, cdr::serialize::<_, _, cdr::CdrLe>(&F32 { data: 2.5 * i as f32 }, cdr::Infinite).unwrap())).collect();
        write_custom(&p, ("std_msgs/msg/Float32", "ros2msg", b"float32 data"), "/speed", "cdr", &msgs, false);
        assert_eq!(read_mcap(&p, &opts(None, None)).unwrap()[0].speed_mps, vec![0.0, 2.5, 5.0, 7.5]);

        // ROS 1 Twist and TwistStamped (packed little endian).
        let p = dir.join("twist1.mcap");
        let msgs: Vec<(i64, Vec<u8>)> = (0..2)
            .map(|i| {
                let mut b = Vec::new();
                for x in [6.0f64, 8.0, 0.0, 0.0, 0.0, 1.0] {
                    b.extend(x.to_le_bytes());
                }
                (i * 1000, b)
            })
            .collect();
        write_custom(&p, ("geometry_msgs/Twist", "ros1msg", b"Vector3 linear\nVector3 angular\n"), "/cmd", "ros1", &msgs, false);
        assert_eq!(read_mcap(&p, &opts(None, None)).unwrap()[0].speed_mps, vec![10.0, 10.0]);
        let p = dir.join("twiststamped1.mcap");
        let msgs: Vec<(i64, Vec<u8>)> = (0..2)
            .map(|i| {
                let mut b = Vec::new();
                b.extend(1u32.to_le_bytes());
                b.extend(((i + 10) as u32).to_le_bytes());
                b.extend(500_000_000u32.to_le_bytes());
                b.extend(3u32.to_le_bytes());
                b.extend(b"map");
                for x in [0.0f64, 0.0, 2.0, 0.0, 0.0, 1.0] {
                    b.extend(x.to_le_bytes());
                }
                (i * 1000, b)
            })
            .collect();
        write_custom(&p, ("geometry_msgs/TwistStamped", "ros1msg", b"Header header\ngeometry_msgs/Twist twist\n"), "/tw", "ros1", &msgs, false);
        let hs = read_mcap(&p, &McapOptions { time_source: TimeSource::HeaderStamp, ..opts(None, None) }).unwrap();
        assert_eq!(hs[0].speed_mps, vec![2.0, 2.0]);
        assert_eq!(hs[0].ts_us, vec![10_500_000, 11_500_000]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn foreign_ros1_recording_without_speed_topic_lists_its_topics() {
        let r = reason(read_mcap(&foreign("compressed.mcap"), &opts(None, None)).unwrap_err());
        assert!(r.contains("no speed topic") && r.contains("/diagnostics") && r.contains("/tf") && r.contains("ros1msg"), "{r}");
        let r = reason(read_mcap(&foreign("compressed.mcap"), &opts(Some("/speed"), None)).unwrap_err());
        assert!(r.contains("no topic `/speed`") && r.contains("/diagnostics"), "{r}");
        let txt = inspect_mcap(&foreign("compressed.mcap")).unwrap();
        assert!(txt.contains("/diagnostics") && txt.contains("messages") && txt.contains("Hz"), "{txt}");
    }

    #[test]
    fn foreign_chunk_not_closed_is_a_clear_error() {
        let r = reason(read_mcap(&foreign("chunk_not_closed.mcap"), &opts(None, None)).unwrap_err());
        assert!(r.contains("truncated") || r.contains("corrupt"), "{r}");
        assert!(inspect_mcap(&foreign("chunk_not_closed.mcap")).is_err());
    }

    #[test]
    fn truncated_and_corrupt_files() {
        let dir = tmp("damage");
        let t = trace();
        // Unchunked: cutting the file keeps a prefix of whole messages.
        let p = dir.join("full.mcap");
        write_trace_mcap(&p, &t, McapEncoding::Json, McapLayout { chunked: false, ..McapLayout::default() }).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let cut = dir.join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
        let r = reason(read_mcap(&cut, &opts(None, None)).unwrap_err());
        assert!(r.contains("truncated") && r.contains("rejected") && r.contains("speed samples"), "{r}");
        let kept = read_mcap_with(&cut, &opts(None, None), true).unwrap();
        let n = kept[0].ts_us.len();
        assert!(n > 100 && n < t.ts_us.len(), "{n}");
        assert_eq!(kept[0].ts_us[..], t.ts_us[..n]);
        assert_eq!(kept[0].speed_mps[..], t.speed_mps[..n]);
        // Chunked: a flipped byte inside a message in the (uncompressed) chunk fails the CRC.
        write_trace_mcap(&p, &t, McapEncoding::Json, McapLayout { compression: McapCompression::None, ..McapLayout::default() }).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        let hits: Vec<usize> = bytes.windows(13).enumerate().filter(|(_, w)| w == b"{\"speed_mps\":").map(|(i, _)| i).collect();
        assert!(hits.len() > 400);
        bytes[hits[300] + 14] ^= 0x01;
        std::fs::write(&cut, &bytes).unwrap();
        let r = reason(read_mcap(&cut, &opts(None, None)).unwrap_err());
        assert!(r.contains("corrupt") || r.contains("truncated"), "{r}");
        // Every prefix length of a small file: an error or a prefix, never a panic.
        let small = Trace { ts_us: t.ts_us[..20].to_vec(), speed_mps: t.speed_mps[..20].to_vec(), ..t.clone() };
        write_trace_mcap(&p, &small, McapEncoding::Cdr, McapLayout::default()).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        for len in 0..bytes.len() {
            std::fs::write(&cut, &bytes[..len]).unwrap();
            assert!(read_mcap(&cut, &opts(None, None)).is_err(), "prefix {len} accepted");
            let _ = inspect_mcap(&cut);
        }
        std::fs::write(&cut, b"").unwrap();
        assert!(reason(read_mcap(&cut, &opts(None, None)).unwrap_err()).contains("empty"));
        std::fs::write(&cut, b"not an mcap file at all").unwrap();
        assert!(reason(read_mcap(&cut, &opts(None, None)).unwrap_err()).contains("magic"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_field_encoding_and_ambiguity_are_explained() {
        let dir = tmp("bad");
        let p = dir.join("t.mcap");
        write_trace_mcap(&p, &trace(), McapEncoding::Cdr, McapLayout::default()).unwrap();
        let r = reason(read_mcap(&p, &opts(None, Some("twist.linear.w"))).unwrap_err());
        assert!(r.contains("field `twist.linear.w` not found") && r.contains("twist.linear") && r.contains("TwistStamped"), "{r}");
        let r = reason(read_mcap(&p, &opts(None, Some("header.frame_id"))).unwrap_err());
        assert!(r.contains("is not a number"), "{r}");
        // Unsupported message encoding.
        write_custom(&p, ("Speed", "flatbuffer", b"x"), "/speed", "flatbuffer", &[(0, vec![1, 2, 3])], false);
        let r = reason(read_mcap(&p, &opts(Some("/speed"), None)).unwrap_err());
        assert!(r.contains("`flatbuffer` is not supported"), "{r}");
        // A bad JSON payload names the topic and message.
        write_custom(&p, ("corridor.VehicleSpeed", "jsonschema", b"{\"speed_mps\":{}}"), "/speed", "json", &[(0, b"{\"speed_mps\":1}".to_vec()), (1, b"{oops".to_vec())], false);
        let r = reason(read_mcap(&p, &opts(None, None)).unwrap_err());
        assert!(r.contains("bad JSON") && r.contains("/speed") && r.contains("#1"), "{r}");
        // Two speed topics without --topic.
        let f = std::fs::File::create(&p).unwrap();
        let mut w = mcap::Writer::new(std::io::BufWriter::new(f)).unwrap();
        let sid = w.add_schema("std_msgs/Float64", "ros1msg", b"float64 data").unwrap();
        for topic in ["/a", "/b"] {
            let ch = w.add_channel(sid, topic, "ros1", &BTreeMap::new()).unwrap();
            let h = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 1, publish_time: 1 };
            w.write_to_known_channel(&h, &1.0f64.to_le_bytes()).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let r = reason(read_mcap(&p, &opts(None, None)).unwrap_err());
        assert!(r.contains("several speed topics") && r.contains("/a") && r.contains("/b"), "{r}");
        assert_eq!(read_mcap(&p, &opts(Some("/b"), None)).unwrap()[0].speed_mps, vec![1.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
