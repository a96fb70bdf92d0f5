//! MCAP fleet logs: speed from a topic and a field path, for `json`, `protobuf`, ROS 2 `cdr`
//! and ROS 1 message encodings.
//!
//! OWNER: mcap helper. Pinned contract: [`McapOptions`], [`read_mcap`], [`inspect_mcap`].

use super::Trace;
use std::path::Path;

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

/// Reads every trip's speed samples from one MCAP file. Errors name the file and the reason
/// (a missing topic lists the file's topics and schemas).
pub fn read_mcap(_path: &Path, _opts: &McapOptions) -> crate::Result<Vec<Trace>> {
    todo!("mcap helper")
}

/// Human-readable description of an MCAP file (topics, schemas, encodings, message counts,
/// duration, rate) for `corridor inspect`.
pub fn inspect_mcap(_path: &Path) -> crate::Result<String> {
    todo!("mcap helper")
}
