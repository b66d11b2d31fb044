//! `blimp keygen`, and the link key both ends of a link read.

use std::process::ExitCode;

use anyhow::Context as _;
use blimp_link::auth::{LinkKey, KEY_ENV};

use crate::cli::{KeyArgs, KeygenArgs};

/// Write a new random key to `--out`, readable by its owner alone.
pub fn keygen(args: &KeygenArgs) -> anyhow::Result<ExitCode> {
    if args.out.exists() {
        return crate::exit::usage(format!(
            "--out {} exists: a key file is never overwritten (a gondola may hold it); remove it first or choose another name",
            args.out.display()
        ));
    }
    let key = LinkKey::generate()?;
    key.save_new(&args.out)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "key_file": args.out, "bits": 8 * blimp_link::auth::KEY_BYTES })
        );
    } else {
        println!(
            "wrote a new 256-bit link key to {} (readable by you alone): give `--key-file {}` to `blimp fly` and `blimp sim-server`, and the same 64 hex digits to the gondola (docs/protocol.md)",
            args.out.display(),
            args.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The key `--key-file` or `$BLIMP_LINK_KEY` gives, or `None` with
/// `--insecure` (said loudly); no key and no `--insecure` is a usage error.
/// `side` names the command in the messages; `mavlink` says which
/// protocol the key is for (the warning differs).
pub fn link_key(args: &KeyArgs, side: &str, mavlink: bool) -> anyhow::Result<Option<LinkKey>> {
    if args.insecure {
        if mavlink {
            eprintln!(
                "WARNING: {side} --insecure sends and accepts unsigned MAVLink: anyone who can reach the vehicle's link can steer the blimp with RC overrides, and anyone who can send to this side can feed it readings. Use it only on a network you control."
            );
        } else {
            eprintln!(
                "WARNING: {side} --insecure speaks protocol version 1, which is unauthenticated: anyone who can send to the gondola can steer the blimp, and anyone who can send to this controller can feed it readings. Use it only with a gondola that cannot speak version 2, on a network you control."
            );
        }
        return Ok(None);
    }
    if let Some(path) = &args.key_file {
        return Ok(Some(LinkKey::load(path).with_context(|| {
            format!("{side} --key-file {}", path.display())
        })?));
    }
    if let Some(key) = LinkKey::from_env()? {
        return Ok(Some(key));
    }
    crate::exit::usage(format!(
        "{side} needs the link key: --key-file FILE, or ${KEY_ENV} set to its 64 hex digits (`blimp keygen --out FILE` writes a new one); --insecure speaks the unauthenticated protocol version 1"
    ))
}
