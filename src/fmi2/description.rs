//! The model description (modelDescription.xml) built from a model's declarations with the
//! `fmi-schema` crate's FMI 2.0 types, and the GUID that ties an XML to the binary.
//!
//! fmi-schema 0.8's `<Real>` and `<Integer>` elements carry only `start`, `derivative` and
//! `reinit`, so unit, display unit, range and nominal go into a `<SimpleType>` per distinct
//! set of them, which the variable names with `declaredType` (FMI 2.0 §2.2.3: a variable takes
//! the attributes of its declared type). Enumerations are Integers whose type gives 1..=n.

use fmi_schema::fmi2 as xml;

use super::{
    Causality, EnumVariable, Experiment, StateVariable, Variability, Variable, LOG_CATEGORIES,
};

/// What the generic FMI layer implements (the capability flags of both interfaces).
fn model_exchange(identifier: &str) -> xml::ModelExchange {
    xml::ModelExchange {
        model_identifier: identifier.into(),
        needs_execution_tool: Some(false),
        completed_integrator_step_not_needed: Some(true),
        can_be_instantiated_only_once_per_process: Some(false),
        can_not_use_memory_management_functions: Some(true),
        can_get_and_set_fmu_state: Some(true),
        can_serialize_fmu_state: Some(true),
        provides_directional_derivative: Some(true),
        source_files: None,
    }
}

fn co_simulation(identifier: &str) -> xml::CoSimulation {
    xml::CoSimulation {
        model_identifier: identifier.into(),
        needs_execution_tool: Some(false),
        can_handle_variable_communication_step_size: Some(true),
        can_interpolate_inputs: Some(true),
        max_output_derivative_order: Some(1),
        can_run_asynchronuously: Some(false),
        can_be_instantiated_only_once_per_process: Some(false),
        can_not_use_memory_management_functions: Some(true),
        can_get_and_set_fmu_state: Some(true),
        can_serialize_fmu_state: Some(true),
        provides_directional_derivative: Some(false),
        source_files: None,
    }
}

/// Everything one model description is made of.
pub struct Facts<'a> {
    pub model_name: &'a str,
    pub model_identifier: &'a str,
    pub description: &'a str,
    pub version: &'a str,
    pub generation_tool: &'a str,
    pub token: &'a str,
    pub experiment: Experiment,
    /// (unit, display unit, factor).
    pub display_units: &'a [(&'a str, &'a str, f64)],
    pub variables: &'a [Variable],
    pub enums: &'a [EnumVariable],
    pub states: &'a [StateVariable],
    pub event_indicators: usize,
}

/// SI base-unit exponents [kg, m, s, A, rad] of a unit written with `.`, `/`, parentheses and
/// integer powers (`m3/(s.Pa)`, `N.m.s/rad`, `1/(m.s)`).
pub fn base_unit(unit: &str) -> Result<[i32; 5], String> {
    let mut p = UnitParser {
        s: unit.as_bytes(),
        i: 0,
    };
    let e = p.product()?;
    if p.i != p.s.len() {
        return Err(format!("unit {unit}: unexpected '{}'", p.s[p.i] as char));
    }
    Ok(e)
}

struct UnitParser<'a> {
    s: &'a [u8],
    i: usize,
}

impl UnitParser<'_> {
    fn product(&mut self) -> Result<[i32; 5], String> {
        let mut e = self.factor()?;
        while self.i < self.s.len() && matches!(self.s[self.i], b'.' | b'/') {
            let sign = if self.s[self.i] == b'/' { -1 } else { 1 };
            self.i += 1;
            let f = self.factor()?;
            for k in 0..5 {
                e[k] += sign * f[k];
            }
        }
        Ok(e)
    }

    fn factor(&mut self) -> Result<[i32; 5], String> {
        if self.s.get(self.i) == Some(&b'(') {
            self.i += 1;
            let e = self.product()?;
            if self.s.get(self.i) != Some(&b')') {
                return Err("unit: missing ')'".into());
            }
            self.i += 1;
            return Ok(e);
        }
        let start = self.i;
        while self.i < self.s.len() && self.s[self.i].is_ascii_alphabetic() {
            self.i += 1;
        }
        let symbol = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
        let digits = self.i;
        while self.i < self.s.len() && self.s[self.i].is_ascii_digit() {
            self.i += 1;
        }
        let digits = std::str::from_utf8(&self.s[digits..self.i]).unwrap_or("");
        if symbol.is_empty() {
            // The dimensionless "1".
            return match digits {
                "1" => Ok([0; 5]),
                _ => Err(format!("unit: a number {digits} where a symbol belongs")),
            };
        }
        let power: i32 = if digits.is_empty() {
            1
        } else {
            digits.parse().map_err(|_| "unit: bad power".to_string())?
        };
        let base = symbol_exponents(symbol)?;
        Ok(base.map(|x| x * power))
    }
}

