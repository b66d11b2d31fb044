//! One module per subcommand.

pub mod baseline;
pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod figures;
pub mod fly;
pub mod learn;
pub mod online;
pub mod signals;
pub mod sim;
pub mod sim_server;
