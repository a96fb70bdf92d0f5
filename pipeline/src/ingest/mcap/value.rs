//! A small dynamic value tree that every message encoding (JSON, protobuf, ROS 2 CDR, ROS 1) is
//! decoded into, so field paths, the "natural speed" of a message and its header stamp are
//! resolved by one piece of code for all encodings.

/// One decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Val {
    /// Any number (integers are converted to `f64`; speeds and stamps fit).
    Num(f64),
    /// Boolean.
    Bool(bool),
    /// String.
    Str(String),
    /// A byte blob (`uint8[]`, protobuf `bytes`), kept only as its length.
    Blob(usize),
    /// A (nested) message: fields in declaration order.
    Msg(Vec<(String, Val)>),
    /// An array / repeated field.
    List(Vec<Val>),
    /// JSON null / absent.
    Null,
}

impl Val {
    /// The field `name` of a message (or element `name` of a list when `name` is an index).
    pub fn child(&self, name: &str) -> Option<&Val> {
        match self {
            Val::Msg(fields) => fields.iter().find(|(n, _)| n == name).map(|(_, v)| v),
            Val::List(items) => name.parse::<usize>().ok().and_then(|i| items.get(i)),
            _ => None,
        }
    }

    /// Follows a dotted path (`twist.linear.x`, `covariance.3`).
    pub fn path(&self, path: &str) -> Option<&Val> {
        path.split('.').filter(|p| !p.is_empty()).try_fold(self, |v, p| v.child(p))
    }

    /// The number, if this is one.
    pub fn num(&self) -> Option<f64> {
        match self {
            Val::Num(x) => Some(*x),
            _ => None,
        }
    }

    /// Euclidean norm of a vector message with numeric `x`, `y`, `z` (geometry_msgs/Vector3).
    pub fn vector3_norm(&self) -> Option<f64> {
        let x = self.child("x")?.num()?;
        let y = self.child("y")?.num()?;
        let z = self.child("z")?.num()?;
        Some((x * x + y * y + z * z).sqrt())
    }

    /// Speed value of this node: a number, or the norm of a Vector3-like message.
    pub fn speed(&self) -> Option<f64> {
        self.num().or_else(|| self.vector3_norm())
    }

    /// A time stamp node as µs since the epoch: a `{sec|secs|seconds, nanosec|nsecs|nanos}`
    /// message (ROS 2 `builtin_interfaces/Time`, ROS 1 `time`, `google.protobuf.Timestamp`) or a
    /// number of seconds.
    pub fn stamp_us(&self) -> Option<i64> {
        if let Some(s) = self.num() {
            return Some((s * 1e6).round() as i64);
        }
        let sec = ["sec", "secs", "seconds"].iter().find_map(|k| self.child(k)?.num())?;
        let nsec = ["nanosec", "nsecs", "nanos"].iter().find_map(|k| self.child(k)?.num()).unwrap_or(0.0);
        Some(sec as i64 * 1_000_000 + (nsec as i64).div_euclid(1000))
    }

    /// Field names of a message (for error messages), with one level of nesting (`a.b`).
    pub fn field_names(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Val::Msg(fields) = self {
            for (n, v) in fields {
                match v {
                    Val::Msg(inner) if !inner.is_empty() => {
                        for (m, _) in inner {
                            out.push(format!("{n}.{m}"));
                        }
                    }
                    _ => out.push(n.clone()),
                }
            }
        }
        out
    }
}

/// Converts a JSON value.
pub fn from_json(v: &serde_json::Value) -> Val {
    use serde_json::Value as J;
    match v {
        J::Null => Val::Null,
        J::Bool(b) => Val::Bool(*b),
        J::Number(n) => n.as_f64().map(Val::Num).unwrap_or(Val::Null),
        J::String(s) => Val::Str(s.clone()),
        J::Array(a) => Val::List(a.iter().map(from_json).collect()),
        J::Object(o) => Val::Msg(o.iter().map(|(k, v)| (k.clone(), from_json(v))).collect()),
    }
}

/// Converts a decoded protobuf message; unset proto3 scalars read as their default (0).
pub fn from_protobuf(m: &prost_reflect::DynamicMessage) -> Val {
    use prost_reflect::ReflectMessage;
    Val::Msg(m.descriptor().fields().map(|fd| (fd.name().to_string(), from_pb_value(&m.get_field(&fd)))).collect())
}

fn from_pb_value(v: &prost_reflect::Value) -> Val {
    use prost_reflect::Value as P;
    match v {
        P::Bool(b) => Val::Bool(*b),
        P::I32(x) => Val::Num(f64::from(*x)),
        P::I64(x) => Val::Num(*x as f64),
        P::U32(x) => Val::Num(f64::from(*x)),
        P::U64(x) => Val::Num(*x as f64),
        P::F32(x) => Val::Num(f64::from(*x)),
        P::F64(x) => Val::Num(*x),
        P::String(s) => Val::Str(s.clone()),
        P::Bytes(b) => Val::Blob(b.len()),
        P::EnumNumber(x) => Val::Num(f64::from(*x)),
        P::Message(m) => from_protobuf(m),
        P::List(l) => Val::List(l.iter().map(from_pb_value).collect()),
        P::Map(_) => Val::Null,
    }
}

/// Paths tried, in order, when no field is given: the message's natural speed.
pub const NATURAL_SPEED_PATHS: [&str; 5] = ["speed_mps", "data", "twist.twist.linear", "twist.linear", "linear"];

/// The natural speed of a message: `speed_mps`, `data` (std_msgs/Float32|Float64), or the norm of
/// `twist.twist.linear` (nav_msgs/Odometry), `twist.linear` (TwistStamped), `linear` (Twist).
pub fn natural_speed(msg: &Val) -> Option<f64> {
    NATURAL_SPEED_PATHS.iter().find_map(|p| msg.path(p)?.speed())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_norms_and_stamps() {
        let v = from_json(&serde_json::json!({
            "header": {"stamp": {"sec": 10, "nanosec": 500_000_000}},
            "twist": {"linear": {"x": 3.0, "y": 4.0, "z": 0.0}},
            "cov": [1.0, 2.5]
        }));
        assert_eq!(v.path("twist.linear.x").and_then(Val::num), Some(3.0));
        assert_eq!(v.path("twist.linear").and_then(Val::speed), Some(5.0));
        assert_eq!(v.path("cov.1").and_then(Val::num), Some(2.5));
        assert_eq!(v.path("header.stamp").and_then(Val::stamp_us), Some(10_500_000));
        assert_eq!(natural_speed(&v), Some(5.0));
        assert!(v.path("twist.angular").is_none());
        let mut names = v.field_names();
        names.sort();
        assert_eq!(names, vec!["cov", "header.stamp", "twist.linear"]);
    }
}
