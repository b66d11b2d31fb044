//! One module per subcommand.

pub mod config;
pub mod sim;
