//! `blimp keygen`, and the link key both ends of a link read.

use std::process::ExitCode;

use blimp_link::auth::LinkKey;

use crate::cli::{KeyArgs, KeygenArgs};

/// Write a new random key to `--out`, readable by its owner alone.
pub fn keygen(args: &KeygenArgs) -> anyhow::Result<ExitCode> {
    let key = blimp_session::keys::write_new_key(&args.out)?;
    match args.json {
        true => super::say(format_args!("{}", serde_json::to_string(&key)?))?,
        false => super::say(format_args!("{key}"))?,
    }
    Ok(ExitCode::SUCCESS)
}

/// The key `--key-file` or `$BLIMP_LINK_KEY` gives, or `None` with
/// `--insecure` (said loudly); no key and no `--insecure` is a usage error.
/// `side` names the command in the messages; `mavlink` says which
/// protocol the key is for (the warning differs).
pub fn link_key(args: &KeyArgs, side: &str, mavlink: bool) -> anyhow::Result<Option<LinkKey>> {
    let (key, warning) =
        blimp_session::keys::link_key(args.key_file.as_deref(), args.insecure, side, mavlink)?;
    if let Some(warning) = warning {
        super::note(format_args!("{warning}"));
    }
    Ok(key)
}
