//! aeroswarm on ROS 2, over real DDS: `ros2-client` on RustDDS (pure Rust; nothing of ROS to
//! install), interoperable with other DDS implementations (tested against Eclipse Cyclone DDS).
//!
//! - [`msgs`]: the ROS message types spoken, as serde structs in IDL field order with their
//!   `.msg` definitions (DDS type names `pkg::msg::dds_::Name_`, topics `rt/…`);
//! - [`qos`]: the ROS 2 profiles, set explicitly — `ros2-client`'s own subscription default is
//!   best effort depth 1, and a reliability mismatch delivers nothing, silently;
//! - [`bus`]: a node's endpoints, clock (wall or `/clock`) and recording;
//! - [`record`]: MCAP recordings in ROS 2 CDR with schemas (`ros2 bag`, Foxglove);
//! - [`raw`]: topics as undecoded CDR (bridging and recording any type);
//! - [`control`]: the seed's `SwarmControlNode` done properly: formation commands and shows
//!   in, certified transitions out (`/drone_i/planned_path`), tracked with `/drone_i/cmd_vel`;
//! - [`coop`]: the second seed's coordination on live topics — distributed localization,
//!   mapping and merging, CBBA over the network — and a player of `aeroswarm coop` scenarios;
//! - [`ground`]: the controller's ground-robot mode (unicycles about a moving centre);
//! - [`vehicle`] and [`sim`]: the simulator node and the per-drone agent;
//! - [`stampclock`]: when a pose was measured, on the receiver's clock, from its sender's stamp;
//! - [`bridge`]: topics forwarded between DDS domains, one participant in each;
//! - [`launch`]: a swarm of nodes from a launch file, supervised;
//! - [`rosargs`]: `--ros-args` (remapping, namespaces, node names, parameters) by rcl's rules;
//! - [`yaml`]: parameter and bridge files read into a bounded tree.

pub mod bridge;
pub mod bus;
pub mod control;
pub mod coop;
pub mod ground;
pub mod launch;
pub mod msgs;
pub mod qos;
pub mod raw;
pub mod record;
pub mod rosargs;
pub mod sim;
pub mod stampclock;
pub mod vehicle;
pub mod yaml;
