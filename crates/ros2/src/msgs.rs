//! ROS 2 messages as serde structs, fields in IDL order (CDR serialises them positionally),
//! each with its ROS type name and its `.msg` definition (what MCAP recordings carry as the
//! schema, in the `ros2msg` encoding `ros2 bag` writes).

use serde::de::{self, DeserializeOwned, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A ROS 2 message type.
pub trait Message: Serialize + DeserializeOwned + 'static {
    /// Package (`geometry_msgs`).
    const PACKAGE: &'static str;
    /// Type (`PoseStamped`).
    const NAME: &'static str;
    /// Its `.msg` text.
    const DEFINITION: &'static str;
    /// The types it contains, each as (`pkg/Name`, `.msg` text), depth first.
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        Vec::new()
    }
    /// `pkg/msg/Name`.
    fn full_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
    /// The definition with its dependencies, as `ros2 bag` stores it in MCAP.
    fn schema() -> String {
        let mut s = Self::DEFINITION.to_string();
        let mut seen = Vec::new();
        for (name, text) in Self::dependencies() {
            if seen.contains(&name) {
                continue;
            }
            seen.push(name);
            s.push_str(&format!("\n{}\nMSG: {name}\n{text}", "=".repeat(80)));
        }
        s
    }
}

const TIME: (&str, &str) = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n");
const HEADER: (&str, &str) = (
    "std_msgs/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
);
const POINT: (&str, &str) = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n");
const VECTOR3: (&str, &str) = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n");
const QUATERNION: (&str, &str) = (
    "geometry_msgs/Quaternion",
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
);
const POSE: (&str, &str) = (
    "geometry_msgs/Pose",
    "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
);
const TWIST: (&str, &str) = (
    "geometry_msgs/Twist",
    "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
);
const POSE_STAMPED: (&str, &str) = (
    "geometry_msgs/PoseStamped",
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
);

fn header_deps() -> Vec<(&'static str, &'static str)> {
    vec![HEADER, TIME]
}
fn pose_deps() -> Vec<(&'static str, &'static str)> {
    vec![POSE, POINT, QUATERNION]
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

impl Time {
    /// From seconds.
    pub fn from_secs(t: f64) -> Time {
        let sec = t.floor();
        Time {
            sec: sec as i32,
            nanosec: ((t - sec) * 1e9).round().min(999_999_999.0) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame.
    pub frame_id: String,
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    /// Text.
    pub data: String,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// z (m).
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`.
pub type Vector3 = Point;

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position (m).
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity (m/s).
    pub linear: Vector3,
    /// Angular velocity (rad/s).
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// Twist.
    pub twist: Twist,
}

/// `nav_msgs/msg/Path`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Path {
    /// Header.
    pub header: Header,
    /// Poses in time order.
    pub poses: Vec<PoseStamped>,
}

/// A 6×6 covariance, row-major (`float64[36]`: a fixed array, no length on the wire).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for x in &self.0 {
            t.serialize_element(x)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, x) in c.iter_mut().enumerate() {
                    *x = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// Covariance of (x, y, z, roll, pitch, yaw).
    pub covariance: Covariance,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// Covariance.
    pub covariance: Covariance,
}

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    /// Header (`frame_id`: the world frame).
    pub header: Header,
    /// The body frame.
    pub child_frame_id: String,
    /// Pose in the world frame.
    pub pose: PoseWithCovariance,
    /// Velocity in the body frame.
    pub twist: TwistWithCovariance,
}

/// `rosgraph_msgs/msg/Clock`: simulation time (`use_sim_time`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Clock {
    /// Now.
    pub clock: Time,
}

impl Message for StringMsg {
    const PACKAGE: &'static str = "std_msgs";
    const NAME: &'static str = "String";
    const DEFINITION: &'static str = "string data\n";
}

impl Message for PoseStamped {
    const PACKAGE: &'static str = "geometry_msgs";
    const NAME: &'static str = "PoseStamped";
    const DEFINITION: &'static str = POSE_STAMPED.1;
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), pose_deps()].concat()
    }
}

impl Message for Twist {
    const PACKAGE: &'static str = "geometry_msgs";
    const NAME: &'static str = "Twist";
    const DEFINITION: &'static str = TWIST.1;
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        vec![VECTOR3]
    }
}

impl Message for TwistStamped {
    const PACKAGE: &'static str = "geometry_msgs";
    const NAME: &'static str = "TwistStamped";
    const DEFINITION: &'static str = "std_msgs/Header header\ngeometry_msgs/Twist twist\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![TWIST, VECTOR3]].concat()
    }
}

impl Message for Path {
    const PACKAGE: &'static str = "nav_msgs";
    const NAME: &'static str = "Path";
    const DEFINITION: &'static str = "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![POSE_STAMPED], pose_deps()].concat()
    }
}

impl Message for Odometry {
    const PACKAGE: &'static str = "nav_msgs";
    const NAME: &'static str = "Odometry";
    const DEFINITION: &'static str = "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [
            header_deps(),
            vec![(
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
            )],
            pose_deps(),
            vec![
                (
                    "geometry_msgs/TwistWithCovariance",
                    "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
                ),
                TWIST,
                VECTOR3,
            ],
        ]
        .concat()
    }
}

impl Message for Clock {
    const PACKAGE: &'static str = "rosgraph_msgs";
    const NAME: &'static str = "Clock";
    const DEFINITION: &'static str = "builtin_interfaces/Time clock\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        vec![TIME]
    }
}

impl Time {
    /// In seconds.
    pub fn secs(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// `geometry_msgs/msg/PoseWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
}

/// `sensor_msgs/msg/LaserScan`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LaserScan {
    /// Header (`frame_id`: the robot's laser).
    pub header: Header,
    /// First beam's angle (rad).
    pub angle_min: f32,
    /// Last beam's angle (rad).
    pub angle_max: f32,
    /// Between beams (rad).
    pub angle_increment: f32,
    /// Between measurements (s).
    pub time_increment: f32,
    /// Between scans (s).
    pub scan_time: f32,
    /// Shortest range (m).
    pub range_min: f32,
    /// Longest range (m).
    pub range_max: f32,
    /// Ranges (m; +inf: nothing within range).
    pub ranges: Vec<f32>,
    /// Intensities (empty).
    pub intensities: Vec<f32>,
}

/// `nav_msgs/msg/MapMetaData`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Cell size (m).
    pub resolution: f32,
    /// Cells across.
    pub width: u32,
    /// Cells up.
    pub height: u32,
    /// The cell (0, 0) corner's pose.
    pub origin: Pose,
}

/// `nav_msgs/msg/OccupancyGrid`: row-major from the origin, −1 unknown, 0–100 occupied.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// Header.
    pub header: Header,
    /// Size and placement.
    pub info: MapMetaData,
    /// Cells.
    pub data: Vec<i8>,
}

