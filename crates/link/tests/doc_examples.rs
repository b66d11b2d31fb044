//! Every example line in docs/protocol.md parses (so the document and the
//! code cannot drift apart).

use blimp_link::protocol::parse;

#[test]
fn the_documented_examples_parse() {
    let doc = include_str!("../../../docs/protocol.md");
    let examples: Vec<&str> = doc
        .lines()
        .filter(|l| l.starts_with('$') && !l.starts_with("$<"))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(examples.len() >= 5, "examples found: {examples:?}");
    for line in examples {
        assert!(
            parse(line.as_bytes()).is_ok(),
            "{line}: {:?}",
            parse(line.as_bytes())
        );
    }
}