/// [kg, m, s, A, rad] of one unit symbol.
fn symbol_exponents(symbol: &str) -> Result<[i32; 5], String> {
    Ok(match symbol {
        "kg" => [1, 0, 0, 0, 0],
        "m" => [0, 1, 0, 0, 0],
        "s" => [0, 0, 1, 0, 0],
        "A" => [0, 0, 0, 1, 0],
        "rad" => [0, 0, 0, 0, 1],
        "N" => [1, 1, -2, 0, 0],
        "Pa" => [1, -1, -2, 0, 0],
        "W" => [1, 2, -3, 0, 0],
        "V" => [1, 2, -3, -1, 0],
        "Wb" => [1, 2, -2, -1, 0],
        "Ohm" => [1, 2, -3, -2, 0],
        "H" => [1, 2, -2, -2, 0],
        "Hz" => [0, 0, -1, 0, 0],
        _ => {
            return Err(format!(
                "unit symbol {symbol} is not known to the FMI layer"
            ))
        }
    })
}

fn xml_base_unit(e: [i32; 5]) -> xml::BaseUnit {
    let nz = |x: i32| (x != 0).then_some(x);
    xml::BaseUnit {
        kg: nz(e[0]),
        m: nz(e[1]),
        s: nz(e[2]),
        a: nz(e[3]),
        rad: nz(e[4]),
        ..Default::default()
    }
}

/// A short decimal for type names: 1e9, 0.012, 3e-6.
pub fn short_number(x: f64) -> String {
    let plain = format!("{x}");
    let exp = format!("{x:e}");
    if exp.len() < plain.len() {
        exp
    } else {
        plain
    }
}

/// The attributes a Real variable takes from its declared type.
#[derive(PartialEq)]
struct RealType {
    unit: String,
    display_unit: Option<String>,
    min: Option<f64>,
    max: Option<f64>,
    nominal: Option<f64>,
}

