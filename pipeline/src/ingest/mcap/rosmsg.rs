//! ROS message definitions (`ros2msg`, `ros1msg` schema text) and a schema-driven decoder for
//! ROS 2 CDR and ROS 1 serialisation.
//!
//! The decoder is hand-written instead of using the `cdr` crate because the crate needs a serde
//! struct per message type at compile time, whereas MCAP carries the message definition at run
//! time: parsing it lets any field path of any ROS message be read (`twist.linear.x`,
//! `pose.pose.position.z`, …), not only the few types we could mirror as structs. The writer
//! side ([`super::write`]) uses the `cdr` crate, so tests cross-check two independent
//! implementations.
//!
//! Wire rules implemented:
//! - **ROS 2 CDR** (XCDR1, encapsulation `00 01` little endian / `00 00` big endian): every
//!   primitive is aligned to its own size (8 at most) *relative to the first byte after the
//!   4-byte encapsulation header*; strings are a `uint32` length including the NUL terminator,
//!   then the bytes; sequences a `uint32` count, then the elements; fixed arrays have no count;
//!   nested messages add no padding of their own. `PLAIN_CDR2` (`00 07` / `00 06`) is the same
//!   with alignment capped at 4. Other encapsulations (parameter lists, delimited) are refused.
//! - **ROS 1**: little endian, packed (no alignment); strings and variable arrays are a
//!   `uint32` length then the data (no NUL); `time`/`duration` are two 32-bit integers
//!   (`secs`, `nsecs`); `Header` means `std_msgs/Header` (`seq`, `stamp`, `frame_id`).
//!
//! Definitions missing from a schema (some writers embed only the top-level type) fall back to
//! the built-in definitions of `std_msgs/Header`, `builtin_interfaces/Time|Duration`,
//! `std_msgs/Float32|Float64`, `geometry_msgs/Vector3|Point|Quaternion|Pose|Twist|TwistStamped|
//! PoseWithCovariance|TwistWithCovariance` and `nav_msgs/Odometry`.

use super::value::Val;
use std::collections::HashMap;

/// ROS dialect of a definition and its wire format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// ROS 1 (`ros1msg` schema, `ros1` messages).
    Ros1,
    /// ROS 2 (`ros2msg` schema, `cdr` messages).
    Ros2,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Prim {
    Bool,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    /// ROS 1 `time` (uint32 secs, uint32 nsecs).
    Time,
    /// ROS 1 `duration` (int32 secs, int32 nsecs).
    Duration,
}

#[derive(Debug, Clone, PartialEq)]
enum Ty {
    Prim(Prim),
    Str,
    Msg(String),
}

#[derive(Debug, Clone, PartialEq)]
enum Arr {
    One,
    Fixed(usize),
    Var,
}

#[derive(Debug, Clone, PartialEq)]
struct Field {
    name: String,
    ty: Ty,
    arr: Arr,
}

/// A parsed message definition with all the types it depends on.
#[derive(Debug, Clone)]
pub struct MsgSchema {
    root: String,
    defs: HashMap<String, Vec<Field>>,
    dialect: Dialect,
}

/// `pkg/msg/Name` → `pkg/Name`.
fn normalise(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", n] => format!("{pkg}/{n}"),
        _ => name.to_string(),
    }
}

fn builtin(name: &str, dialect: Dialect) -> Option<&'static str> {
    Some(match (name, dialect) {
        ("std_msgs/Header", Dialect::Ros1) => "uint32 seq\ntime stamp\nstring frame_id",
        ("std_msgs/Header", Dialect::Ros2) => "builtin_interfaces/Time stamp\nstring frame_id",
        ("builtin_interfaces/Time", _) => "int32 sec\nuint32 nanosec",
        ("builtin_interfaces/Duration", _) => "int32 sec\nuint32 nanosec",
        ("std_msgs/Float32", _) => "float32 data",
        ("std_msgs/Float64", _) => "float64 data",
        ("geometry_msgs/Vector3", _) | ("geometry_msgs/Point", _) => "float64 x\nfloat64 y\nfloat64 z",
        ("geometry_msgs/Quaternion", _) => "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
        ("geometry_msgs/Pose", _) => "Point position\nQuaternion orientation",
        ("geometry_msgs/Twist", _) => "Vector3 linear\nVector3 angular",
        ("geometry_msgs/TwistStamped", _) => "std_msgs/Header header\nTwist twist",
        ("geometry_msgs/PoseWithCovariance", _) => "Pose pose\nfloat64[36] covariance",
        ("geometry_msgs/TwistWithCovariance", _) => "Twist twist\nfloat64[36] covariance",
        ("nav_msgs/Odometry", _) => {
            "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist"
        }
        _ => return None,
    })
}

