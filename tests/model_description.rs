//! The model descriptions come from the declarations: the checked-in copies under
//! modelDescription/ are current, the packaged XML reads back through fmi-schema to exactly
//! what is declared, and every declared parameter reaches the field that holds it.

use fmi_schema::fmi2::{
    Causality as XmlCausality, Fmi2ModelDescription, ScalarVariableElement, SimpleTypeElement,
    Variability as XmlVariability,
};
use servo_cylinder::fmi2::declare::Variables;
use servo_cylinder::fmi2::description::to_xml;
use servo_cylinder::fmi2::{Causality, Model, Variability, VariantDecl};
use servo_cylinder::model::params::Params;
use servo_cylinder::model::variables::{self, listed};
use servo_cylinder::ExportedModel as M;

fn all_fmus() -> Vec<(&'static str, Option<&'static VariantDecl>)> {
    std::iter::once((variables::MODEL_NAME, None))
        .chain(
            M::variants()
                .iter()
                .map(|v| (v.decl.model_name, Some(&v.decl))),
        )
        .collect()
}

#[test]
fn checked_in_model_descriptions_match_the_declarations() {
    for (name, variant) in all_fmus() {
        let path = format!("{}/modelDescription/{name}.xml", env!("CARGO_MANIFEST_DIR"));
        let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
        let generated = to_xml(&variables::model_description(variant).unwrap()).unwrap();
        assert!(
            checked_in == generated,
            "{path} differs from the declarations: regenerate with `cargo fmu model-description` and review the diff"
        );
    }
}

fn packaged_xml(name: &str) -> String {
    use std::io::Read;
    let path = format!("{}/target/fmu/{name}.fmu", env!("CARGO_MANIFEST_DIR"));
    let file = std::fs::File::open(&path)
        .unwrap_or_else(|e| panic!("{path}: {e} (cargo fmu --package-only)"));
    let mut zip = zip::ZipArchive::new(file).unwrap();
    let mut xml = String::new();
    zip.by_name("modelDescription.xml")
        .unwrap()
        .read_to_string(&mut xml)
        .unwrap();
    xml
}

fn xml_causality(c: Causality) -> XmlCausality {
    match c {
        Causality::Input => XmlCausality::Input,
        Causality::Output => XmlCausality::Output,
        Causality::Parameter => XmlCausality::Parameter,
        Causality::Local => XmlCausality::Local,
    }
}

fn xml_variability(v: Variability) -> XmlVariability {
    match v {
        Variability::Continuous => XmlVariability::Continuous,
        Variability::Tunable => XmlVariability::Tunable,
        Variability::Fixed => XmlVariability::Fixed,
    }
}

