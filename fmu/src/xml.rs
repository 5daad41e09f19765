//! `modelDescription.xml`, generated from a model's [`ModelInfo`] and variable table, the same table the
//! layer resolves value references with (value reference = position, ModelStructure index = position + 1).
//!
//! The GUID is a hash of the document written with an empty GUID: any change of the table, the capability
//! flags or the crate version gives another GUID, and `fmi2Instantiate` of a binary rejects a
//! `modelDescription.xml` that was not generated from its own table.

use crate::fmi2::log::Category;
use crate::model::{FmuModel, ModelInfo};
use crate::variables::{Causality, Start, Type, Variable};
use std::fmt::Write;

/// The XML document of model `M`.
pub fn model_description<M: FmuModel>() -> String {
    render(&M::info(), &M::variables(), &guid::<M>())
}

/// The GUID of model `M`: `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}` from a 128-bit FNV-1a hash of the
/// document written with an empty GUID.
pub fn guid<M: FmuModel>() -> String {
    let h = fnv1a_128(render(&M::info(), &M::variables(), "").as_bytes());
    let x = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}

fn fnv1a_128(bytes: &[u8]) -> u128 {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ b as u128).wrapping_mul(PRIME))
}

/// XML attribute text.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// An `xs:double` that reads back to the same f64 (shortest round-trip form). NaN and infinities are not
/// representable in FMI 2.0 XML; a table holding one is a defect caught by the tests.
pub fn real(x: f64) -> String {
    assert!(x.is_finite(), "a start value must be finite, got {x}");
    if x == 0.0 {
        "0".into()
    } else if (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The `<BaseUnit>` exponents of the units the tables use.
fn base_unit(unit: &str) -> &'static str {
    match unit {
        "rad" => r#"rad="1""#,
        "rad/s" => r#"rad="1" s="-1""#,
        "m" => r#"m="1""#,
        "m/s" => r#"m="1" s="-1""#,
        "s" => r#"s="1""#,
        "kg" => r#"kg="1""#,
        "kg.m2" => r#"kg="1" m="2""#,
        "N.m" => r#"kg="1" m="2" s="-2""#,
        "1/s" => r#"s="-1""#,
        "1/s2" => r#"s="-2""#,
        other => panic!("unit {other} has no BaseUnit definition in xml::base_unit"),
    }
}

fn start_attr(s: &Start) -> String {
    match s {
        Start::Real(x) => format!(" start=\"{}\"", real(*x)),
        Start::Integer(i) => format!(" start=\"{i}\""),
        Start::Boolean(b) => format!(" start=\"{b}\""),
        Start::String(t) => format!(" start=\"{}\"", escape(t)),
    }
}

/// The document of a model description, variable table and GUID.
pub fn render<K>(info: &ModelInfo, vars: &[Variable<K>], guid: &str) -> String {
    let mut x = String::new();
    let b = |v: bool| if v { "true" } else { "false" };
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription
  fmiVersion="2.0"
  modelName="{}"
  guid="{}"
  description="{}"
  author="The tspvc authors"
  version="{}"
  license="{}"
  generationTool="tspvc-fmu {}"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">"#,
        escape(info.model_identifier),
        escape(guid),
        escape(info.description),
        env!("CARGO_PKG_VERSION"),
        escape(env!("CARGO_PKG_LICENSE")),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation
    modelIdentifier="{}"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="{}"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>"#,
        info.model_identifier,
        b(info.variable_step)
    );
    // Units, in order of first use.
    let mut units: Vec<&str> = Vec::new();
    for v in vars {
        if let Some(u) = v.unit {
            if !units.contains(&u) {
                units.push(u);
            }
        }
    }
    if !units.is_empty() {
        let _ = writeln!(x, "  <UnitDefinitions>");
        for u in &units {
            let _ = writeln!(
                x,
                "    <Unit name=\"{}\"><BaseUnit {}/></Unit>",
                escape(u),
                base_unit(u)
            );
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
    }
    let _ = writeln!(x, "  <LogCategories>");
    for c in Category::ALL {
        let _ = writeln!(
            x,
            "    <Category name=\"{}\" description=\"{}\"/>",
            c.name().to_string_lossy(),
            escape(c.description())
        );
    }
    let _ = writeln!(x, "  </LogCategories>");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        real(info.default_stop),
        real(info.default_step)
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for (i, v) in vars.iter().enumerate() {
        let _ = writeln!(x, "    <!-- index {} -->", i + 1);
        let _ = writeln!(
            x,
            "    <ScalarVariable name=\"{}\" valueReference=\"{i}\" description=\"{}\" causality=\"{}\" variability=\"{}\">",
            escape(&v.name),
            escape(&v.description),
            v.causality.xml(),
            v.variability.xml()
        );
        let start = v.start.as_ref().map(start_attr).unwrap_or_default();
        let unit = match (v.ty, v.unit) {
            (Type::Real, Some(u)) => format!(" unit=\"{}\"", escape(u)),
            _ => String::new(),
        };
        let _ = writeln!(x, "      <{}{start}{unit}/>", v.ty.xml());
        let _ = writeln!(x, "    </ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outputs: Vec<usize> = (0..vars.len())
        .filter(|&i| vars[i].causality == Causality::Output)
        .collect();
    // Sampled outputs: computed in fmi2DoStep from the inputs set before it, so no direct feedthrough.
    unknowns(&mut x, "Outputs", &outputs, " dependencies=\"\"");
    let initial: Vec<usize> = (0..vars.len())
        .filter(|&i| {
            matches!(
                vars[i].causality,
                Causality::Output | Causality::CalculatedParameter
            )
        })
        .collect();
    unknowns(&mut x, "InitialUnknowns", &initial, "");
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

/// One block of `<ModelStructure>`: `<tag>` with an `<Unknown index=".."{attrs}/>` for each of the 0-based
/// `indices` (the XML's are 1-based); nothing when there are none.
fn unknowns(x: &mut String, tag: &str, indices: &[usize], attrs: &str) {
    if indices.is_empty() {
        return;
    }
    let _ = writeln!(x, "    <{tag}>");
    for i in indices {
        let _ = writeln!(x, "      <Unknown index=\"{}\"{attrs}/>", i + 1);
    }
    let _ = writeln!(x, "    </{tag}>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip() {
        for v in [
            0.0,
            1.0,
            -0.3,
            0.1034,
            1e-3,
            64.0 * std::f64::consts::PI * std::f64::consts::PI,
            1e300,
            -1e-300,
            2.5e-7,
            123456789012345.0,
            1e16,
        ] {
            let s = real(v);
            assert_eq!(s.parse::<f64>().unwrap(), v, "{s}");
            assert!(!s.contains("inf") && !s.contains("NaN"));
        }
    }

    #[test]
    fn escaping() {
        assert_eq!(
            escape(r#"a<b & "c">'"#),
            "a&lt;b &amp; &quot;c&quot;&gt;&apos;"
        );
    }

    #[test]
    fn fnv_is_stable() {
        // FNV-1a 128 of the empty input is the offset basis.
        assert_eq!(fnv1a_128(b""), 0x6c62272e07bb014262b821756295c58d);
        assert_ne!(fnv1a_128(b"a"), fnv1a_128(b"b"));
    }
}