fn prim(name: &str, dialect: Dialect) -> Option<Ty> {
    use Prim::*;
    Some(match name {
        "bool" => Ty::Prim(Bool),
        "int8" => Ty::Prim(I8),
        "uint8" | "char" => Ty::Prim(U8),
        "byte" | "octet" => Ty::Prim(if dialect == Dialect::Ros1 { I8 } else { U8 }),
        "int16" => Ty::Prim(I16),
        "uint16" => Ty::Prim(U16),
        "int32" => Ty::Prim(I32),
        "uint32" => Ty::Prim(U32),
        "int64" => Ty::Prim(I64),
        "uint64" => Ty::Prim(U64),
        "float32" => Ty::Prim(F32),
        "float64" => Ty::Prim(F64),
        "string" => Ty::Str,
        "time" if dialect == Dialect::Ros1 => Ty::Prim(Time),
        "duration" if dialect == Dialect::Ros1 => Ty::Prim(Duration),
        _ => return None,
    })
}

/// Parses the fields of one definition section; `pkg` resolves unqualified type names.
fn parse_fields(text: &str, pkg: &str, dialect: Dialect) -> Result<Vec<Field>, String> {
    let mut fields = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut tok = line.split_whitespace();
        let (Some(ty), Some(name)) = (tok.next(), tok.next()) else {
            return Err(format!("cannot parse definition line `{raw}`"));
        };
        // Constants: `int32 FOO=1` (ROS 2) or `int32 FOO = 1` (ROS 1).
        if name.contains('=') || tok.next().is_some_and(|t| t.starts_with('=')) {
            continue;
        }
        let (base, arr) = match ty.find('[') {
            None => (ty, Arr::One),
            Some(i) => {
                let inner = ty[i + 1..].trim_end_matches(']');
                let arr = if inner.is_empty() || inner.starts_with("<=") {
                    Arr::Var
                } else {
                    Arr::Fixed(inner.parse().map_err(|_| format!("bad array size in `{raw}`"))?)
                };
                (&ty[..i], arr)
            }
        };
        // Bounded strings `string<=10` are plain strings on the wire.
        let base = base.split("<=").next().unwrap_or(base);
        let ty = match prim(base, dialect) {
            Some(t) => t,
            None if base == "wstring" => return Err(format!("unsupported field type `wstring` in `{raw}`")),
            None => {
                let full = if base == "Header" {
                    "std_msgs/Header".to_string()
                } else if base.contains('/') {
                    normalise(base)
                } else {
                    format!("{pkg}/{base}")
                };
                Ty::Msg(full)
            }
        };
        fields.push(Field { name: name.to_string(), ty, arr });
    }
    Ok(fields)
}

impl MsgSchema {
    /// Parses a schema record (`name` e.g. `geometry_msgs/msg/TwistStamped`, `data` the
    /// concatenated definitions). Unresolved nested types fall back to the built-ins.
    pub fn parse(name: &str, data: &[u8], dialect: Dialect) -> Result<Self, String> {
        let text = std::str::from_utf8(data).map_err(|_| "schema text is not UTF-8".to_string())?;
        let root = normalise(name);
        let mut sections: Vec<(String, String)> = Vec::new();
        let mut current = (root.clone(), String::new());
        for line in text.lines() {
            let t = line.trim();
            if t.len() >= 3 && t.chars().all(|c| c == '=') {
                sections.push(std::mem::take(&mut current));
                continue;
            }
            if let Some(n) = t.strip_prefix("MSG:") {
                current.0 = normalise(n.trim());
                continue;
            }
            current.1.push_str(line);
            current.1.push('\n');
        }
        sections.push(current);
        let mut defs = HashMap::new();
        for (n, body) in sections {
            if n.is_empty() {
                continue;
            }
            let pkg = n.split('/').next().unwrap_or("").to_string();
            defs.insert(n, parse_fields(&body, &pkg, dialect)?);
        }
        if defs.get(&root).is_none_or(|f| f.is_empty())
            && let Some(b) = builtin(&root, dialect)
        {
            let pkg = root.split('/').next().unwrap_or("").to_string();
            defs.insert(root.clone(), parse_fields(b, &pkg, dialect)?);
        }
        let mut schema = MsgSchema { root, defs, dialect };
        schema.resolve()?;
        Ok(schema)
    }

