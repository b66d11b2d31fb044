//! `blimp keygen`, and the link key both ends of a link read.

use std::process::ExitCode;

use blimp_link::auth::LinkKey;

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
    let (key, warning) =
        blimp_session::settings::link_key(args.key_file.as_deref(), args.insecure, side, mavlink)?;
    if let Some(warning) = warning {
        eprintln!("{warning}");
    }
    Ok(key)
}
