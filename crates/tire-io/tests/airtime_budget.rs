//! The airtime tables of `docs/protocol.md` (section 8) are the output of
//! `tire_io::airtime::budget_markdown()`: the page cannot carry numbers the code does not
//! produce. `TIRE_BLESS=1 cargo test -p tire-io --test airtime_budget` rewrites the block.

use std::path::Path;

const BEGIN: &str = "<!-- airtime:begin -->\n";
const END: &str = "<!-- airtime:end -->";

#[test]
fn the_protocol_page_shows_the_computed_airtime_budget() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/protocol.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let start = doc
        .find(BEGIN)
        .expect("airtime:begin marker in docs/protocol.md")
        + BEGIN.len();
    let end = doc[start..].find(END).expect("airtime:end marker") + start;
    let expected = format!("\n{}\n", tire_io::airtime::budget_markdown());
    if std::env::var_os("TIRE_BLESS").is_some() {
        let updated = format!("{}{expected}{}", &doc[..start], &doc[end..]);
        std::fs::write(&path, updated).unwrap();
        return;
    }
    assert!(
        doc[start..end] == expected,
        "docs/protocol.md's airtime block differs from budget_markdown(); rerun with \
         TIRE_BLESS=1. Expected:\n{expected}"
    );
}