    /// Adds built-in definitions for referenced types the schema text did not define.
    fn resolve(&mut self) -> Result<(), String> {
        // Every type reachable from the root, defined in the text or not, is visited once.
        let mut seen = std::collections::HashSet::from([self.root.clone()]);
        let mut todo = vec![self.root.clone()];
        while let Some(n) = todo.pop() {
            let Some(fields) = self.defs.get(&n) else {
                let Some(b) = builtin(&n, self.dialect) else {
                    return Err(format!("message type `{n}` is not defined in the schema"));
                };
                let pkg = n.split('/').next().unwrap_or("").to_string();
                let f = parse_fields(b, &pkg, self.dialect)?;
                self.defs.insert(n.clone(), f);
                todo.push(n);
                continue;
            };
            for f in fields.clone() {
                if let Ty::Msg(m) = &f.ty
                    && seen.insert(m.clone())
                {
                    todo.push(m.clone());
                }
            }
        }
        Ok(())
    }

    /// Decodes one serialised message (for ROS 2 including the 4-byte encapsulation header).
    pub fn decode(&self, data: &[u8]) -> Result<Val, String> {
        let mut c = match self.dialect {
            Dialect::Ros1 => Cursor { buf: data, pos: 0, base: 0, le: true, max_align: 1 },
            Dialect::Ros2 => {
                if data.len() < 4 {
                    return Err(format!("CDR message of {} bytes has no encapsulation header", data.len()));
                }
                let (le, max_align) = match (data[0], data[1]) {
                    (0, 0) => (false, 8),
                    (0, 1) => (true, 8),
                    (0, 6) => (false, 4),
                    (0, 7) => (true, 4),
                    (a, b) => return Err(format!("unsupported CDR encapsulation {a:02x} {b:02x} (only plain CDR / CDR2)")),
                };
                Cursor { buf: data, pos: 4, base: 4, le, max_align }
            }
        };
        self.decode_msg(&self.root, &mut c, 0)
    }

    fn decode_msg(&self, name: &str, c: &mut Cursor, depth: usize) -> Result<Val, String> {
        if depth > 32 {
            return Err("message definition nests deeper than 32 levels".into());
        }
        let fields = self.defs.get(name).ok_or_else(|| format!("message type `{name}` is not defined"))?;
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = match f.arr {
                Arr::One => self.decode_one(&f.ty, c, depth)?,
                Arr::Fixed(n) => self.decode_array(&f.ty, n, c, depth)?,
                Arr::Var => {
                    let n = c.u32()? as usize;
                    self.decode_array(&f.ty, n, c, depth)?
                }
            };
            out.push((f.name.clone(), v));
        }
        Ok(Val::Msg(out))
    }

    fn decode_array(&self, ty: &Ty, n: usize, c: &mut Cursor, depth: usize) -> Result<Val, String> {
        if let Ty::Prim(Prim::U8 | Prim::I8) = ty {
            c.take(n)?;
            return Ok(Val::Blob(n));
        }
        if n > c.remaining() {
            return Err(format!("array of {n} elements exceeds the {} bytes left", c.remaining()));
        }
        (0..n).map(|_| self.decode_one(ty, c, depth)).collect::<Result<Vec<_>, _>>().map(Val::List)
    }

    fn decode_one(&self, ty: &Ty, c: &mut Cursor, depth: usize) -> Result<Val, String> {
        Ok(match ty {
            Ty::Prim(p) => c.prim(*p)?,
            Ty::Str => {
                let n = c.u32()? as usize;
                let bytes = c.take(n)?;
                let bytes = if self.dialect == Dialect::Ros2 { bytes.strip_suffix(&[0]).unwrap_or(bytes) } else { bytes };
                Val::Str(String::from_utf8_lossy(bytes).into_owned())
            }
            Ty::Msg(m) => self.decode_msg(m, c, depth + 1)?,
        })
    }
}

struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    base: usize,
    le: bool,
    max_align: usize,
}

impl<'a> Cursor<'a> {
    fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }

    fn align(&mut self, n: usize) {
        let n = n.min(self.max_align);
        if n > 1 {
            let off = self.pos - self.base;
            self.pos = self.base + off.div_ceil(n) * n;
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.remaining() {
            return Err(format!("message ends early: need {n} bytes at offset {}, {} left", self.pos, self.remaining()));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self) -> Result<[u8; N], String> {
        self.align(N);
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        if !self.le {
            a.reverse();
        }
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.fixed::<4>().map(u32::from_le_bytes)
    }

    fn prim(&mut self, p: Prim) -> Result<Val, String> {
        use Prim::*;
        Ok(match p {
            Bool => Val::Bool(self.fixed::<1>()?[0] != 0),
            I8 => Val::Num(f64::from(self.fixed::<1>()?[0] as i8)),
            U8 => Val::Num(f64::from(self.fixed::<1>()?[0])),
            I16 => Val::Num(f64::from(i16::from_le_bytes(self.fixed()?))),
            U16 => Val::Num(f64::from(u16::from_le_bytes(self.fixed()?))),
            I32 => Val::Num(f64::from(i32::from_le_bytes(self.fixed()?))),
            U32 => Val::Num(f64::from(u32::from_le_bytes(self.fixed()?))),
            I64 => Val::Num(i64::from_le_bytes(self.fixed()?) as f64),
            U64 => Val::Num(u64::from_le_bytes(self.fixed()?) as f64),
            F32 => Val::Num(f64::from(f32::from_le_bytes(self.fixed()?))),
            F64 => Val::Num(f64::from_le_bytes(self.fixed()?)),
            Time => {
                let s = u32::from_le_bytes(self.fixed()?);
                let ns = u32::from_le_bytes(self.fixed()?);
                Val::Msg(vec![("secs".into(), Val::Num(f64::from(s))), ("nsecs".into(), Val::Num(f64::from(ns)))])
            }
            Duration => {
                let s = i32::from_le_bytes(self.fixed()?);
                let ns = i32::from_le_bytes(self.fixed()?);
                Val::Msg(vec![("secs".into(), Val::Num(f64::from(s))), ("nsecs".into(), Val::Num(f64::from(ns)))])
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ROS 1 Odometry, written byte by byte from the wire rules (packed little endian).
    fn ros1_odometry(stamp: (u32, u32), vx: f64, vy: f64) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend(7u32.to_le_bytes()); // seq
        b.extend(stamp.0.to_le_bytes());
        b.extend(stamp.1.to_le_bytes());
        for s in ["odom", "base_link"] {
            b.extend((s.len() as u32).to_le_bytes());
            b.extend(s.as_bytes());
        }
        for x in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            b.extend(x.to_le_bytes()); // pose
        }
        for _ in 0..36 {
            b.extend(0.5f64.to_le_bytes());
        }
        for x in [vx, vy, 0.0, 0.0, 0.0, 0.1] {
            b.extend(x.to_le_bytes()); // twist
        }
        for _ in 0..36 {
            b.extend(0.25f64.to_le_bytes());
        }
        b
    }

    #[test]
    fn ros1_odometry_from_builtin_definition() {
        let s = MsgSchema::parse("nav_msgs/Odometry", b"", Dialect::Ros1).unwrap();
        let v = s.decode(&ros1_odometry((100, 250_000_000), 3.0, 4.0)).unwrap();
        assert_eq!(v.path("twist.twist.linear").and_then(Val::speed), Some(5.0));
        assert_eq!(v.path("header.stamp").and_then(Val::stamp_us), Some(100_250_000));
        assert_eq!(v.path("child_frame_id"), Some(&Val::Str("base_link".into())));
        assert_eq!(v.path("pose.covariance.35").and_then(Val::num), Some(0.5));
        assert_eq!(v.path("twist.twist.angular.z").and_then(Val::num), Some(0.1));
        // Truncated payload: a clear error, no panic.
        let bytes = ros1_odometry((1, 0), 1.0, 0.0);
        assert!(s.decode(&bytes[..bytes.len() - 3]).unwrap_err().contains("ends early"));
    }

    /// ROS 2 CDR with alignment: after `int32 sec, uint32 nanosec, string "a"` (4+4+4+2 = 14
    /// bytes after the header) the float64 must start at offset 16 of the body.
    #[test]
    fn cdr_alignment_is_relative_to_the_encapsulation_header() {
        let text = "std_msgs/Header header\nfloat64 data\n================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
        let s = MsgSchema::parse("my_pkg/msg/Stamped", text.as_bytes(), Dialect::Ros2).unwrap();
        let mut b = vec![0u8, 1, 0, 0];
        b.extend(5i32.to_le_bytes());
        b.extend(7u32.to_le_bytes());
        b.extend(2u32.to_le_bytes());
        b.extend(b"a\0");
        b.extend([0u8, 0]); // padding to 16
        b.extend(12.5f64.to_le_bytes());
        let v = s.decode(&b).unwrap();
        assert_eq!(v.path("data").and_then(Val::num), Some(12.5));
        assert_eq!(v.path("header.frame_id"), Some(&Val::Str("a".into())));
        assert_eq!(v.path("header.stamp").and_then(Val::stamp_us), Some(5_000_000));
        // Big endian variant.
        let mut be = vec![0u8, 0, 0, 0];
        be.extend(5i32.to_be_bytes());
        be.extend(7u32.to_be_bytes());
        be.extend(2u32.to_be_bytes());
        be.extend(b"a\0\0\0");
        be.extend(12.5f64.to_be_bytes());
        assert_eq!(s.decode(&be).unwrap(), v);
        // Parameter-list encapsulation is refused with its id.
        assert!(s.decode(&[0, 3, 0, 0]).unwrap_err().contains("00 03"));
    }

    #[test]
    fn definitions_with_constants_comments_arrays_and_defaults() {
        let text = "# comment\nint32 FOO=1\nuint8 BAR = 2\nfloat64[] xs # trailing\nstring<=8 name \"dflt\"\nint16[2] pair\nbool flag\n";
        let s = MsgSchema::parse("p/msg/T", text.as_bytes(), Dialect::Ros2).unwrap();
        let mut b = vec![0u8, 1, 0, 0];
        b.extend(2u32.to_le_bytes());
        b.extend([0u8; 4]); // align 8
        b.extend(1.5f64.to_le_bytes());
        b.extend(2.5f64.to_le_bytes());
        b.extend(3u32.to_le_bytes());
        b.extend(b"ab\0");
        b.push(0); // align 2
        b.extend(3i16.to_le_bytes());
        b.extend((-4i16).to_le_bytes());
        b.push(1);
        let v = s.decode(&b).unwrap();
        assert_eq!(v.path("xs.1").and_then(Val::num), Some(2.5));
        assert_eq!(v.path("name"), Some(&Val::Str("ab".into())));
        assert_eq!(v.path("pair.1").and_then(Val::num), Some(-4.0));
        assert_eq!(v.path("flag"), Some(&Val::Bool(true)));
        assert!(v.path("FOO").is_none());
        // A huge declared array length is an error, not an allocation.
        let mut bad = vec![0u8, 1, 0, 0];
        bad.extend(u32::MAX.to_le_bytes());
        assert!(s.decode(&bad).is_err());
    }

    #[test]
    fn unknown_nested_type_is_reported() {
        let e = MsgSchema::parse("p/Q", b"other_pkg/Thing t", Dialect::Ros1).unwrap_err();
        assert!(e.contains("other_pkg/Thing"), "{e}");
    }
}
