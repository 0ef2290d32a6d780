//! The FMI 3.0 model description, written from the checked FMI 2.0 one:
//! the same names, value references, units, display units, descriptions,
//! enumerations, start values and dependencies, in FMI 3.0's form (Float64,
//! Enumeration, Boolean; ModelStructure by value reference), plus what FMI 3.0
//! adds: the independent variable `time` and the Co-Simulation capabilities
//! of the FMI 3.0 face (early return, event mode).

use crate::{BaseType, Causality, Initial, ModelDescription, Start, Variability, Variable};
use std::fmt::Write as _;

/// Value reference of the independent variable `time` (FMI 3.0 only; FMI
/// 2.0 value references start at 1, so it is free there too).
pub const TIME_VR: u32 = 0;

/// The capabilities of the FMI 3.0 face that FMI 2.0 has no attribute for.
const FMI3_CAPABILITIES: &[(&str, &str)] = &[
    ("hasEventMode", "true"),
    ("mightReturnEarlyFromDoStep", "true"),
    ("canReturnEarlyAfterIntermediateUpdate", "false"),
    ("providesIntermediateUpdate", "false"),
    ("providesEvaluateDiscreteStates", "false"),
    ("providesAdjointDerivatives", "false"),
];

/// FMI 2.0 CoSimulation attributes and their FMI 3.0 names; those not
/// listed have no FMI 3.0 counterpart.
const RENAMED: &[(&str, &str)] = &[
    ("modelIdentifier", "modelIdentifier"),
    ("needsExecutionTool", "needsExecutionTool"),
    ("canHandleVariableCommunicationStepSize", "canHandleVariableCommunicationStepSize"),
    ("maxOutputDerivativeOrder", "maxOutputDerivativeOrder"),
    ("canBeInstantiatedOnlyOncePerProcess", "canBeInstantiatedOnlyOncePerProcess"),
    ("canGetAndSetFMUstate", "canGetAndSetFMUState"),
    ("canSerializeFMUstate", "canSerializeFMUState"),
    ("providesDirectionalDerivative", "providesDirectionalDerivatives"),
];

/// `s` for a double-quoted attribute: `'` stays as it is, so that a quoted
/// name reads as one ("'rad/s [rpm]'").
fn esc(s: &str) -> String {
    quick_xml::escape::partial_escape(s).replace('"', "&quot;").replace('\n', "&#10;")
}

fn attrs(pairs: &[(String, String)]) -> String {
    pairs.iter().map(|(k, v)| format!(" {k}=\"{}\"", esc(v))).collect()
}

/// 64-bit FNV-1a: the token only has to change when the description does.
fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325 ^ seed;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

const TOKEN_PLACEHOLDER: &str = "@instantiationToken@";

/// The instantiationToken: GUID-shaped, a hash of the FMI 2.0 GUID and of
/// the FMI 3.0 description itself, so that a binary and an XML from
/// different descriptions refuse each other, and it differs from the GUID.
pub fn instantiation_token(md: &ModelDescription) -> String {
    token_of(&body(md), &md.guid)
}

