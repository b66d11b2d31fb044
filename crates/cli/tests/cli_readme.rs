//! The README's command table lists every flag of every command, and no flag
//! that is not there: checked against clap's own `--help`.

mod common;

use std::collections::BTreeSet;

use common::blimp;

/// The project's README.md.
fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md"))
        .expect("README.md")
}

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
    let readme = readme();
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

/// The README's fenced shell lines that run `blimp` (or `cargo run --release
/// -- ...`, the same binary), in order, as words, with the file a `>`
/// sends standard output to. Comments after `#` are dropped.
fn fenced_blimp_commands(readme: &str) -> Vec<(Vec<String>, Option<String>)> {
    let mut commands = Vec::new();
    let mut in_shell = false;
    for line in readme.lines() {
        let trimmed = line.trim();
        if trimmed.starts_with("```") {
            in_shell = !in_shell && trimmed == "```sh";
            continue;
        }
        if !in_shell {
            continue;
        }
        let code = trimmed.split(" #").next().unwrap_or("").trim();
        let (code, stdout_to) = match code.split_once(" > ") {
            Some((command, file)) => (command.trim(), Some(file.trim().to_string())),
            None => (code, None),
        };
        let words: Vec<String> = code.split_whitespace().map(str::to_string).collect();
        let args = match words.first().map(String::as_str) {
            Some("blimp") => words[1..].to_vec(),
            Some("cargo")
                if words.get(1..4) == Some(&["run".into(), "--release".into(), "--".into()]) =>
            {
                words[4..].to_vec()
            }
            _ => continue,
        };
        commands.push((args, stdout_to));
    }
    commands
}

/// The first-column file names of the README's table of what `blimp
/// learn` writes.
fn files_learn_writes(readme: &str) -> Vec<String> {
    let start = readme
        .find("## What `blimp learn` writes")
        .expect("a section on what blimp learn writes");
    let section = &readme[start..];
    let table = section
        .lines()
        .skip_while(|l| !l.starts_with("| file"))
        .skip(2)
        .take_while(|l| l.starts_with('|'));
    let mut files = Vec::new();
    for row in table {
        let cell = row.split('|').nth(1).unwrap_or("");
        for name in cell.split('`').skip(1).step_by(2) {
            files.push(name.to_string());
        }
    }
    files
}

#[test]
fn the_readme_is_short_and_its_lines_fit_a_screen() {
    let readme = readme();
    let lines = readme.lines().count();
    assert!(
        lines <= 250,
        "README.md has {lines} lines; at most 250 (guides go in docs/)"
    );
    for (number, line) in readme.lines().enumerate() {
        let in_command_table = line.starts_with("| `blimp ");
        assert!(
            in_command_table || line.chars().count() <= 200,
            "README.md line {} has {} characters: {line}",
            number + 1,
            line.chars().count()
        );
    }
}

/// Every fenced `blimp` command of the README runs, in order, in one fresh
/// folder, as a newcomer would paste them, and `blimp learn` leaves every
/// file the README says it writes.
#[test]
fn every_fenced_blimp_command_of_the_readme_runs() {
    let readme = readme();
    let commands = fenced_blimp_commands(&readme);
    assert!(
        commands
            .iter()
            .any(|(args, _)| args.first().map(String::as_str) == Some("learn")),
        "the README shows no fenced `blimp learn`: {commands:?}"
    );
    let dir = common::fresh_dir("readme-commands");
    let cache = dir.join("cache");
    for (args, stdout_to) in &commands {
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_blimp"))
            .args(args)
            .current_dir(&dir)
            .env("BLIMP_CACHE", &cache)
            .output()
            .expect("the blimp binary runs");
        assert!(
            output.status.success(),
            "README's `blimp {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&output.stderr)
        );
        if let Some(file) = stdout_to {
            std::fs::write(dir.join(file), &output.stdout).expect("write the redirected output");
        }
        // A `learn` with `--out DIR` leaves every file the README names.
        let out = args
            .iter()
            .position(|a| a == "--out")
            .map(|i| dir.join(&args[i + 1]));
        if let (Some("learn"), Some(out)) = (args.first().map(String::as_str), out) {
            if args.iter().any(|a| a == "--seeds") {
                assert!(
                    out.join("seeds.json").is_file(),
                    "`blimp {}` wrote no seeds.json",
                    args.join(" ")
                );
                continue;
            }
            for name in files_learn_writes(&readme) {
                assert!(
                    out.join(&name).is_file(),
                    "`blimp {}` wrote no {name}",
                    args.join(" ")
                );
                if let Some(stem) = name.strip_suffix(".png") {
                    assert!(out.join(format!("{stem}.svg")).is_file(), "no {stem}.svg");
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
