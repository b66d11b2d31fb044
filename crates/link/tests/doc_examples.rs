//! Every example line in docs/protocol.md parses, and every version 2 MAC
//! there is right under the documented example key and nonces (computed
//! with Python's `hmac` for the document, checked with the Rust
//! implementation here), so the document and the code cannot drift apart.

use blimp_link::auth::{Direction, LinkKey, Nonce};
use blimp_link::protocol::{parse, parse_body, unseal, Seal};

#[test]
fn the_documented_examples_parse_and_their_macs_hold() {
    let doc = include_str!("../../../docs/protocol.md");
    let examples: Vec<&str> = doc
        .lines()
        .filter(|l| l.starts_with('$') && !l.starts_with("$<"))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    let mut key = [0u8; 32];
    for (i, b) in key.iter_mut().enumerate() {
        *b = i as u8;
    }
    let key = LinkKey::from_bytes(key);
    let nc = Nonce::from_hex("00112233445566778899aabbccddeeff").expect("nonce");
    let ng = Nonce::from_hex("0f1e2d3c4b5a69788796a5b4c3d2e1f0").expect("nonce");
    let mut sealed = 0;
    for line in &examples {
        let parts = unseal(line.as_bytes()).unwrap_or_else(|e| panic!("{line}: {e}"));
        match parts.seal {
            Seal::Checksum(_) => {
                assert!(
                    parse(line.as_bytes()).is_ok(),
                    "{line}: {:?}",
                    parse(line.as_bytes())
                );
            }
            Seal::Mac(tag) => {
                sealed += 1;
                let mac = match &line[1..3] {
                    "CH" => key.hello_key(Direction::ToGondola),
                    "HI" => key.hello_key(Direction::ToController),
                    "CM" | "HB" => key.session_key(Direction::ToGondola, &nc, &ng),
                    _ => key.session_key(Direction::ToController, &nc, &ng),
                };
                assert!(
                    mac.verify(parts.body, &tag),
                    "{line}: the MAC does not hold"
                );
                assert!(parse_body(parts.body).is_ok(), "{line}");
            }
        }
    }
    assert!(
        sealed >= 6,
        "version 2 examples found: {sealed} of {examples:?}"
    );
    assert!(examples.len() >= 9, "examples found: {examples:?}");
}
