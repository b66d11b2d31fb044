//! The README's command table lists every flag of every command, and no flag
//! that is not there: checked against clap's own `--help`.

mod common;

use std::collections::BTreeSet;

use common::blimp;

/// `--flag` tokens in `text`.
fn flags(text: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i + 2 < bytes.len() {
        if bytes[i] == b'-'
            && bytes[i + 1] == b'-'
            && bytes[i + 2].is_ascii_lowercase()
            && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric() && bytes[i - 1] != b'-')
        {
            let end = (i + 2..bytes.len())
                .find(|&j| !(bytes[j].is_ascii_alphanumeric() || bytes[j] == b'-'))
                .unwrap_or(bytes.len());
            found.insert(text[i..end].to_string());
            i = end;
        } else {
            i += 1;
        }
    }
    found
}

#[test]
fn the_readme_lists_every_flag_of_every_command() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md"))
        .expect("README.md");
    let mut rows = 0;
    let mut problems = Vec::new();
    for line in readme.lines().filter(|l| l.starts_with("| `blimp ")) {
        // `\|` is a pipe inside a cell (`pd2t2\|dp`), not a column break.
        let line = line.replace("\\|", "/");
        let cell = line
            .split('|')
            .nth(1)
            .expect("a first cell")
            .trim()
            .trim_matches('`');
        let words: Vec<&str> = cell.split_whitespace().collect();
        // `blimp baseline dp`, `blimp learn`: the subcommand path is the words
        // before the first flag or argument such as `constant:U`.
        let path: Vec<&str> = words[1..]
            .iter()
            .take_while(|w| {
                w.chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
                    && !w.starts_with('-')
            })
            .copied()
            .collect();
        let mut args = path.clone();
        args.push("--help");
        let help = blimp(&args);
        assert!(help.status.success(), "blimp {path:?} --help");
        let mut in_help = flags(&String::from_utf8_lossy(&help.stdout));
        in_help.remove("--help");
        in_help.remove("--version");
        let in_readme = flags(cell);
        let missing: Vec<_> = in_help.difference(&in_readme).collect();
        let unknown: Vec<_> = in_readme.difference(&in_help).collect();
        if !missing.is_empty() {
            problems.push(format!("`blimp {}` lacks {missing:?}", path.join(" ")));
        }
        if !unknown.is_empty() {
            problems.push(format!(
                "`blimp {}` lists {unknown:?}, which it does not have",
                path.join(" ")
            ));
        }
        rows += 1;
    }
    assert!(problems.is_empty(), "README's command table: {problems:#?}");
    assert!(rows >= 10, "{rows} command rows found");
}