fn token_of(body: &str, guid: &str) -> String {
    let text = format!("{guid}\n{body}");
    let (a, b) = (fnv1a(text.as_bytes(), 0), fnv1a(text.as_bytes(), 0x9e37_79b9_7f4a_7c15));
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// The FMI 3.0 modelDescription.xml.
pub fn model_description(md: &ModelDescription) -> String {
    let body = body(md);
    body.replace(TOKEN_PLACEHOLDER, &token_of(&body, &md.guid))
}


fn variability(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// The Float64Type that carries a Real variable's unit, display unit and
/// nominal value, named by them ("'rad/s [rpm]'", "'rad, nominal 7.644'"):
/// FMI 3.0 allows these on the variable or on its type, and importers built
/// on fmi-schema 0.8 (the fmi crate) accept them only on the type.
fn float_type(unit: &str, display_unit: Option<&str>, nominal: Option<&str>) -> String {
    let mut name = match display_unit {
        Some(d) => format!("{unit} [{d}]"),
        None => unit.to_string(),
    };
    if let Some(n) = nominal {
        name += &format!(", nominal {n}");
    }
    structured_name(&name)
}

/// `text` as a name of the "structured" convention, which the description
/// declares and which covers the names of its types too: as it is where it
/// is an identifier ("s", "rad"), else quoted ("'rad/s [rpm]'"), with `'`
/// and `\` escaped.
fn structured_name(text: &str) -> String {
    let mut chars = text.chars();
    let identifier = chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if identifier {
        text.to_string()
    } else {
        format!("'{}'", text.replace('\\', "\\\\").replace('\'', "\\'"))
    }
}

/// A Float64Type: its name, unit, display unit and nominal value.
struct FloatType {
    name: String,
    unit: String,
    display_unit: Option<String>,
    nominal: Option<String>,
}

/// Every Float64Type the variables need, in order of first use.
fn float_types(md: &ModelDescription) -> Vec<FloatType> {
    let mut types = vec![FloatType { name: float_type("s", None, None), unit: "s".into(), display_unit: None, nominal: None }];
    for v in md.variables.iter().filter(|v| v.base == BaseType::Real) {
        if let Some(unit) = &v.unit {
            let name = float_type(unit, v.display_unit.as_deref(), v.nominal.as_deref());
            if !types.iter().any(|t| t.name == name) {
                types.push(FloatType { name, unit: unit.clone(), display_unit: v.display_unit.clone(), nominal: v.nominal.clone() });
            }
        }
    }
    types
}

fn variable(w: &mut String, md: &ModelDescription, v: &Variable) {
    let element = match v.base {
        BaseType::Real => "Float64",
        BaseType::Integer if v.declared_type.is_some() => "Enumeration",
        BaseType::Integer => "Int32",
        BaseType::Boolean => "Boolean",
    };
    let mut a: Vec<(String, String)> = vec![
        ("name".into(), v.name.clone()),
        ("valueReference".into(), v.vr.to_string()),
        ("description".into(), v.description.clone()),
        ("causality".into(), v.causality.name().into()),
        ("variability".into(), variability(v.variability).into()),
    ];
    // FMI 3.0's defaults of `initial` are FMI 2.0's: write it only where
    // the description differs from the default.
    if let Some(i) = v.initial {
        let default = match v.causality {
            Causality::Parameter => Some(Initial::Exact),
            Causality::CalculatedParameter | Causality::Output | Causality::Local => Some(Initial::Calculated),
            Causality::Input => None,
        };
        if Some(i) != default {
            let text = match i {
                Initial::Exact => "exact",
                Initial::Approx => "approx",
                Initial::Calculated => "calculated",
            };
            a.push(("initial".into(), text.into()));
        }
    }
    let mut opt = |key: &str, value: &Option<String>| {
        if let Some(x) = value {
            a.push((key.into(), x.clone()));
        }
    };
    if v.base == BaseType::Real {
        let ty = v.unit.as_deref().map(|u| float_type(u, v.display_unit.as_deref(), v.nominal.as_deref()));
        opt("declaredType", &ty);
    } else {
        opt("declaredType", &v.declared_type);
    }
    opt("min", &v.min);
    opt("max", &v.max);
    // FMI 3.0 names a derivative's state by value reference, FMI 2.0 by index.
    let state = v.derivative.and_then(|i| md.by_index(i)).map(|s| s.vr.to_string());
    opt("derivative", &state);
    match &v.start {
        Some(Start::Real(x)) => a.push(("start".into(), x.to_string())),
        Some(Start::Integer(i)) => a.push(("start".into(), i.to_string())),
        Some(Start::Boolean(b)) => a.push(("start".into(), b.to_string())),
        None => {}
    }
    writeln!(w, "    <{element}{}/>", attrs(&a)).unwrap();
}

fn unknown(w: &mut String, md: &ModelDescription, element: &str, v: &Variable, deps: &Option<Vec<usize>>) {
    let deps = deps.as_ref().map(|d| {
        let vrs: Vec<String> = d.iter().filter_map(|&i| md.by_index(i)).map(|x| x.vr.to_string()).collect();
        format!(" dependencies=\"{}\"", vrs.join(" "))
    });
    writeln!(w, "    <{element} valueReference=\"{}\"{}/>", v.vr, deps.unwrap_or_default()).unwrap();
}

fn body(md: &ModelDescription) -> String {
    let mut s = String::new();
    let w = &mut s;
    writeln!(w, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>").unwrap();
    writeln!(w, "<!-- Generated by the packer from modelDescription/modelDescription.xml (FMI 2.0), the one description of the interface. Do not edit. -->").unwrap();
    writeln!(
        w,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{}\" instantiationToken=\"{TOKEN_PLACEHOLDER}\" description=\"{}\" version=\"{}\" generationTool=\"movable_bridge_powertrain packer\" variableNamingConvention=\"structured\">",
        esc(&md.model_name),
        esc(&md.description),
        esc(&md.version)
    )
    .unwrap();

    let mut cs: Vec<(String, String)> = Vec::new();
    for (fmi2, fmi3) in RENAMED {
        if let Some((_, v)) = md.co_simulation.iter().find(|(k, _)| k == fmi2) {
            cs.push((fmi3.to_string(), v.clone()));
        }
    }
    cs.extend(FMI3_CAPABILITIES.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    if !md.model_exchange.is_empty() {
        let mut me: Vec<(String, String)> = Vec::new();
        for (fmi2, fmi3) in RENAMED {
            if let Some((_, v)) = md.model_exchange.iter().find(|(k, _)| k == fmi2) {
                me.push((fmi3.to_string(), v.clone()));
            }
        }
        me.push(("needsCompletedIntegratorStep".into(), "true".into()));
        me.push(("providesEvaluateDiscreteStates".into(), "false".into()));
        writeln!(w, "  <ModelExchange{}/>", attrs(&me)).unwrap();
    }
    writeln!(w, "  <CoSimulation{}/>", attrs(&cs)).unwrap();

    writeln!(w, "  <UnitDefinitions>").unwrap();
    for u in &md.units {
        writeln!(w, "    <Unit name=\"{}\">", esc(&u.name)).unwrap();
        writeln!(w, "      <BaseUnit{}/>", attrs(&u.base)).unwrap();
        for d in &u.displays {
            writeln!(w, "      <DisplayUnit{}/>", attrs(d)).unwrap();
        }
        writeln!(w, "    </Unit>").unwrap();
    }
    writeln!(w, "  </UnitDefinitions>").unwrap();

    writeln!(w, "  <TypeDefinitions>").unwrap();
    for t in float_types(md) {
        let display = t.display_unit.map(|d| format!(" displayUnit=\"{}\"", esc(&d))).unwrap_or_default();
        let nominal = t.nominal.map(|n| format!(" nominal=\"{}\"", esc(&n))).unwrap_or_default();
        writeln!(w, "    <Float64Type name=\"{}\" unit=\"{}\"{display}{nominal}/>", esc(&t.name), esc(&t.unit)).unwrap();
    }
    for e in &md.enum_types {
        writeln!(w, "    <EnumerationType name=\"{}\" description=\"{}\">", esc(&e.name), esc(&e.description)).unwrap();
        for ((value, name), description) in e.items.iter().zip(&e.item_descriptions) {
            writeln!(w, "      <Item name=\"{}\" value=\"{value}\" description=\"{}\"/>", esc(name), esc(description)).unwrap();
        }
        writeln!(w, "    </EnumerationType>").unwrap();
    }
    writeln!(w, "  </TypeDefinitions>").unwrap();

    writeln!(w, "  <LogCategories>").unwrap();
    for c in &md.categories {
        let description = c.description.replace("fmi2", "fmi3").replace("fmi3LastSuccessfulTime", "lastSuccessfulTime");
        writeln!(w, "    <Category name=\"{}\" description=\"{}\"/>", esc(&c.name), esc(&description)).unwrap();
    }
    writeln!(w, "  </LogCategories>").unwrap();
    writeln!(w, "  <DefaultExperiment{}/>", attrs(&md.default_experiment)).unwrap();

    writeln!(w, "  <ModelVariables>").unwrap();
    writeln!(
        w,
        "    <Float64 name=\"time\" valueReference=\"{TIME_VR}\" description=\"Simulation time\" causality=\"independent\" variability=\"continuous\" declaredType=\"s\"/>"
    )
    .unwrap();
    for v in &md.variables {
        variable(w, md, v);
    }
    writeln!(w, "  </ModelVariables>").unwrap();

    writeln!(w, "  <ModelStructure>").unwrap();
    for v in md.variables.iter().filter(|v| v.causality == Causality::Output) {
        unknown(w, md, "Output", v, &v.output_dependencies);
    }
    for v in md.variables.iter().filter(|v| v.derivative.is_some()) {
        unknown(w, md, "ContinuousStateDerivative", v, &None);
    }
    let is_state = |v: &Variable| md.variables.iter().any(|d| d.derivative == Some(v.index));
    let initial = md.variables.iter().filter(|v| {
        let calculated = matches!(v.initial, Some(Initial::Approx | Initial::Calculated));
        (v.causality == Causality::Output && calculated)
            || v.causality == Causality::CalculatedParameter
            || ((v.derivative.is_some() || is_state(v)) && calculated)
    });
    for v in initial {
        unknown(w, md, "InitialUnknown", v, &v.initial_dependencies);
    }
    for v in md.variables.iter().filter(|v| v.is_event_indicator()) {
        unknown(w, md, "EventIndicator", v, &None);
    }
    writeln!(w, "  </ModelStructure>").unwrap();
    writeln!(w, "</fmiModelDescription>").unwrap();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn md() -> ModelDescription {
        crate::parse(include_str!("../../modelDescription/modelDescription.xml")).expect("consistent")
    }

    #[test]
    fn the_token_is_guid_shaped_stable_and_not_the_guid() {
        let md = md();
        let t = instantiation_token(&md);
        assert_eq!(t.len(), 38, "{t}");
        assert!(t.starts_with('{') && t.ends_with('}'));
        assert_ne!(t, md.guid);
        assert_eq!(t, instantiation_token(&md));
        assert!(model_description(&md).contains(&format!("instantiationToken=\"{t}\"")));
    }

    #[test]
    fn every_variable_is_written_once_with_its_value_reference() {
        let md = md();
        let xml = model_description(&md);
        for v in &md.variables {
            let needle = format!("name=\"{}\" valueReference=\"{}\"", v.name, v.vr);
            assert_eq!(xml.matches(&needle).count(), 1, "{needle}");
        }
        assert!(!xml.contains(TOKEN_PLACEHOLDER));
    }
}
