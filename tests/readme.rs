//! The README's variable table is the generated one: documentation cannot drift either.

use servo_cylinder::fmi2::{variables_markdown, Model};
use servo_cylinder::ExportedModel as M;

#[test]
fn readme_variable_table_is_current() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let (_, rest) = readme
        .split_once("<!-- variables:begin -->\n")
        .expect("begin marker");
    let (table, _) = rest
        .split_once("<!-- variables:end -->")
        .expect("end marker");
    assert_eq!(
        table,
        variables_markdown(M::VARIABLES, M::ENUM_VARIABLES),
        "regenerate with: cargo run --release --bin servo-fmu -- --variables-md"
    );
}

#[test]
fn model_description_and_table_agree() {
    // The XML is generated from the same source; check a few facts of it against the table.
    let xml = servo_cylinder::model::variables::MODEL_DESCRIPTION_XML;
    assert!(xml.contains(&format!("guid=\"{}\"", M::INSTANTIATION_TOKEN)));
    for v in M::VARIABLES {
        let tag = format!("name=\"{}\" valueReference=\"{}\"", v.name, v.vr);
        assert!(xml.contains(&tag), "{tag}");
    }
    for e in M::ENUM_VARIABLES {
        let tag = format!("name=\"{}\" valueReference=\"{}\"", e.name, e.vr);
        assert!(xml.contains(&tag), "{tag}");
        assert!(xml.contains(&format!(
            "<Integer start=\"{}\" min=\"1\" max=\"{}\"/>",
            e.start,
            e.items.len()
        )));
    }
    assert_eq!(
        xml.matches("<ScalarVariable ").count(),
        M::VARIABLES.len() + M::ENUM_VARIABLES.len()
    );
}