/// `aeroswarm/msg/SwarmTask` (`ros/aeroswarm/msg/SwarmTask.msg`): one task and who won it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SwarmTask {
    /// Header.
    pub header: Header,
    /// Task index.
    pub task_id: u32,
    /// Where (m, map frame).
    pub position: Point,
    /// Its reward.
    pub reward: f64,
    /// The winning robot, −1 while open.
    pub winner: i32,
    /// The winning bid (CBBA's marginal score), 0 while open.
    pub bid: f64,
    /// The consensus round this reflects.
    pub round: u32,
}

const POSE_WITH_COV: (&str, &str) = (
    "geometry_msgs/PoseWithCovariance",
    "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
);

impl Message for PoseWithCovarianceStamped {
    const PACKAGE: &'static str = "geometry_msgs";
    const NAME: &'static str = "PoseWithCovarianceStamped";
    const DEFINITION: &'static str =
        "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![POSE_WITH_COV], pose_deps()].concat()
    }
}

impl Message for LaserScan {
    const PACKAGE: &'static str = "sensor_msgs";
    const NAME: &'static str = "LaserScan";
    const DEFINITION: &'static str = "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        header_deps()
    }
}

impl Message for OccupancyGrid {
    const PACKAGE: &'static str = "nav_msgs";
    const NAME: &'static str = "OccupancyGrid";
    const DEFINITION: &'static str =
        "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [
            header_deps(),
            vec![(
                "nav_msgs/MapMetaData",
                "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
            )],
            pose_deps(),
        ]
        .concat()
    }
}

impl Message for SwarmTask {
    const PACKAGE: &'static str = "aeroswarm";
    const NAME: &'static str = "SwarmTask";
    const DEFINITION: &'static str = "std_msgs/Header header\nuint32 task_id\ngeometry_msgs/Point position\nfloat64 reward\nint32 winner\nfloat64 bid\nuint32 round\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![POINT]].concat()
    }
}

