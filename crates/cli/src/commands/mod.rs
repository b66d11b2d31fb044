//! One module per subcommand.

pub mod baseline;
pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod figures;
pub mod learn;
pub mod online;
pub mod sim;
