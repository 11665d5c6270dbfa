//! aeroswarm on ROS 2, over real DDS: `ros2-client` on RustDDS (pure Rust; nothing of ROS to
//! install), interoperable with other DDS implementations (tested against Eclipse Cyclone DDS).
//!
//! - [`msgs`]: the ROS message types spoken, as serde structs in IDL field order (their DDS
//!   type names are `pkg::msg::dds_::Name_`, topics `rt/…`);
//! - [`qos`]: the ROS 2 default profile (reliable, volatile, keep last 10) and the sensor-data
//!   profile (best effort), set explicitly — `ros2-client`'s own subscription default is best
//!   effort depth 1, and a reliability mismatch delivers nothing, silently;
//! - [`control`]: the seed's `SwarmControlNode` done properly: formation commands in, certified
//!   transitions out (`/drone_i/planned_path`), tracked with `/drone_i/cmd_vel`.

pub mod control;
pub mod msgs;
pub mod qos;
