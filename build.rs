//! Generates modelDescription.xml and the Rust value-reference table from the one declarative
//! source `modelDescription/variables.txt`, and fails the build on an inconsistent table.

use std::fmt::Write as _;
use std::path::Path;

include!("src/fmi2/log_categories.rs");

const SOURCE: &str = "modelDescription/variables.txt";

/// A unit: name, SI base-unit exponents (kg m s A rad), display unit with its factor.
type Unit = (&'static str, [i32; 5], Option<(&'static str, f64)>);

const UNITS: &[Unit] = &[
    ("1", [0, 0, 0, 0, 0], None),
    ("m", [0, 1, 0, 0, 0], Some(("mm", 1000.0))),
    ("m/s", [0, 1, -1, 0, 0], None),
    ("Pa", [1, -1, -2, 0, 0], Some(("bar", 1e-5))),
    ("m3/s", [0, 3, -1, 0, 0], Some(("L/min", 60000.0))),
    ("N", [1, 1, -2, 0, 0], None),
    ("kg", [1, 0, 0, 0, 0], None),
    ("m2", [0, 2, 0, 0, 0], None),
    ("m3", [0, 3, 0, 0, 0], None),
    ("rad/s", [0, 0, -1, 0, 1], None),
    ("kg/m3", [1, -3, 0, 0, 0], None),
    ("m2/s", [0, 2, -1, 0, 0], None),
    ("N.s/m", [1, 0, -1, 0, 0], None),
    ("m3/(s.Pa)", [-1, 4, 1, 0, 0], None),
    ("1/m", [0, -1, 0, 0, 0], None),
    ("1/(m.s)", [0, -1, -1, 0, 0], None),
    ("s/m", [0, -1, 1, 0, 0], None),
    ("1/s", [0, 0, -1, 0, 0], None),
    ("s", [0, 0, 1, 0, 0], None),
    ("W", [1, 2, -3, 0, 0], None),
    ("N/m", [1, 0, -2, 0, 0], None),
    ("m/s2", [0, 1, -2, 0, 0], None),
    ("Pa/s", [1, -1, -3, 0, 0], None),
    ("m.s", [0, 1, 1, 0, 0], None),
    ("A", [0, 0, 0, 1, 0], None),
    ("A/s", [0, 0, -1, 1, 0], None),
    ("A.s", [0, 0, 1, 1, 0], None),
    ("rad", [0, 0, 0, 0, 1], None),
    ("rad/s2", [0, 0, -2, 0, 1], None),
    ("Wb", [1, 2, -2, -1, 0], None),
    ("V", [1, 2, -3, -1, 0], None),
    ("Ohm", [1, 2, -3, -2, 0], None),
    ("H", [1, 2, -2, -2, 0], None),
    ("Hz", [0, 0, -1, 0, 0], None),
    ("N.m/A", [1, 2, -2, -1, 0], None),
    ("N.m/rad", [1, 2, -2, 0, -1], None),
    ("N.m.s/rad", [1, 2, -1, 0, -1], None),
    ("kg.m2", [1, 2, 0, 0, 0], None),
];

/// An enumeration type: name and items (name, description), valued 1, 2, ...
struct EnumType {
    name: String,
    items: Vec<(String, String)>,
}

struct Var {
    vr: usize,
    /// `Some(type)` for an Enumeration variable (Integer value-reference space).
    enum_type: Option<usize>,
    name: String,
    causality: String,
    variability: String,
    unit: String,
    start: Option<String>,
    min: Option<(String, bool)>,
    max: Option<String>,
    description: String,
    /// A continuous state (model exchange): its nominal value.
    nominal: Option<String>,
    /// A state derivative: the position of its state in `vars`.
    derivative_of: Option<usize>,
}

/// A variant FMU: its modelName, the enumeration variable its GUID presets and the item, its
/// DefaultExperiment, the name prefixes it leaves out, its description.
struct VariantDecl {
    name: String,
    var: String,
    item: String,
    de: Vec<String>,
    hidden: Vec<String>,
    description: String,
}

fn fail(line: usize, msg: &str) -> ! {
    panic!("{SOURCE}:{line}: {msg}");
}

