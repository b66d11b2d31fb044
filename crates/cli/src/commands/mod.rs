//! One module per subcommand.

pub mod bench;
pub mod config;
pub mod sim;
