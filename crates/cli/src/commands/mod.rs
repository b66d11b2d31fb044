//! One module per subcommand.

pub mod baseline;
pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod fly;
pub mod learn;
pub mod signals;
pub mod sim;
pub mod sim_server;

/// `runs/<prefix>-<unix time>`: where a command writes when not told.
pub fn timestamped_out(prefix: &str) -> std::path::PathBuf {
    let seconds = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    std::path::PathBuf::from("runs").join(format!("{prefix}-{seconds}"))
}
