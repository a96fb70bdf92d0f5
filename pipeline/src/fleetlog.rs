//! Writing fleet logs (the `fleet_log` table of `corridor-schemas`) in every supported format:
//! Parquet through [`crate::io::write_parquet`], MCAP through [`crate::ingest::mcap::write`].
//! Used by `corridor convert` (real traces → sample-data fleet logs) and `corridor synth-fleet`.

use crate::ingest::Trace;
use crate::ingest::mcap::write::{McapEncoding, McapLayout, write_trace_mcap};
use crate::{Error, Result};
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Output format of a fleet log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FleetFormat {
    /// Parquet with columns vehicle_id, trip_id, ts_us, speed_mps.
    Parquet,
    /// MCAP, JSON messages `{"speed_mps": …}` on `/vehicle/speed`.
    McapJson,
    /// MCAP, protobuf `corridor.VehicleSpeed.speed_mps` on `/vehicle/speed`.
    McapProtobuf,
    /// MCAP, ROS 2 CDR `geometry_msgs/msg/TwistStamped` on `/vehicle/twist` (`twist.linear.x`).
    McapCdr,
    /// MCAP, ROS 1 `std_msgs/Float64` on `/vehicle/speed` (`data`).
    McapRos1,
}

impl FleetFormat {
    /// The MCAP encoding, `None` for Parquet.
    pub fn mcap(self) -> Option<McapEncoding> {
        match self {
            FleetFormat::Parquet => None,
            FleetFormat::McapJson => Some(McapEncoding::Json),
            FleetFormat::McapProtobuf => Some(McapEncoding::Protobuf),
            FleetFormat::McapCdr => Some(McapEncoding::Cdr),
            FleetFormat::McapRos1 => Some(McapEncoding::Ros1),
        }
    }
    /// File extension.
    pub fn extension(self) -> &'static str {
        if self == FleetFormat::Parquet { "parquet" } else { "mcap" }
    }
}

/// The fleet-log DataFrame of some traces (rows in trace order).
pub fn traces_frame(traces: &[Trace]) -> Result<DataFrame> {
    let n: usize = traces.iter().map(|t| t.ts_us.len()).sum();
    let (mut veh, mut trip, mut ts, mut v) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for t in traces {
        if t.ts_us.len() != t.speed_mps.len() {
            return Err(Error::Other(format!("trace {}/{}: {} times but {} speeds", t.vehicle_id, t.trip_id, t.ts_us.len(), t.speed_mps.len())));
        }
        veh.extend(std::iter::repeat_n(t.vehicle_id.as_str(), t.ts_us.len()));
        trip.extend(std::iter::repeat_n(t.trip_id.as_str(), t.ts_us.len()));
        ts.extend_from_slice(&t.ts_us);
        v.extend_from_slice(&t.speed_mps);
    }
    df!("vehicle_id" => veh, "trip_id" => trip, "ts_us" => ts, "speed_mps" => v).map_err(|e| Error::Other(format!("fleet log frame: {e}")))
}

/// Parquet key-value metadata of a fleet log written by `command` with `settings`.
pub fn metadata(settings: &impl serde::Serialize) -> BTreeMap<String, String> {
    let fl = &corridor_schemas::FLEET_LOG;
    BTreeMap::from([
        (corridor_schemas::META_SETTINGS.to_string(), serde_json::to_string(settings).unwrap_or_default()),
        (corridor_schemas::META_SCHEMA.to_string(), format!("{}/{}", fl.name, fl.version)),
        (corridor_schemas::META_TOOL_VERSION.to_string(), env!("CARGO_PKG_VERSION").to_string()),
    ])
}

/// Writes traces as one Parquet file (all traces) or, for MCAP, requires exactly one trace per
/// file (MCAP fleet logs are one trip per file). Atomic.
pub fn write_traces(path: &Path, traces: &[Trace], format: FleetFormat, layout: McapLayout, settings: &impl serde::Serialize) -> Result<()> {
    match format.mcap() {
        None => crate::io::write_parquet(path, &mut traces_frame(traces)?, &metadata(settings)),
        Some(enc) => match traces {
            [t] => write_trace_mcap(path, t, enc, layout),
            _ => Err(Error::Other(format!("{}: an MCAP fleet log holds one trip, got {}", path.display(), traces.len()))),
        },
    }
}
