//! MAVLink: fly a blimp whose flight controller (ArduPilot Blimp, say)
//! speaks MAVLink 2, and serve the simulator as such a vehicle.
//!
//! [`address`] parses `mavlink+udp://`, `mavlink+udpin://` and
//! `mavlink+serial://` links; [`frames`] finds, checks, counts and signs
//! frames; [`replay`] keeps the signing timestamps across restarts; [`port`] carries them; [`vehicle::MavlinkEnv`] is the vehicle
//! behind the `Env` trait; [`server`] is the simulator as a vehicle. The
//! messages both ways and the vehicle's parameters are in docs/mavlink.md.

pub mod address;
pub mod frames;
pub mod port;
pub mod replay;
pub mod server;
pub mod tlog;
pub mod vehicle;

pub use address::{MavAddress, MavCarrier, MavOptions};
pub use frames::{FrameCounters, FrameReader, FrameWriter};
pub use server::serve_mavlink;
pub use vehicle::{GroundStation, MavlinkEnv, Severity, VehicleStatus};

/// The MAVLink messages and enums this link speaks (ArduPilot's dialect,
/// which includes `common`), for tools and tests that build their own.
pub use mavlink::dialects::ardupilotmega as dialect;