fn number(line: usize, field: &str, text: &str) -> f64 {
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .unwrap_or_else(|| fail(line, &format!("{field} '{text}' is not a finite number")))
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// FNV-1a, 64 bit, from a given offset basis: stable across toolchains, unlike std's hashers.
fn fnv1a(bytes: &[u8], basis: u64) -> u64 {
    bytes
        .iter()
        .fold(basis, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

fn rust_const(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect()
}

fn main() {
    println!("cargo:rerun-if-changed={SOURCE}");
    println!("cargo:rerun-if-changed=src/fmi2/log_categories.rs");
    let text = std::fs::read_to_string(SOURCE).expect("read the variable table");
    let mut keys = std::collections::BTreeMap::new();
    let mut vars: Vec<Var> = Vec::new();
    let mut enums: Vec<EnumType> = Vec::new();
    // Event indicators: (name, description).
    let mut indicators: Vec<(String, String)> = Vec::new();
    let mut variants: Vec<VariantDecl> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        if let Some(decl) = l.strip_prefix("enum ") {
            let (name, items) = decl
                .split_once('=')
                .unwrap_or_else(|| fail(line, "expected enum Name = item: description; ..."));
            let items = items
                .split(';')
                .map(|it| {
                    let (n, d) = it
                        .split_once(':')
                        .unwrap_or_else(|| fail(line, "enum item needs name: description"));
                    (n.trim().to_string(), d.trim().to_string())
                })
                .collect();
            enums.push(EnumType {
                name: name.trim().to_string(),
                items,
            });
            continue;
        }
        if let Some(decl) = l.strip_prefix("indicator ") {
            let (name, description) = decl
                .split_once('|')
                .unwrap_or_else(|| fail(line, "expected indicator name | description"));
            indicators.push((name.trim().to_string(), description.trim().to_string()));
            continue;
        }
        if let Some(decl) = l.strip_prefix("variant ") {
            let f: Vec<&str> = decl.split('|').map(str::trim).collect();
            let preset = f.get(1).and_then(|p| p.split_once('='));
            let (Some((var, item)), 5) = (preset, f.len()) else {
                fail(
                    line,
                    "expected variant modelName | enum variable = item | start stop tolerance stepSize | hidden prefixes | description",
                );
            };
            let de: Vec<String> = f[2].split_whitespace().map(String::from).collect();
            if de.len() != 4 {
                fail(line, "defaultExperiment = start stop tolerance stepSize");
            }
            variants.push(VariantDecl {
                name: f[0].to_string(),
                var: var.trim().to_string(),
                item: item.trim().to_string(),
                de,
                hidden: f[3].split_whitespace().map(String::from).collect(),
                description: f[4].to_string(),
            });
            continue;
        }
        if let Some(decl) = l.strip_prefix("state ") {
            let f: Vec<&str> = decl.split('|').map(str::trim).collect();
            if f.len() != 6 {
                fail(
                    line,
                    "expected state vr | name | unit | derivative unit | nominal | description",
                );
            }
            let vr: usize = f[0]
                .parse()
                .unwrap_or_else(|_| fail(line, "bad value reference"));
            let expected = vars.iter().filter(|v| v.enum_type.is_none()).count();
            if vr != expected {
                fail(
                    line,
                    &format!("state value reference {vr} out of order: expected {expected}"),
                );
            }
            let name = f[1].to_string();
            if vars.iter().any(|v| v.name == name) {
                fail(line, &format!("duplicate variable name {name}"));
            }
            for unit in [f[2], f[3]] {
                if !UNITS.iter().any(|u| u.0 == unit) {
                    fail(
                        line,
                        &format!("unit {unit} is not declared in build.rs UNITS"),
                    );
                }
            }
            if number(line, "nominal", f[4]) <= 0.0 {
                fail(line, "a nominal value must be positive");
            }
            let local = |vr, name, unit: &str, description| Var {
                vr,
                enum_type: None,
                name,
                causality: "local".into(),
                variability: "continuous".into(),
                unit: unit.into(),
                start: None,
                min: None,
                max: None,
                description,
                nominal: None,
                derivative_of: None,
            };
            vars.push(Var {
                nominal: Some(f[4].to_string()),
                ..local(vr, name.clone(), f[2], f[5].to_string())
            });
            vars.push(Var {
                derivative_of: Some(vars.len() - 1),
                ..local(
                    vr + 1,
                    format!("der({name})"),
                    f[3],
                    format!("time derivative of {name}"),
                )
            });
            continue;
        }
        if !l.contains('|') {
            let (k, v) = l
                .split_once('=')
                .unwrap_or_else(|| fail(line, "expected key = value"));
            keys.insert(k.trim().to_string(), v.trim().to_string());
            continue;
        }
        let f: Vec<&str> = l.split('|').map(str::trim).collect();
        if f.len() != 9 {
            fail(line, &format!("expected 9 fields, found {}", f.len()));
        }
        let vr: usize = f[0]
            .parse()
            .unwrap_or_else(|_| fail(line, "bad value reference"));
        let enum_type = f[4].strip_prefix("enum ").map(|t| {
            enums
                .iter()
                .position(|e| e.name == t.trim())
                .unwrap_or_else(|| fail(line, &format!("enumeration {t} is not declared")))
        });
        let expected = vars
            .iter()
            .filter(|v| v.enum_type.is_some() == enum_type.is_some())
            .count();
        if vr != expected {
            fail(
                line,
                &format!("value reference {vr} out of order: expected {expected} (Real and Enumeration variables are numbered separately)"),
            );
        }
        let name = f[1].to_string();
        if vars.iter().any(|v| v.name == name) {
            fail(line, &format!("duplicate variable name {name}"));
        }
        let ok_name = name.split('.').all(|p| {
            p.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        });
        if !ok_name {
            fail(
                line,
                &format!("name {name} breaks the structured naming convention"),
            );
        }
        let (causality, variability) = (f[2].to_string(), f[3].to_string());
        match (causality.as_str(), variability.as_str()) {
            ("input", "continuous") | ("output", "continuous") => {}
            ("parameter", "fixed") | ("parameter", "tunable") => {}
            (c, v) => fail(line, &format!("unsupported causality/variability {c}/{v}")),
        }
        let unit = f[4].to_string();
        if let Some(e) = enum_type {
            if causality != "parameter" || !f[6].is_empty() || !f[7].is_empty() {
                fail(line, "enumerations are parameters, without min/max");
            }
            if !enums[e].items.iter().any(|it| it.0 == f[5]) {
                fail(
                    line,
                    &format!("start {} is not an item of {}", f[5], enums[e].name),
                );
            }
            let items: Vec<String> = enums[e]
                .items
                .iter()
                .enumerate()
                .map(|(k, (n, d))| format!("{} = {n} ({d})", k + 1))
                .collect();
            vars.push(Var {
                vr,
                enum_type,
                name,
                causality,
                variability,
                unit: String::new(),
                start: Some(f[5].to_string()),
                min: None,
                max: None,
                description: format!("{}: {}", f[8], items.join("; ")),
                nominal: None,
                derivative_of: None,
            });
            continue;
        }
        if !UNITS.iter().any(|u| u.0 == unit) {
            fail(
                line,
                &format!("unit {unit} is not declared in build.rs UNITS"),
            );
        }
        let start = (!f[5].is_empty()).then(|| f[5].to_string());
        if (causality == "output") == start.is_some() {
            fail(
                line,
                "outputs are calculated (no start); inputs and parameters need one",
            );
        }
        let min = (!f[6].is_empty()).then(|| match f[6].strip_prefix('(') {
            Some(m) => (m.to_string(), true),
            None => (f[6].to_string(), false),
        });
        let max = (!f[7].is_empty()).then(|| f[7].to_string());
        if let Some(s) = &start {
            let s = number(line, "start", s);
            if let Some((m, excl)) = &min {
                let m = number(line, "min", m);
                if s < m || (*excl && s == m) {
                    fail(line, "start below min");
                }
            }
            if let Some(m) = &max {
                if s > number(line, "max", m) {
                    fail(line, "start above max");
                }
            }
        }
        vars.push(Var {
            vr,
            enum_type: None,
            name,
            causality,
            variability,
            unit,
            start,
            min,
            max,
            description: f[8].to_string(),
            nominal: None,
            derivative_of: None,
        });
    }
    let key = |k: &str| {
        keys.get(k)
            .cloned()
            .unwrap_or_else(|| fail(0, &format!("missing key {k}")))
    };
    let (model_name, model_id, description) =
        (key("modelName"), key("modelIdentifier"), key("description"));
    let de: Vec<String> = key("defaultExperiment")
        .split_whitespace()
        .map(String::from)
        .collect();
    if de.len() != 4 {
        fail(0, "defaultExperiment = start stop tolerance stepSize");
    }

    let mut seed = text.clone();
    seed.push_str(env!("CARGO_PKG_VERSION"));
    for (n, _) in LOG_CATEGORIES {
        seed.push_str(n);
    }
    let (h1, h2) = (
        fnv1a(seed.as_bytes(), 0xcbf29ce484222325),
        fnv1a(seed.as_bytes(), 0x84222325cbf29ce4),
    );
    let guid = format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        h1 >> 32,
        (h1 >> 16) & 0xffff,
        h1 & 0xffff,
        h2 >> 48,
        h2 & 0xffff_ffff_ffff
    );

    // A modelDescription.xml, in the element order of fmi2ModelDescription.xsd, listing the
    // variables `shown` lets through (ModelStructure indices are positions in that list).
    let model_description = |model_name: &str,
                             guid: &str,
                             description: &str,
                             de: &[String],
                             shown: &dyn Fn(&Var) -> bool|
     -> String {
        let listed: Vec<(usize, &Var)> =
            vars.iter().enumerate().filter(|(_, v)| shown(v)).collect();
        let mut position = vec![0; vars.len()];
        for (k, (i, _)) in listed.iter().enumerate() {
            position[*i] = k + 1;
        }
        let mut x = String::new();
        let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let _ = writeln!(
            x,
            r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{guid}" description="{}" generationTool="{} {}" variableNamingConvention="structured" numberOfEventIndicators="{}">"#,
            xml_escape(model_name),
            xml_escape(description),
            env!("CARGO_PKG_NAME"),
            env!("CARGO_PKG_VERSION"),
            indicators.len()
        );
        // One model behind both interfaces. The FMU never needs fmi2CompletedIntegratorStep (no
        // delay buffers or dynamic state selection), so the master may skip it.
        let _ = writeln!(
            x,
            r#"  <ModelExchange modelIdentifier="{model_id}" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>"#
        );
        let _ = writeln!(
            x,
            r#"  <CoSimulation modelIdentifier="{model_id}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="1" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>"#
        );
        let _ = writeln!(x, "  <UnitDefinitions>");
        for (name, e, display) in UNITS {
            let mut base = String::new();
            for (exp, n) in e.iter().zip(["kg", "m", "s", "A", "rad"]) {
                if *exp != 0 {
                    let _ = write!(base, r#" {n}="{exp}""#);
                }
            }
            let _ = writeln!(x, r#"    <Unit name="{}">"#, xml_escape(name));
            let _ = writeln!(x, r#"      <BaseUnit{base}/>"#);
            if let Some((d, factor)) = display {
                let _ = writeln!(
                    x,
                    r#"      <DisplayUnit name="{}" factor="{factor:?}"/>"#,
                    xml_escape(d)
                );
            }
            let _ = writeln!(x, "    </Unit>");
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
        let _ = writeln!(x, "  <LogCategories>");
        for (n, d) in LOG_CATEGORIES {
            let _ = writeln!(
                x,
                r#"    <Category name="{n}" description="{}"/>"#,
                xml_escape(d)
            );
        }
        let _ = writeln!(x, "  </LogCategories>");
        let _ = writeln!(
            x,
            r#"  <DefaultExperiment startTime="{}" stopTime="{}" tolerance="{}" stepSize="{}"/>"#,
            de[0], de[1], de[2], de[3]
        );
        let _ = writeln!(x, "  <ModelVariables>");
        for (_, v) in &listed {
            let initial = match v.causality.as_str() {
                "output" | "local" => r#" initial="calculated""#,
                "parameter" => r#" initial="exact""#,
                _ => "",
            };
            let _ = writeln!(
                x,
                r#"    <ScalarVariable name="{}" valueReference="{}" causality="{}" variability="{}"{initial} description="{}">"#,
                v.name,
                v.vr,
                v.causality,
                v.variability,
                xml_escape(&v.description)
            );
            if let Some(e) = v.enum_type {
                // An Integer with min/max rather than an Enumeration: libcosim (0.0.6) does not
                // list Enumeration variables at all, so a libcosim user could not choose a mode.
                let et = &enums[e];
                let k = et
                    .items
                    .iter()
                    .position(|it| Some(&it.0) == v.start.as_ref())
                    .unwrap_or(0)
                    + 1;
                let _ = writeln!(
                    x,
                    "      <Integer start=\"{k}\" min=\"1\" max=\"{}\"/>\n    </ScalarVariable>",
                    et.items.len()
                );
                continue;
            }
            let mut attrs = format!(r#" unit="{}""#, xml_escape(&v.unit));
            if let Some((_, _, Some((d, _)))) = UNITS.iter().find(|u| u.0 == v.unit) {
                let _ = write!(attrs, r#" displayUnit="{}""#, xml_escape(d));
            }
            if let Some(s) = &v.start {
                let _ = write!(attrs, r#" start="{s}""#);
            }
            if let Some((m, _)) = &v.min {
                let _ = write!(attrs, r#" min="{m}""#);
            }
            if let Some(m) = &v.max {
                let _ = write!(attrs, r#" max="{m}""#);
            }
            if let Some(n) = &v.nominal {
                // A state the FMU projects at events (v = 0 at a stop, y = stroke, ...).
                let _ = write!(attrs, r#" nominal="{n}" reinit="true""#);
            }
            if let Some(k) = v.derivative_of {
                let _ = write!(attrs, r#" derivative="{}""#, position[k]);
            }
            let _ = writeln!(x, "      <Real{attrs}/>\n    </ScalarVariable>");
        }
        let _ = writeln!(x, "  </ModelVariables>");
        let _ = writeln!(x, "  <ModelStructure>");
        // ModelStructure indices are 1-based positions in ModelVariables.
        let outputs: Vec<usize> = listed
            .iter()
            .map(|(_, v)| *v)
            .enumerate()
            .filter(|(_, v)| v.causality == "output")
            .map(|(i, _)| i + 1)
            .collect();
        let _ = writeln!(x, "    <Outputs>");
        for i in &outputs {
            let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
        }
        let _ = writeln!(x, "    </Outputs>");
        let derivatives: Vec<usize> = listed
            .iter()
            .map(|(_, v)| *v)
            .enumerate()
            .filter(|(_, v)| v.derivative_of.is_some())
            .map(|(i, _)| i + 1)
            .collect();
        let _ = writeln!(x, "    <Derivatives>");
        for i in &derivatives {
            let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
        }
        let _ = writeln!(x, "    </Derivatives>");
        // The initial unknowns: the calculated outputs, states and derivatives (no calculated
        // parameters), in index order; no dependencies listed (they may depend on every start value).
        let initial: Vec<usize> = listed
            .iter()
            .map(|(_, v)| *v)
            .enumerate()
            .filter(|(_, v)| matches!(v.causality.as_str(), "output" | "local"))
            .map(|(i, _)| i + 1)
            .collect();
        let _ = writeln!(x, "    <InitialUnknowns>");
        for i in &initial {
            let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
        }
        let _ = writeln!(x, "    </InitialUnknowns>");
        let _ = writeln!(x, "  </ModelStructure>");
        let _ = writeln!(x, "</fmiModelDescription>");
        x
    };
    let x = model_description(&model_name, &guid, &description, &de, &|_| true);
    // Each variant: its own GUID and XML, the preset enumeration variable and the hidden
    // prefixes left out (value references stay those of the table).
    let mut variant_rows = String::new();
    let mut variant_xml = Vec::new();
    for VariantDecl {
        name,
        var,
        item,
        de: vde,
        hidden,
        description: vdescription,
    } in &variants
    {
        let v = vars
            .iter()
            .find(|v| &v.name == var && v.enum_type.is_some())
            .unwrap_or_else(|| {
                fail(
                    0,
                    &format!("variant {name}: {var} is not an enumeration variable"),
                )
            });
        let et = &enums[v.enum_type.expect("enumeration")];
        let k = et
            .items
            .iter()
            .position(|it| &it.0 == item)
            .unwrap_or_else(|| {
                fail(
                    0,
                    &format!("variant {name}: {item} is not an item of {}", et.name),
                )
            })
            + 1;
        let h = fnv1a(name.as_bytes(), h1 ^ h2);
        let vguid = format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            h >> 32,
            (h >> 16) & 0xffff,
            h & 0xffff,
            h2 >> 48,
            h1 & 0xffff_ffff_ffff
        );
        let shown =
            |w: &Var| w.name != *var && !hidden.iter().any(|p| w.name.starts_with(p.as_str()));
        variant_xml.push((
            name.clone(),
            model_description(name, &vguid, vdescription, vde, &shown),
        ));
        let _ = writeln!(
            variant_rows,
            "    Variant {{ model_name: {name:?}, token: {vguid:?}, enums: &[({}, {k})], model_description: include_str!(concat!(env!(\"OUT_DIR\"), \"/{name}.xml\")), stop_time: {:?} }},",
            v.vr,
            number(0, "stopTime", &vde[1])
        );
    }

    // The Rust table.
    let mut r = String::new();
    let _ = writeln!(r, "// Generated by build.rs from {SOURCE}. Do not edit.");
    let _ = writeln!(r, "pub const MODEL_IDENTIFIER: &str = {model_id:?};");
    let _ = writeln!(r, "pub const INSTANTIATION_TOKEN: &str = {guid:?};");
    let _ = writeln!(
        r,
        "pub const DEFAULT_START_TIME: f64 = {:?};",
        number(0, "startTime", &de[0])
    );
    let _ = writeln!(
        r,
        "pub const DEFAULT_STOP_TIME: f64 = {:?};",
        number(0, "stopTime", &de[1])
    );
    let _ = writeln!(
        r,
        "pub const DEFAULT_TOLERANCE: f64 = {:?};",
        number(0, "tolerance", &de[2])
    );
    let _ = writeln!(
        r,
        "pub const DEFAULT_STEP_SIZE: f64 = {:?};",
        number(0, "stepSize", &de[3])
    );
    let reals: Vec<&Var> = vars.iter().filter(|v| v.enum_type.is_none()).collect();
    let _ = writeln!(r, "pub const VARIABLES: &[Variable] = &[");
    for v in &reals {
        let causality = match v.causality.as_str() {
            "input" => "Causality::Input",
            "output" => "Causality::Output",
            "local" => "Causality::Local",
            _ => "Causality::Parameter",
        };
        let variability = match v.variability.as_str() {
            "continuous" => "Variability::Continuous",
            "tunable" => "Variability::Tunable",
            _ => "Variability::Fixed",
        };
        let start = v.start.as_deref().map_or(0.0, |s| number(0, "start", s));
        let (min, min_exclusive) = v.min.as_ref().map_or((f64::NEG_INFINITY, false), |(m, e)| {
            (number(0, "min", m), *e)
        });
        let max = v
            .max
            .as_deref()
            .map_or(f64::INFINITY, |m| number(0, "max", m));
        let _ = writeln!(
            r,
            "    Variable {{ vr: {}, name: {:?}, causality: {causality}, variability: {variability}, unit: {:?}, start: {start:?}, min: {}, min_exclusive: {min_exclusive}, max: {}, description: {:?} }},",
            v.vr,
            v.name,
            v.unit,
            if min.is_finite() { format!("{min:?}") } else { "f64::NEG_INFINITY".into() },
            if max.is_finite() { format!("{max:?}") } else { "f64::INFINITY".into() },
            v.description,
        );
    }
    let _ = writeln!(r, "];");
    let _ = writeln!(
        r,
        "/// Value references, one constant per variable ([`VARIABLES`] index = value reference)."
    );
    let _ = writeln!(r, "pub mod vr {{");
    for v in &reals {
        let konst = match v.derivative_of {
            Some(k) => format!("DER_{}", rust_const(&vars[k].name)),
            None => rust_const(&v.name),
        };
        let _ = writeln!(
            r,
            "    /// `{}` \\[{}\\]: {}",
            v.name,
            v.unit,
            v.description.replace('[', "(").replace(']', ")")
        );
        let _ = writeln!(r, "    pub const {konst}: usize = {};", v.vr);
    }
    let _ = writeln!(r, "}}");
    let states: Vec<(usize, &Var)> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.nominal.is_some())
        .collect();
    let _ = writeln!(
        r,
        "/// The continuous states (model exchange), in state-vector order."
    );
    let _ = writeln!(r, "pub const STATES: &[StateVariable] = &[");
    for (k, v) in &states {
        let der = vars
            .iter()
            .find(|d| d.derivative_of == Some(*k))
            .map_or(0, |d| d.vr);
        let _ = writeln!(
            r,
            "    StateVariable {{ vr: {}, der_vr: {der}, name: {:?}, nominal: {:?} }},",
            v.vr,
            v.name,
            number(0, "nominal", v.nominal.as_deref().unwrap_or("1"))
        );
    }
    let _ = writeln!(r, "];");
    let _ = writeln!(r, "pub const N_STATES: usize = {};", states.len());
    let _ = writeln!(r, "/// Positions in the state vector.");
    let _ = writeln!(r, "pub mod state {{");
    for (i, (_, v)) in states.iter().enumerate() {
        let _ = writeln!(r, "    /// `{}`: {}", v.name, v.description);
        let _ = writeln!(r, "    pub const {}: usize = {i};", rust_const(&v.name));
    }
    let _ = writeln!(r, "}}");
    let _ = writeln!(
        r,
        "/// The event indicators (model exchange): (name, description), in order."
    );
    let _ = writeln!(r, "pub const EVENT_INDICATORS: &[(&str, &str)] = &[");
    for (n, d) in &indicators {
        let _ = writeln!(r, "    ({n:?}, {d:?}),");
    }
    let _ = writeln!(r, "];");
    let _ = writeln!(
        r,
        "pub const N_EVENT_INDICATORS: usize = {};",
        indicators.len()
    );
    let _ = writeln!(r, "/// Positions in the event-indicator vector.");
    let _ = writeln!(r, "pub mod indicator {{");
    for (i, (n, d)) in indicators.iter().enumerate() {
        let _ = writeln!(r, "    /// `{n}`: {d}");
        let _ = writeln!(r, "    pub const {}: usize = {i};", rust_const(n));
    }
    let _ = writeln!(r, "}}");
    let _ = writeln!(r, "/// Enumeration parameters (Integer value references).");
    let _ = writeln!(r, "pub const ENUM_VARIABLES: &[EnumVariable] = &[");
    for v in vars.iter().filter(|v| v.enum_type.is_some()) {
        let et = &enums[v.enum_type.unwrap_or(0)];
        let k = et
            .items
            .iter()
            .position(|it| Some(&it.0) == v.start.as_ref())
            .unwrap_or(0)
            + 1;
        let items: Vec<String> = et.items.iter().map(|i| format!("{:?}", i.0)).collect();
        let _ = writeln!(
            r,
            "    EnumVariable {{ vr: {}, name: {:?}, type_name: {:?}, items: &[{}], start: {k}, description: {:?} }},",
            v.vr,
            v.name,
            et.name,
            items.join(", "),
            v.description
        );
    }
    let _ = writeln!(r, "];");
    let _ = writeln!(
        r,
        "/// Integer value references of the enumeration parameters."
    );
    let _ = writeln!(r, "pub mod vr_enum {{");
    for v in vars.iter().filter(|v| v.enum_type.is_some()) {
        let _ = writeln!(r, "    /// `{}`: {}", v.name, v.description);
        let _ = writeln!(
            r,
            "    pub const {}: usize = {};",
            rust_const(&v.name),
            v.vr
        );
    }
    let _ = writeln!(r, "}}");
    for e in &enums {
        let _ = writeln!(r, "/// Items of the enumeration `{}`.", e.name);
        let _ = writeln!(r, "pub mod {} {{", e.name.to_ascii_lowercase());
        for (k, (n, d)) in e.items.iter().enumerate() {
            let _ = writeln!(r, "    /// {d}");
            let _ = writeln!(r, "    pub const {}: i32 = {};", rust_const(n), k + 1);
        }
        let _ = writeln!(r, "}}");
    }
    let _ = writeln!(
        r,
        "/// The variant FMUs: one per item of a structural enumeration, from this binary."
    );
    let _ = writeln!(r, "pub const VARIANTS: &[Variant] = &[\n{variant_rows}];");
    let _ = writeln!(r, "/// modelDescription.xml generated from the same table.");
    let _ = writeln!(r, "pub const MODEL_DESCRIPTION_XML: &str = include_str!(concat!(env!(\"OUT_DIR\"), \"/modelDescription.xml\"));");

    let out = std::env::var("OUT_DIR").expect("OUT_DIR");
    std::fs::write(Path::new(&out).join("modelDescription.xml"), x).expect("write XML");
    for (name, xml) in variant_xml {
        std::fs::write(Path::new(&out).join(format!("{name}.xml")), xml).expect("write XML");
    }
    std::fs::write(Path::new(&out).join("variables.rs"), r).expect("write table");
}
