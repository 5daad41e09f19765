//! The ROS 2 messages of the protocol and their CDR encoding (see [`crate::cdr`]): plain structs, nothing
//! here knows about zenoh. The full messages (`JointState`, `PoseStamped`, `TwistStamped`) for tools and
//! tests, and allocation-free codecs of the same bytes for the nodes' hot path ([`Joints7`], [`decode_pose`],
//! [`encode_pose`], ...). The JSON diagnostics are `tspvc_record::DiagnosticsMsg`.
//!
//! | type | fields |
//! |---|---|
//! | `builtin_interfaces/msg/Time` | `int32 sec`, `uint32 nanosec` |
//! | `std_msgs/msg/Header` | `Time stamp`, `string frame_id` |
//! | `sensor_msgs/msg/JointState` | `Header header`, `string[] name`, `float64[] position`, `float64[] velocity`, `float64[] effort` |
//! | `geometry_msgs/msg/PoseStamped` | `Header header`, `Pose pose {Point position {x,y,z}, Quaternion orientation {x,y,z,w}}` |
//! | `geometry_msgs/msg/TwistStamped` | `Header header`, `Twist twist {Vector3 linear, Vector3 angular}` |

use crate::cdr::{CdrError, CdrReader, CdrWriter};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use tspvc_controller::geometry::xyzw;
use tspvc_controller::model::NJ;

