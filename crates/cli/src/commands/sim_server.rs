//! `blimp sim-server`: the simulated blimp as a gondola on UDP, or as a
//! MAVLink vehicle (`--protocol mavlink`).

use std::net::ToSocketAddrs;
use std::process::ExitCode;

use blimp_link::{serve, ServerOptions};
use blimp_session::config::Config;

use crate::cli::ServedProtocol;

use super::signals::stop_flag;
use crate::cli::SimServerArgs;

pub fn run(args: &SimServerArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let listen = match args.listen.to_socket_addrs().map(|mut a| a.next()) {
        Ok(Some(address)) => address,
        Ok(None) => {
            return crate::exit::usage(format!("--listen `{}` resolves to no address", args.listen))
        }
        Err(e) => {
            return crate::exit::usage(format!(
                "--listen `{}` is not HOST:PORT (such as 127.0.0.1:9000): {e}",
                args.listen
            ))
        }
    };
    let mut options = ServerOptions {
        listen,
        speed: args.speed,
        seed: args.seed,
        failsafe_timeout_s: args.failsafe_timeout,
        failsafe_command: args.failsafe_command,
        seconds: args.seconds,
        truth_log: None,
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
    // The truth log follows every --out's rule: a new file, or --force.
    let mut folder = None;
    let truth = match &args.truth {
        Some(path) if path.exists() && !args.force => {
            return crate::exit::usage(format!(
                "--truth {} exists: pass --force to write over it, or choose another file",
                path.display()
            ))
        }
        Some(path) => path.clone(),
        None => {
            let output = crate::cli::OutputArgs {
                out: None,
                force: false,
            };
            let made: &mut blimp_session::run_folder::RunFolder =
                folder.insert(super::run_folder("sim-server", &output, Some(&config))?);
            made.path().join("truth.csv")
        }
    };
    options.truth_log = Some(truth);
    let stop = stop_flag()?;
    super::note(format_args!(
        "{}",
        options.describe(args.protocol == ServedProtocol::Mavlink)
    ));
    let served = match args.protocol {
        ServedProtocol::Text => serve(config.sim.clone(), &options, &stop),
        ServedProtocol::Mavlink => {
            blimp_link::mav::serve_mavlink(config.sim.clone(), &options, &stop)
        }
    };
    // A server that started has a truth log to keep, even if it failed later.
    if let Some(folder) = folder.as_mut() {
        if folder.path().join("truth.csv").exists() {
            folder.keep();
        }
    }
    let report = served?;
    super::print_result(args.json, &report, |r| r.to_string())?;
    Ok(super::signals::exit_code())
}
