//! `blimp sim-server`: the simulated blimp as a gondola on UDP, or as a
//! MAVLink vehicle (`--protocol mavlink`).

use std::net::ToSocketAddrs;
use std::process::ExitCode;

use anyhow::Context;
use blimp_link::{serve, ServerOptions};
use blimp_session::config::Config;

use crate::cli::ServedProtocol;

use super::signals::stop_flag;
use crate::cli::SimServerArgs;

pub fn run(args: &SimServerArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let listen = args
        .listen
        .to_socket_addrs()
        .with_context(|| format!("--listen `{}` is not HOST:PORT", args.listen))?
        .next()
        .with_context(|| format!("--listen `{}` resolves to no address", args.listen))?;
    let mut options = ServerOptions {
        listen,
        speed: args.speed,
        seed: args.seed,
        failsafe_timeout_s: args.failsafe_timeout,
        failsafe_command: args.failsafe_command,
        seconds: args.seconds,
        truth_log: Some(args.truth.clone()),
        key: None,
        signing_state: None,
    };
    // Before any file is created.
    options.validate()?;
    options.key = super::keys::link_key(
        &args.key,
        "sim-server",
        args.protocol == ServedProtocol::Mavlink,
    )?;
    // MAVLink signing timestamps are kept beside the key file, so frames
    // captured before a restart are refused after it.
    if options.key.is_some() && args.protocol == ServedProtocol::Mavlink {
        options.signing_state = args
            .key
            .key_file
            .as_deref()
            .map(blimp_link::mav::replay::state_path_for);
    }
    let stop = stop_flag()?;
    super::note(format_args!(
        "{}",
        options.describe(args.protocol == ServedProtocol::Mavlink)
    ));
    let report = match args.protocol {
        ServedProtocol::Text => serve(config.sim.clone(), &options, &stop)?,
        ServedProtocol::Mavlink => {
            blimp_link::mav::serve_mavlink(config.sim.clone(), &options, &stop)?
        }
    };
    super::print_result(args.json, &report, |r| r.to_string())?;
    Ok(super::signals::exit_code())
}