/// `builtin_interfaces/msg/Time`.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds (clamped to the range of `int32` seconds).
    pub fn from_ns(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Time {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }

    /// Simulated time (s) rounded to the nanosecond.
    pub fn from_secs(t: f64) -> Time {
        Time::from_ns(secs_to_ns(t))
    }

    pub fn ns(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

/// Seconds to nanoseconds, rounded (non-finite: 0).
pub fn secs_to_ns(t: f64) -> i64 {
    if t.is_finite() {
        (t * 1e9).round() as i64
    } else {
        0
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `geometry_msgs/msg/PoseStamped`; the orientation is (x, y, z, w).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PoseStamped {
    pub header: Header,
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

/// `geometry_msgs/msg/TwistStamped`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwistStamped {
    pub header: Header,
    pub linear: [f64; 3],
    pub angular: [f64; 3],
}

/// The ROS 2 type names.
pub const TYPE_JOINT_STATE: &str = "sensor_msgs/msg/JointState";
pub const TYPE_POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
pub const TYPE_TWIST_STAMPED: &str = "geometry_msgs/msg/TwistStamped";

const MSGDEF_SEPARATOR: &str =
    "================================================================================\n";
const MSGDEF_HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const MSGDEF_TIME: &str = "int32 sec\nuint32 nanosec\n";

/// The ROS 2 `.msg` definition of a type with its dependencies, in the concatenated form that rosbag2
/// writes into MCAP `ros2msg` schemas; `None` for other types.
pub fn ros2msg_definition(type_name: &str) -> Option<String> {
    let dep = |name: &str, text: &str| format!("{MSGDEF_SEPARATOR}MSG: {name}\n{text}");
    let header_deps =
        dep("std_msgs/Header", MSGDEF_HEADER) + &dep("builtin_interfaces/Time", MSGDEF_TIME);
    let text = match type_name {
        TYPE_JOINT_STATE => format!(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{header_deps}"
        ),
        TYPE_POSE_STAMPED => format!(
            "std_msgs/Header header\ngeometry_msgs/Pose pose\n{header_deps}{}{}{}",
            dep("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"),
            dep("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
            dep("geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"),
        ),
        TYPE_TWIST_STAMPED => format!(
            "std_msgs/Header header\ngeometry_msgs/Twist twist\n{header_deps}{}{}",
            dep("geometry_msgs/Twist", "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"),
            dep("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
        ),
        _ => return None,
    };
    Some(text)
}

/// Starts a message with its `std_msgs/msg/Header`.
fn write_header(w: &mut CdrWriter, stamp: Time, frame_id: &str) {
    w.reset();
    w.i32(stamp.sec);
    w.u32(stamp.nanosec);
    w.string(frame_id);
}

/// The stamp and the (borrowed) frame id of a `std_msgs/msg/Header`.
fn read_header<'a>(r: &mut CdrReader<'a>) -> Result<(Time, &'a str), CdrError> {
    let stamp = Time {
        sec: r.i32("header.stamp.sec")?,
        nanosec: r.u32("header.stamp.nanosec")?,
    };
    Ok((stamp, r.str("header.frame_id")?))
}

impl JointState {
    pub fn encode_into(&self, w: &mut CdrWriter) {
        write_header(w, self.header.stamp, &self.header.frame_id);
        w.strings(&self.name);
        w.f64_seq(&self.position);
        w.f64_seq(&self.velocity);
        w.f64_seq(&self.effort);
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.encode_into(&mut w);
        w.into_bytes()
    }

    pub fn decode(data: &[u8]) -> Result<JointState, CdrError> {
        let mut r = CdrReader::new(data)?;
        let (stamp, frame) = read_header(&mut r)?;
        let m = JointState {
            header: Header {
                stamp,
                frame_id: frame.to_owned(),
            },
            name: r.strings("name")?,
            position: r.f64_seq("position")?,
            velocity: r.f64_seq("velocity")?,
            effort: r.f64_seq("effort")?,
        };
        r.finish()?;
        Ok(m)
    }
}

/// Writes a header and `N` float64 (PoseStamped: position and orientation, 3 + 4; TwistStamped: 3 + 3).
fn encode_stamped<const N: usize>(w: &mut CdrWriter, stamp: Time, frame_id: &str, v: &[f64; N]) {
    write_header(w, stamp, frame_id);
    for x in v {
        w.f64(*x);
    }
}

/// Reads a header and `N` float64; the frame id is borrowed from the message (no allocation).
fn decode_stamped<'a, const N: usize>(
    data: &'a [u8],
    what: &'static str,
) -> Result<(Time, &'a str, [f64; N]), CdrError> {
    let mut r = CdrReader::new(data)?;
    let (stamp, frame) = read_header(&mut r)?;
    let mut v = [0.0; N];
    for x in &mut v {
        *x = r.f64(what)?;
    }
    r.finish()?;
    Ok((stamp, frame, v))
}

fn split<const A: usize, const B: usize, const N: usize>(v: &[f64; N]) -> ([f64; A], [f64; B]) {
    (
        std::array::from_fn(|i| v[i]),
        std::array::from_fn(|i| v[A + i]),
    )
}

impl PoseStamped {
    pub fn encode_into(&self, w: &mut CdrWriter) {
        let [x, y, z] = self.position;
        let [qx, qy, qz, qw] = self.orientation;
        encode_stamped(
            w,
            self.header.stamp,
            &self.header.frame_id,
            &[x, y, z, qx, qy, qz, qw],
        );
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.encode_into(&mut w);
        w.into_bytes()
    }

    pub fn decode(data: &[u8]) -> Result<PoseStamped, CdrError> {
        let (stamp, frame, v) = decode_stamped::<7>(data, "pose")?;
        let (position, orientation) = split::<3, 4, 7>(&v);
        Ok(PoseStamped {
            header: Header {
                stamp,
                frame_id: frame.to_owned(),
            },
            position,
            orientation,
        })
    }

    /// The pose of a position and rotation matrix, with the quaternion's w ≥ 0.
    pub fn from_matrix(header: Header, p: &Vector3<f64>, r: &Matrix3<f64>) -> PoseStamped {
        PoseStamped {
            header,
            position: [p.x, p.y, p.z],
            orientation: xyzw(r),
        }
    }

    /// The rotation matrix of the (normalised) orientation; `None` for a zero or non-finite quaternion.
    pub fn rotation(&self) -> Option<Matrix3<f64>> {
        let [x, y, z, w] = self.orientation;
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !(n.is_finite() && n > 1e-9) {
            return None;
        }
        Some(
            UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .into_inner(),
        )
    }
}

impl TwistStamped {
    pub fn encode_into(&self, w: &mut CdrWriter) {
        let [vx, vy, vz] = self.linear;
        let [wx, wy, wz] = self.angular;
        encode_stamped(
            w,
            self.header.stamp,
            &self.header.frame_id,
            &[vx, vy, vz, wx, wy, wz],
        );
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.encode_into(&mut w);
        w.into_bytes()
    }

    pub fn decode(data: &[u8]) -> Result<TwistStamped, CdrError> {
        let (stamp, frame, v) = decode_stamped::<6>(data, "twist")?;
        let (linear, angular) = split::<3, 3, 6>(&v);
        Ok(TwistStamped {
            header: Header {
                stamp,
                frame_id: frame.to_owned(),
            },
            linear,
            angular,
        })
    }
}

/// The optional attachment of a `tcp_pose` sample: the rotation matrix R_e row-major as 9 little-endian
/// float64 (72 bytes), so that a receiver can use the sender's R_e bit for bit instead of the quaternion.
pub fn rotation_attachment(r: &Matrix3<f64>) -> [u8; 72] {
    let mut out = [0u8; 72];
    for i in 0..3 {
        for j in 0..3 {
            let k = 8 * (3 * i + j);
            out[k..k + 8].copy_from_slice(&r[(i, j)].to_le_bytes());
        }
    }
    out
}

/// Reads [`rotation_attachment`]; `None` unless it is 72 bytes of finite numbers.
pub fn parse_rotation_attachment(b: &[u8]) -> Option<Matrix3<f64>> {
    if b.len() != 72 {
        return None;
    }
    let mut r = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let k = 8 * (3 * i + j);
            let v = f64::from_le_bytes(b[k..k + 8].try_into().ok()?);
            if !v.is_finite() {
                return None;
            }
            r[(i, j)] = v;
        }
    }
    Some(r)
}

/// A `sensor_msgs/msg/JointState` of the 7-joint arm, decoded and encoded without allocating: the hot path
/// of both nodes (the plant's state, the controller's command). The arrays are in the receiver's joint order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Joints7 {
    pub stamp: Time,
    /// `None`: the sequence was empty.
    pub position: Option<[f64; NJ]>,
    pub velocity: Option<[f64; NJ]>,
    pub effort: Option<[f64; NJ]>,
}

/// A JointState that is not one of the arm's 7 joints.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointsError {
    #[error(transparent)]
    Cdr(#[from] CdrError),
    #[error("{field} has {count} entries, expected 0 or {NJ}")]
    Count { field: &'static str, count: usize },
    #[error("name has {0} entries, expected {NJ} (or none: joint order)")]
    Names(usize),
    #[error("unknown joint name \"{0}\"")]
    UnknownName(String),
    #[error("joint name \"{0}\" given twice")]
    Duplicate(String),
}

fn read_joint_seq(
    r: &mut CdrReader<'_>,
    field: &'static str,
    order: &[usize; NJ],
) -> Result<Option<[f64; NJ]>, JointsError> {
    match r.seq_len(field, 8)? {
        0 => Ok(None),
        NJ => {
            let mut v = [0.0; NJ];
            for &i in order {
                v[i] = r.f64(field)?;
            }
            Ok(Some(v))
        }
        count => Err(JointsError::Count { field, count }),
    }
}

impl Joints7 {
    /// Decodes a JointState; a message that names its joints is reordered to `names` (unknown, missing or
    /// repeated names are errors), one with no names is taken in joint order.
    pub fn decode(data: &[u8], names: &[String]) -> Result<Joints7, JointsError> {
        let mut r = CdrReader::new(data)?;
        let (stamp, _) = read_header(&mut r)?;
        let mut order = [0, 1, 2, 3, 4, 5, 6];
        match r.seq_len("name", 5)? {
            0 => {}
            NJ => {
                let mut seen = [false; NJ];
                for slot in order.iter_mut() {
                    let n = r.str("name")?;
                    let i = names
                        .iter()
                        .position(|x| x == n)
                        .ok_or_else(|| JointsError::UnknownName(n.to_owned()))?;
                    if seen[i] {
                        return Err(JointsError::Duplicate(n.to_owned()));
                    }
                    seen[i] = true;
                    *slot = i;
                }
            }
            n => return Err(JointsError::Names(n)),
        }
        let m = Joints7 {
            stamp,
            position: read_joint_seq(&mut r, "position", &order)?,
            velocity: read_joint_seq(&mut r, "velocity", &order)?,
            effort: read_joint_seq(&mut r, "effort", &order)?,
        };
        r.finish()?;
        Ok(m)
    }

    /// Encodes into `w` (reset first); `names` empty for joint order.
    pub fn encode_into(&self, w: &mut CdrWriter, frame_id: &str, names: &[String]) {
        write_header(w, self.stamp, frame_id);
        w.strings(names);
        for v in [&self.position, &self.velocity, &self.effort] {
            w.f64_seq(v.as_ref().map_or(&[][..], |a| &a[..]));
        }
    }
}

/// The stamp, position and orientation (x, y, z, w) of a `geometry_msgs/msg/PoseStamped`, decoded without
/// allocating.
pub fn decode_pose(data: &[u8]) -> Result<(Time, [f64; 3], [f64; 4]), CdrError> {
    let (stamp, _, v) = decode_stamped::<7>(data, "pose")?;
    let (p, q) = split::<3, 4, 7>(&v);
    Ok((stamp, p, q))
}

/// The stamp, linear and angular velocity of a `geometry_msgs/msg/TwistStamped`, decoded without allocating.
pub fn decode_twist(data: &[u8]) -> Result<(Time, [f64; 3], [f64; 3]), CdrError> {
    let (stamp, _, v) = decode_stamped::<6>(data, "twist")?;
    let (linear, angular) = split::<3, 3, 6>(&v);
    Ok((stamp, linear, angular))
}

/// Encodes a PoseStamped of a position and a rotation matrix (w ≥ 0) into `w` without allocating.
pub fn encode_pose(
    w: &mut CdrWriter,
    stamp: Time,
    frame: &str,
    p: &Vector3<f64>,
    r: &Matrix3<f64>,
) {
    let [qx, qy, qz, qw] = xyzw(r);
    encode_stamped(w, stamp, frame, &[p.x, p.y, p.z, qx, qy, qz, qw]);
}

/// Encodes a TwistStamped into `w` without allocating.
pub fn encode_twist(
    w: &mut CdrWriter,
    stamp: Time,
    frame: &str,
    v: &Vector3<f64>,
    om: &Vector3<f64>,
) {
    encode_stamped(w, stamp, frame, &[v.x, v.y, v.z, om.x, om.y, om.z]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    fn names() -> Vec<String> {
        (1..=7).map(|i| format!("panda_joint{i}")).collect()
    }

    // Golden bytes from rosbags 0.11.9, `get_typestore(Stores.ROS2_HUMBLE).serialize_cdr(msg, type)`.
    const JS_GOLDEN: &str = "000100000300000000093d000100000000000000070000000d00000070616e64615f6a6f696e7431000000000d00000070616e64615f6a6f696e7432000000000d00000070616e64615f6a6f696e7433000000000d00000070616e64615f6a6f696e7434000000000d00000070616e64615f6a6f696e7435000000000d00000070616e64615f6a6f696e7436000000000d00000070616e64615f6a6f696e743700000000070000000000000000000000000000009a9999999999b93f9a9999999999c93f343333333333d33f9a9999999999d93f000000000000e03f343333333333e33f07000000000000000000000000000000000000000000e0bf000000000000f0bf000000000000f8bf00000000000000c000000000000004c000000000000008c00700000000000000000000000000d03f000000000000f43f00000000000002400000000000000a40000000000000114000000000000015400000000000001940";
    const CMD_GOLDEN: &str = "000100000000000040420f000100000000000000070000000d00000070616e64615f6a6f696e7431000000000d00000070616e64615f6a6f696e7432000000000d00000070616e64615f6a6f696e7433000000000d00000070616e64615f6a6f696e7434000000000d00000070616e64615f6a6f696e7435000000000d00000070616e64615f6a6f696e7436000000000d00000070616e64615f6a6f696e743700000000000000000000000007000000000000000000000000000cc000000000000004c0000000000000f8bf000000000000e0bf000000000000e03f000000000000f83f0000000000000440";
    const POSE_GOLDEN: &str = "00010000010000000200000005000000626173650000000000000000000000000000e03f000000000000d0bf000000000000c03f0000000000000000000000000000f03f00000000000000000000000000000000";
    const TWIST_GOLDEN: &str = "00010000010000000200000005000000626173650000000000000000000000000000f03f00000000000000400000000000000840000000000000f0bf00000000000000c000000000000008c0";

    #[test]
    fn joint_state_is_byte_identical_to_rosbags() {
        let m = JointState {
            header: Header {
                stamp: Time {
                    sec: 3,
                    nanosec: 4_000_000,
                },
                frame_id: String::new(),
            },
            name: names(),
            position: (0..7).map(|i| i as f64 * 0.1).collect(),
            velocity: (0..7).map(|i| (-i) as f64 * 0.5).collect(),
            effort: (0..7).map(|i| i as f64 + 0.25).collect(),
        };
        let b = m.encode();
        assert_eq!(hex(&b), JS_GOLDEN);
        assert_eq!(JointState::decode(&b).unwrap(), m);
    }

    #[test]
    fn effort_command_is_byte_identical_to_rosbags() {
        let m = JointState {
            header: Header {
                stamp: Time::from_ns(1_000_000),
                frame_id: String::new(),
            },
            name: names(),
            position: vec![],
            velocity: vec![],
            effort: (0..7).map(|i| i as f64 - 3.5).collect(),
        };
        assert_eq!(hex(&m.encode()), CMD_GOLDEN);
        assert_eq!(JointState::decode(&m.encode()).unwrap(), m);
    }

    #[test]
    fn pose_and_twist_are_byte_identical_to_rosbags() {
        let h = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "base".into(),
        };
        let p = PoseStamped {
            header: h.clone(),
            position: [0.5, -0.25, 0.125],
            orientation: [0.0, 1.0, 0.0, 0.0],
        };
        assert_eq!(hex(&p.encode()), POSE_GOLDEN);
        assert_eq!(PoseStamped::decode(&p.encode()).unwrap(), p);
        let t = TwistStamped {
            header: h,
            linear: [1.0, 2.0, 3.0],
            angular: [-1.0, -2.0, -3.0],
        };
        assert_eq!(hex(&t.encode()), TWIST_GOLDEN);
        assert_eq!(TwistStamped::decode(&t.encode()).unwrap(), t);
    }

    #[test]
    fn truncations_of_a_valid_message_are_errors() {
        let b = JointState {
            name: names(),
            effort: vec![1.0; 7],
            ..Default::default()
        }
        .encode();
        for n in 0..b.len() {
            assert!(JointState::decode(&b[..n]).is_err(), "prefix of {n} bytes");
        }
        assert!(PoseStamped::decode(b"garbage!").is_err());
    }

    #[test]
    fn rotation_attachment_round_trips_bit_for_bit() {
        let r = tspvc_controller::model::rot_x(0.3) * tspvc_controller::model::rot_z(-1.1);
        assert_eq!(parse_rotation_attachment(&rotation_attachment(&r)), Some(r));
        assert_eq!(parse_rotation_attachment(&[0u8; 71]), None);
        let p = PoseStamped::from_matrix(Header::default(), &Vector3::zeros(), &r);
        let back = p.rotation().unwrap();
        assert!((back - r).abs().max() < 1e-12);
    }

    #[test]
    fn time_from_ns_handles_negative_and_large_values() {
        assert_eq!(
            Time::from_ns(1_500_000_000),
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(
            Time::from_ns(-1),
            Time {
                sec: -1,
                nanosec: 999_999_999
            }
        );
        assert_eq!(Time::from_ns(-1).ns(), -1);
        assert_eq!(
            Time::from_secs(0.003),
            Time {
                sec: 0,
                nanosec: 3_000_000
            }
        );
    }

    #[test]
    fn ros2msg_definitions_name_their_dependencies() {
        let d = ros2msg_definition(TYPE_POSE_STAMPED).unwrap();
        assert!(d.contains("MSG: geometry_msgs/Quaternion"));
        assert!(d.contains("MSG: builtin_interfaces/Time"));
        assert!(ros2msg_definition("x/msg/Y").is_none());
    }
}