impl RealType {
    fn name(&self) -> String {
        let mut n = self.unit.clone();
        if self.min.is_some() || self.max.is_some() {
            let lim = |x: Option<f64>| x.map(short_number).unwrap_or_default();
            n.push_str(&format!(" [{}, {}]", lim(self.min), lim(self.max)));
        }
        if let Some(x) = self.nominal {
            n.push_str(&format!(" ~{}", short_number(x)));
        }
        n
    }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn display_unit_of(facts: &Facts, unit: &str, declared: &str) -> Option<String> {
    if !declared.is_empty() {
        return Some(declared.into());
    }
    facts
        .display_units
        .iter()
        .find(|(u, _, _)| *u == unit)
        .map(|(_, d, _)| d.to_string())
}

fn causality(c: Causality) -> xml::Causality {
    match c {
        Causality::Input => xml::Causality::Input,
        Causality::Output => xml::Causality::Output,
        Causality::Parameter => xml::Causality::Parameter,
        Causality::Local => xml::Causality::Local,
    }
}

fn variability(v: Variability) -> xml::Variability {
    match v {
        Variability::Continuous => xml::Variability::Continuous,
        Variability::Tunable => xml::Variability::Tunable,
        Variability::Fixed => xml::Variability::Fixed,
    }
}

/// The description of an enumeration variable, its items spelled out.
pub fn enum_description(e: &EnumVariable) -> String {
    let items: Vec<String> = e
        .items
        .iter()
        .zip(e.item_descriptions)
        .enumerate()
        .map(|(k, (n, d))| format!("{} = {n} ({d})", k + 1))
        .collect();
    format!("{}: {}", e.description, items.join("; "))
}

/// One listed variable before it becomes XML.
struct Row {
    sv: xml::ScalarVariable,
    real_type: Option<RealType>,
}

fn real_row(facts: &Facts, v: &Variable) -> Row {
    let with_start = matches!(v.causality, Causality::Input | Causality::Parameter);
    let initial = match v.causality {
        Causality::Parameter => Some(xml::Initial::Exact),
        Causality::Output => Some(xml::Initial::Calculated),
        _ => None,
    };
    Row {
        sv: xml::ScalarVariable {
            name: v.name.into(),
            value_reference: v.vr,
            description: Some(v.description.into()),
            causality: causality(v.causality),
            variability: Some(variability(v.variability)),
            initial,
            elem: xml::ScalarVariableElement::Real(xml::Real {
                start: with_start.then_some(v.start),
                ..Default::default()
            }),
        },
        real_type: Some(RealType {
            unit: v.unit.into(),
            display_unit: display_unit_of(facts, v.unit, v.display_unit),
            min: finite(v.min),
            max: finite(v.max),
            nominal: None,
        }),
    }
}

fn state_rows(facts: &Facts, s: &StateVariable) -> [Row; 2] {
    let local = |name: String, vr, description: String, unit: &str, nominal, reinit, der| Row {
        sv: xml::ScalarVariable {
            name,
            value_reference: vr,
            description: Some(description),
            causality: xml::Causality::Local,
            variability: Some(xml::Variability::Continuous),
            initial: Some(xml::Initial::Calculated),
            elem: xml::ScalarVariableElement::Real(xml::Real {
                reinit,
                derivative: der,
                ..Default::default()
            }),
        },
        real_type: Some(RealType {
            unit: unit.into(),
            display_unit: display_unit_of(facts, unit, ""),
            min: None,
            max: None,
            nominal,
        }),
    };
    [
        local(
            s.name.into(),
            s.vr,
            s.description.into(),
            s.unit,
            Some(s.nominal),
            Some(true),
            None,
        ),
        local(
            format!("der({})", s.name),
            s.der_vr,
            format!("time derivative of {}", s.name),
            s.der_unit,
            None,
            None,
            // Filled in once the state's index is known.
            Some(0),
        ),
    ]
}

fn enum_row(e: &EnumVariable) -> Row {
    Row {
        sv: xml::ScalarVariable {
            name: e.name.into(),
            value_reference: e.vr,
            description: Some(enum_description(e)),
            causality: xml::Causality::Parameter,
            variability: Some(xml::Variability::Fixed),
            initial: Some(xml::Initial::Exact),
            elem: xml::ScalarVariableElement::Integer(xml::Integer {
                declared_type: Some(e.type_name.into()),
                start: Some(e.start),
            }),
        },
        real_type: None,
    }
}

/// The rows in XML order: Reals by value reference (states and their derivatives among
/// them), then the Integers; only those `keep` accepts by name.
fn rows(facts: &Facts, keep: &dyn Fn(&str) -> bool) -> Vec<Row> {
    let mut reals: Vec<(u32, Row)> = Vec::new();
    for v in facts.variables {
        if facts
            .states
            .iter()
            .any(|s| s.vr == v.vr || s.der_vr == v.vr)
        {
            continue;
        }
        if keep(v.name) {
            reals.push((v.vr, real_row(facts, v)));
        }
    }
    for s in facts.states {
        let [x, dx] = state_rows(facts, s);
        reals.push((s.vr, x));
        reals.push((s.der_vr, dx));
    }
    reals.sort_by_key(|(vr, _)| *vr);
    let mut rows: Vec<Row> = reals.into_iter().map(|(_, r)| r).collect();
    // Each derivative names its state by (1-based) index.
    for s in facts.states {
        let state = rows
            .iter()
            .position(|r| r.sv.value_reference == s.vr && r.real_type.is_some())
            .unwrap();
        if let Some(r) = rows
            .iter_mut()
            .find(|r| r.sv.value_reference == s.der_vr && r.real_type.is_some())
        {
            if let xml::ScalarVariableElement::Real(real) = &mut r.sv.elem {
                real.derivative = Some(state as u32 + 1);
            }
        }
    }
    rows.extend(facts.enums.iter().filter(|e| keep(e.name)).map(enum_row));
    rows
}

fn unit_definitions(facts: &Facts, rows: &[Row]) -> Result<xml::UnitDefinitions, String> {
    let mut units: Vec<xml::Fmi2Unit> = Vec::new();
    for r in rows.iter().filter_map(|r| r.real_type.as_ref()) {
        if units.iter().any(|u| u.name == r.unit) {
            continue;
        }
        let display_unit = facts
            .display_units
            .iter()
            .filter(|(u, _, _)| *u == r.unit)
            .map(|(_, d, k)| xml::DisplayUnit {
                name: d.to_string(),
                factor: Some(*k),
                ..Default::default()
            })
            .collect();
        units.push(xml::Fmi2Unit {
            name: r.unit.clone(),
            base_unit: Some(xml_base_unit(base_unit(&r.unit)?)),
            display_unit,
        });
    }
    Ok(xml::UnitDefinitions { units })
}

/// The simple types the rows use, and each Real row's `declaredType` set to its type.
fn type_definitions(facts: &Facts, rows: &mut [Row]) -> xml::TypeDefinitions {
    let mut types: Vec<xml::SimpleType> = Vec::new();
    let mut seen: Vec<String> = Vec::new();
    for r in rows.iter_mut() {
        let Some(t) = &r.real_type else { continue };
        let name = t.name();
        if let xml::ScalarVariableElement::Real(real) = &mut r.sv.elem {
            real.declared_type = Some(name.clone());
        }
        if seen.contains(&name) {
            continue;
        }
        seen.push(name.clone());
        types.push(xml::SimpleType {
            name,
            description: None,
            elem: xml::SimpleTypeElement::Real(xml::RealAttributes {
                unit: Some(t.unit.clone()),
                display_unit: t.display_unit.clone(),
                min: t.min,
                max: t.max,
                nominal: t.nominal,
                ..Default::default()
            }),
        });
    }
    for e in facts.enums {
        if seen.iter().any(|s| s == e.type_name) {
            continue;
        }
        seen.push(e.type_name.into());
        types.push(xml::SimpleType {
            name: e.type_name.into(),
            description: Some(e.items.join(", ")),
            elem: xml::SimpleTypeElement::Integer(xml::IntegerAttributes {
                min: Some(1.0),
                max: Some(e.items.len() as f64),
                ..Default::default()
            }),
        });
    }
    // Only the enumeration types some listed Integer uses.
    types.retain(|t| match t.elem {
        xml::SimpleTypeElement::Integer(_) => rows.iter().any(|r| {
            matches!(&r.sv.elem, xml::ScalarVariableElement::Integer(i)
                if i.declared_type.as_deref() == Some(t.name.as_str()))
        }),
        _ => true,
    });
    xml::TypeDefinitions { types }
}

fn unknowns(rows: &[Row], pick: impl Fn(&Row) -> bool) -> Vec<xml::Fmi2VariableDependency> {
    rows.iter()
        .enumerate()
        .filter(|(_, r)| pick(r))
        .map(|(i, _)| xml::Fmi2VariableDependency {
            index: i as u32 + 1,
            ..Default::default()
        })
        .collect()
}

fn is_derivative(r: &Row) -> bool {
    matches!(&r.sv.elem, xml::ScalarVariableElement::Real(x) if x.derivative.is_some())
}

/// Outputs, state derivatives, and the initial unknowns: the calculated outputs, states and
/// derivatives, without dependencies listed (they may depend on every start value).
fn model_structure(rows: &[Row]) -> xml::ModelStructure {
    xml::ModelStructure {
        outputs: xml::Outputs {
            unknowns: unknowns(rows, |r| r.sv.causality == xml::Causality::Output),
        },
        derivatives: xml::Derivatives {
            unknowns: unknowns(rows, is_derivative),
        },
        initial_unknowns: xml::InitialUnknowns {
            unknowns: unknowns(rows, |r| {
                matches!(
                    r.sv.causality,
                    xml::Causality::Output | xml::Causality::Local
                )
            }),
        },
    }
}

/// The model description of the variables `keep` accepts by name.
pub fn model_description(
    facts: &Facts,
    keep: &dyn Fn(&str) -> bool,
) -> Result<xml::Fmi2ModelDescription, String> {
    let mut rows = rows(facts, keep);
    let units = unit_definitions(facts, &rows)?;
    let types = type_definitions(facts, &mut rows);
    let structure = model_structure(&rows);
    let e = facts.experiment;
    Ok(xml::Fmi2ModelDescription {
        fmi_version: "2.0".into(),
        model_name: facts.model_name.into(),
        guid: facts.token.into(),
        description: Some(facts.description.into()),
        version: Some(facts.version.into()),
        generation_tool: Some(facts.generation_tool.into()),
        variable_naming_convention: Some("structured".into()),
        number_of_event_indicators: Some(facts.event_indicators as u32),
        model_exchange: Some(model_exchange(facts.model_identifier)),
        co_simulation: Some(co_simulation(facts.model_identifier)),
        log_categories: Some(xml::LogCategories {
            categories: LOG_CATEGORIES
                .iter()
                .map(|(n, d)| xml::Category {
                    name: n.to_string(),
                    description: Some(d.to_string()),
                })
                .collect(),
        }),
        default_experiment: Some(xml::DefaultExperiment {
            start_time: Some(e.start_time),
            stop_time: Some(e.stop_time),
            tolerance: Some(e.tolerance),
            step_size: Some(e.step_size),
        }),
        unit_definitions: Some(units),
        type_definitions: Some(types),
        model_variables: xml::ModelVariables {
            variables: rows.into_iter().map(|r| r.sv).collect(),
        },
        model_structure: structure,
        ..Default::default()
    })
}

/// The FMI 2.0 GUID format of a 128-bit hash of `text` (two FNV-1a 64 passes): any change of
/// what the model description declares changes it.
pub fn token(text: &str) -> String {
    let fnv = |basis: u64| {
        text.bytes()
            .fold(basis, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3))
    };
    let (a, b) = (fnv(0xcbf29ce484222325), fnv(0x84222325cbf29ce4));
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// The XML text of a model description (fmi-schema's serializer), one element per line so
/// that a checked-in copy diffs line by line, and the root's children in the order of the
/// FMI 2.0 schema's sequence: fmi-schema 0.8 writes LogCategories and DefaultExperiment before
/// UnitDefinitions, which fmpy's schema validation refuses. The layout only adds whitespace
/// between elements, which the schema ignores.
pub fn to_xml(md: &xml::Fmi2ModelDescription) -> Result<String, String> {
    let flat = fmi_schema::serialize(md, false).map_err(|e| e.to_string())?;
    let (head, mut children, tail) = lines(&flat)?;
    const ORDER: [&str; 9] = [
        "ModelExchange",
        "CoSimulation",
        "UnitDefinitions",
        "TypeDefinitions",
        "LogCategories",
        "DefaultExperiment",
        "VendorAnnotations",
        "ModelVariables",
        "ModelStructure",
    ];
    children.sort_by_key(|(name, _)| ORDER.iter().position(|o| o == name).unwrap_or(ORDER.len()));
    let mut out = head;
    for (_, block) in children {
        out.push_str(&block);
    }
    out.push_str(&tail);
    Ok(out)
}

/// The XML laid out one element per line, indented by depth, split into what precedes the
/// root's children, each child's block with its element name, and the root's end tag.
#[allow(clippy::type_complexity)]
fn lines(flat: &str) -> Result<(String, Vec<(String, String)>, String), String> {
    use xmlparser::{ElementEnd, Token, Tokenizer};
    let (mut head, mut tail) = (String::new(), String::new());
    let mut children: Vec<(String, String)> = Vec::new();
    let mut depth = 0usize;
    let mut open: Option<(usize, String)> = None;
    for token in Tokenizer::from(flat) {
        let token = token.map_err(|e| format!("model description XML: {e}"))?;
        let (text, opens, closes, name) = match token {
            Token::Declaration { span, .. } => (span.as_str().to_string(), false, false, None),
            Token::ElementStart { span, local, .. } => {
                open = Some((span.start(), local.as_str().to_string()));
                continue;
            }
            Token::ElementEnd { end, span } => {
                let (start, name) = open.take().unwrap_or((span.start(), String::new()));
                let text = flat[start..span.end()].to_string();
                match end {
                    ElementEnd::Open => (text, true, false, Some(name)),
                    ElementEnd::Empty => (text, false, false, Some(name)),
                    ElementEnd::Close(_, local) => (
                        span.as_str().to_string(),
                        false,
                        true,
                        Some(local.as_str().to_string()),
                    ),
                }
            }
            Token::Attribute { .. } => continue,
            Token::Text { text } if text.as_str().trim().is_empty() => continue,
            t => return Err(format!("model description XML: unexpected {t:?}")),
        };
        if closes {
            depth = depth.saturating_sub(1);
        }
        let line = format!("{}{text}\n", "  ".repeat(depth));
        match (depth, closes) {
            (0, false) => head.push_str(&line),
            (0, true) => tail.push_str(&line),
            (1, false) => children.push((name.unwrap_or_default(), line)),
            _ => children
                .last_mut()
                .ok_or("model description XML: text outside the root")?
                .1
                .push_str(&line),
        }
        if opens {
            depth += 1;
        }
    }
    Ok((head, children, tail))
}