/// `aeroswarm/msg/RelativeMeasurement`: one robot's measurement of another.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RelativeMeasurement {
    /// [`RelativeMeasurement::RANGE_BEARING`] or [`RelativeMeasurement::RELATIVE_POSITION`].
    pub kind: u8,
    /// The robot seen (its index: `/robot_<target>`).
    pub target: i32,
    /// Range (m) and bearing (rad, counter-clockwise from the observer's forward axis), or
    /// the target's forward and left offsets in the observer's frame (m).
    pub z: [f64; 2],
    /// The noise covariance of `z`, row-major 2 × 2.
    pub covariance: [f64; 4],
}

impl RelativeMeasurement {
    /// `z` is range and bearing.
    pub const RANGE_BEARING: u8 = 0;
    /// `z` is the target's position in the observer's frame.
    pub const RELATIVE_POSITION: u8 = 1;
}

const RELATIVE_MEASUREMENT: (&str, &str) = (
    "aeroswarm/RelativeMeasurement",
    "uint8 RANGE_BEARING=0\nuint8 RELATIVE_POSITION=1\nuint8 kind\nint32 target\nfloat64[2] z\nfloat64[4] covariance\n",
);

impl Message for RelativeMeasurement {
    const PACKAGE: &'static str = "aeroswarm";
    const NAME: &'static str = "RelativeMeasurement";
    const DEFINITION: &'static str = RELATIVE_MEASUREMENT.1;
}

/// `aeroswarm/msg/RelativeMeasurements` (`/robot_i/relative`): everything one robot measured
/// of its neighbours at one instant (sent every step, empty when it saw nobody, so a receiver
/// knows the step is complete).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RelativeMeasurements {
    /// Header: the instant, and the observer's frame (`robot_i/base_link`).
    pub header: Header,
    /// The measurements.
    pub measurements: Vec<RelativeMeasurement>,
}

impl Message for RelativeMeasurements {
    const PACKAGE: &'static str = "aeroswarm";
    const NAME: &'static str = "RelativeMeasurements";
    const DEFINITION: &'static str =
        "std_msgs/Header header\naeroswarm/RelativeMeasurement[] measurements\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![RELATIVE_MEASUREMENT]].concat()
    }
}

/// `aeroswarm/msg/CbbaConsensus` (`/swarm/cbba`): one robot's view of the auction, as CBBA's
/// consensus phase sends it to the neighbours.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CbbaConsensus {
    /// Header: the send time (CBBA's timestamp of direct contact).
    pub header: Header,
    /// The sender's index.
    pub robot: i32,
    /// Where the sender is (m, map frame): receivers beyond radio range ignore the message.
    pub position: Point,
    /// Per task (in `task_id` order), the winning bid as the sender believes.
    pub winning_bids: Vec<f64>,
    /// Per task, the winner as the sender believes (−1: nobody).
    pub winners: Vec<i32>,
    /// Per robot, the time of the sender's latest information from it.
    pub timestamps: Vec<Time>,
}

impl Message for CbbaConsensus {
    const PACKAGE: &'static str = "aeroswarm";
    const NAME: &'static str = "CbbaConsensus";
    const DEFINITION: &'static str = "std_msgs/Header header\nint32 robot\ngeometry_msgs/Point position\nfloat64[] winning_bids\nint32[] winners\nbuiltin_interfaces/Time[] timestamps\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![POINT]].concat()
    }
}

/// `geometry_msgs/PoseArray`: every drone's pose in one message (the swarm-topic mode).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseArray {
    /// Header.
    pub header: Header,
    /// Poses, in drone order.
    pub poses: Vec<Pose>,
}

impl Message for PoseArray {
    const PACKAGE: &'static str = "geometry_msgs";
    const NAME: &'static str = "PoseArray";
    const DEFINITION: &'static str = "std_msgs/Header header\ngeometry_msgs/Pose[] poses\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), pose_deps()].concat()
    }
}

/// `aeroswarm/msg/TwistArray` (`ros/aeroswarm/msg/TwistArray.msg`): every drone's velocity command in one
/// message (the swarm-topic mode); the header carries the stamp of the poses it answers.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistArray {
    /// Header.
    pub header: Header,
    /// Commands, in drone order.
    pub twists: Vec<Twist>,
}

impl Message for TwistArray {
    const PACKAGE: &'static str = "aeroswarm";
    const NAME: &'static str = "TwistArray";
    const DEFINITION: &'static str = "std_msgs/Header header\ngeometry_msgs/Twist[] twists\n";
    fn dependencies() -> Vec<(&'static str, &'static str)> {
        [header_deps(), vec![TWIST, VECTOR3]].concat()
    }
}

/// One message of aeroswarm's own ROS 2 interface package.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OwnInterface {
    /// `aeroswarm/msg/Name`.
    pub full_name: String,
    /// The type's name (`Name`, the `.msg` file's stem).
    pub name: &'static str,
    /// Its fields, as the `.msg` file has them without comments.
    pub definition: &'static str,
}

