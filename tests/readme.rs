//! The variable table of docs/variables.md is the generated one: documentation cannot drift either.

use servo_cylinder::fmi2::{variables_markdown, Model};
use servo_cylinder::ExportedModel as M;

#[test]
fn the_documented_variable_table_is_current() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/variables.md")).unwrap();
    let (_, rest) = readme
        .split_once("<!-- variables:begin -->\n")
        .expect("begin marker");
    let (table, _) = rest
        .split_once("<!-- variables:end -->")
        .expect("end marker");
    assert_eq!(
        table,
        variables_markdown(M::variables(), M::enum_variables()),
        "regenerate with: cargo run --release --bin servo-fmu -- --variables-md"
    );
}