/// Each packaged FMU's XML, parsed by fmi-schema, lists exactly the declared variables of that
/// FMU with their value reference, causality, variability, start, unit, range, nominal and
/// derivative, and carries the binary's GUID for it.
#[test]
fn packaged_model_descriptions_read_back_as_declared() {
    for (name, variant) in all_fmus() {
        let xml = packaged_xml(name);
        let md: Fmi2ModelDescription = fmi_schema::deserialize(&xml).unwrap();
        let token = match variant {
            None => **M::INSTANTIATION_TOKEN,
            Some(d) => {
                M::variants()
                    .iter()
                    .find(|v| v.decl.model_name == d.model_name)
                    .unwrap()
                    .token
            }
        };
        assert_eq!(md.guid, token.as_str(), "{name}");
        assert_eq!(md.model_name, name);
        let types = md.type_definitions.as_ref().unwrap();
        let reals: Vec<_> = M::variables()
            .iter()
            .filter(|v| listed(variant, v.name) || v.causality == Causality::Local)
            .collect();
        let enums: Vec<_> = M::enum_variables()
            .iter()
            .filter(|e| listed(variant, e.name))
            .collect();
        assert_eq!(
            md.model_variables.variables.len(),
            reals.len() + enums.len(),
            "{name}"
        );
        for sv in &md.model_variables.variables {
            let what = format!("{name}: {}", sv.name);
            match &sv.elem {
                ScalarVariableElement::Real(r) => {
                    let v = reals.iter().find(|v| v.name == sv.name).expect(&what);
                    assert_eq!(sv.value_reference, v.vr, "{what}");
                    assert_eq!(sv.causality, xml_causality(v.causality), "{what}");
                    assert_eq!(
                        sv.variability,
                        Some(xml_variability(v.variability)),
                        "{what}"
                    );
                    if matches!(v.causality, Causality::Parameter | Causality::Input) {
                        assert_eq!(r.start, Some(v.start), "{what}");
                    }
                    let t = types
                        .types
                        .iter()
                        .find(|t| Some(&t.name) == r.declared_type.as_ref())
                        .expect(&what);
                    let SimpleTypeElement::Real(a) = &t.elem else {
                        panic!("{what}: not a Real type")
                    };
                    assert_eq!(a.unit.as_deref(), Some(v.unit), "{what}");
                    assert_eq!(a.min, v.min.is_finite().then_some(v.min), "{what}");
                    assert_eq!(a.max, v.max.is_finite().then_some(v.max), "{what}");
                    if let Some(s) = M::STATES.iter().find(|s| s.vr == v.vr) {
                        assert_eq!(a.nominal, Some(s.nominal), "{what}");
                    }
                    if let Some(s) = M::STATES.iter().find(|s| s.der_vr == v.vr) {
                        let k = r.derivative.expect(&what) as usize - 1;
                        assert_eq!(md.model_variables.variables[k].value_reference, s.vr);
                    }
                }
                ScalarVariableElement::Integer(i) => {
                    let e = enums.iter().find(|e| e.name == sv.name).expect(&what);
                    assert_eq!(sv.value_reference, e.vr, "{what}");
                    assert_eq!(i.start, Some(e.start), "{what}");
                    let t = types
                        .types
                        .iter()
                        .find(|t| Some(&t.name) == i.declared_type.as_ref())
                        .expect(&what);
                    let SimpleTypeElement::Integer(a) = &t.elem else {
                        panic!("{what}: not an Integer type")
                    };
                    assert_eq!((a.min, a.max), (Some(1.0), Some(e.items.len() as f64)));
                }
                _ => panic!("{what}: only Real and Integer variables are declared"),
            }
        }
    }
}

/// Every declared parameter is held by a field of the parameters: set to a value, it reads
/// back, and a value reference that is no parameter reaches none.
#[test]
fn every_declared_parameter_reaches_its_field() {
    let mut p = Params::default();
    for v in M::variables().iter() {
        let probe = 1.0 + v.vr as f64 * 1e-3;
        let held = p.set_real(v.vr, probe);
        assert_eq!(held, v.causality == Causality::Parameter, "{}", v.name);
        if held {
            assert_eq!(p.get_real(v.vr), Some(probe), "{}", v.name);
        }
    }
    for e in M::enum_variables().iter() {
        for item in 1..=e.items.len() as i32 {
            assert!(p.set_integer(e.vr, item), "{} = {item}", e.name);
            assert_eq!(p.get_integer(e.vr), Some(item), "{}", e.name);
        }
        assert!(!p.set_integer(e.vr, e.items.len() as i32 + 1), "{}", e.name);
    }
}

/// The declared start values are the parameters' values when nothing is set.
#[test]
fn the_start_values_are_the_default_parameters() {
    let reals: Vec<f64> = M::variables().iter().map(|v| v.start).collect();
    let enums: Vec<i32> = M::enum_variables().iter().map(|e| e.start).collect();
    let p = Params::from_values(&reals, &enums).unwrap();
    for v in M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
    {
        let got = p.get_real(v.vr).unwrap();
        // The datasheet figures only apply with valve.parameterisation = datasheet.
        assert_eq!(got, v.start, "{}", v.name);
    }
}