fn own<M: Message>() -> OwnInterface {
    OwnInterface {
        full_name: M::full_name(),
        name: M::NAME,
        definition: M::DEFINITION,
    }
}

/// Every message the nodes send that ROS has no type for: what the interface package
/// `ros/aeroswarm` must define, no more and no less (its test reads the package against this).
pub fn own_interfaces() -> Vec<OwnInterface> {
    vec![
        own::<CbbaConsensus>(),
        own::<RelativeMeasurement>(),
        own::<RelativeMeasurements>(),
        own::<SwarmTask>(),
        own::<TwistArray>(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_covariance_is_36_numbers_without_a_length_on_the_wire() {
        let mut c = Covariance::default();
        c.0[7] = 2.5;
        let bytes = crate::raw::to_cdr(&c).unwrap();
        assert_eq!(bytes.len(), 36 * 8);
        let (back, _) = ros2_client::dds::rustdds::cdr_encoding::from_bytes::<
            Covariance,
            byteorder::LittleEndian,
        >(&bytes)
        .unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn schemas_list_each_dependency_once() {
        let s = Path::schema();
        assert!(s.starts_with("std_msgs/Header header\n"));
        assert_eq!(s.matches("MSG: std_msgs/Header\n").count(), 1);
        assert_eq!(s.matches("MSG: geometry_msgs/Pose\n").count(), 1);
        assert!(s.contains("MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"));
        assert_eq!(Odometry::full_name(), "nav_msgs/msg/Odometry");
    }

    #[test]
    fn the_coordination_messages_round_trip_in_cdr_with_fixed_arrays_unprefixed() {
        let m = RelativeMeasurements {
            header: Header {
                stamp: Time::from_secs(3.25),
                frame_id: "robot_2/base_link".into(),
            },
            measurements: vec![RelativeMeasurement {
                kind: RelativeMeasurement::RELATIVE_POSITION,
                target: 7,
                z: [4.5, -1.25],
                covariance: [0.01, 0.0, 0.0, 0.02],
            }],
        };
        let bytes = crate::raw::to_cdr(&m).unwrap();
        // header (8 + 4 + 18 bytes of frame id) + sequence length 4, then kind 1, target 4
        // after padding to 4, then 6 float64 after padding to 8, with no length for the arrays.
        let header = 8 + 4 + "robot_2/base_link\0".len();
        let seq = header.div_ceil(4) * 4 + 4;
        let target = (seq + 1).div_ceil(4) * 4 + 4;
        assert_eq!(bytes.len(), target.div_ceil(8) * 8 + 6 * 8);
        let (back, _) = ros2_client::dds::rustdds::cdr_encoding::from_bytes::<
            RelativeMeasurements,
            byteorder::LittleEndian,
        >(&bytes)
        .unwrap();
        assert_eq!(back, m);
        assert!(RelativeMeasurements::schema().contains("MSG: aeroswarm/RelativeMeasurement\n"));
        let c = CbbaConsensus {
            robot: 3,
            winning_bids: vec![1.5, 0.0],
            winners: vec![3, -1],
            timestamps: vec![Time::from_secs(1.0); 4],
            ..Default::default()
        };
        let bytes = crate::raw::to_cdr(&c).unwrap();
        let (back, _) = ros2_client::dds::rustdds::cdr_encoding::from_bytes::<
            CbbaConsensus,
            byteorder::LittleEndian,
        >(&bytes)
        .unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn the_swarm_arrays_round_trip_in_cdr() {
        assert_eq!(TwistArray::full_name(), "aeroswarm/msg/TwistArray");
        assert!(TwistArray::schema().contains("MSG: geometry_msgs/Vector3\n"));
        assert_eq!(PoseArray::full_name(), "geometry_msgs/msg/PoseArray");
        let m = TwistArray {
            header: Header {
                stamp: Time::from_secs(12.5),
                frame_id: "map".into(),
            },
            twists: (0..3)
                .map(|i| Twist {
                    linear: Point {
                        x: i as f64,
                        y: -1.0,
                        z: 0.5,
                    },
                    angular: Point::default(),
                })
                .collect(),
        };
        let bytes = crate::raw::to_cdr(&m).unwrap();
        let (back, _) = ros2_client::dds::rustdds::cdr_encoding::from_bytes::<
            TwistArray,
            byteorder::LittleEndian,
        >(&bytes)
        .unwrap();
        assert_eq!(back, m);
    }
}
