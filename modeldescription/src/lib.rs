//! modelDescription.xml (FMI 2.0, Co-Simulation) and documentation/index.html generated
//! from the co-simulation variable table [`headmodel::cosim::variables`].
//!
//! The XML is written by hand with [`escape`] rather than with an XML crate: it is a
//! fixed, shallow, attribute-only document whose only variable text is the table's names,
//! descriptions and units, so escaping `& < > " '` and refusing control characters is all
//! that is needed, and no dependency enters the FMU's build. The committed copy
//! `modeldescription/modelDescription.xml` is checked against the generator by the tests
//! (regenerate it with `cargo run -p headmodel-fmu --release -- --write-model-description`).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use std::fmt::Write;

use headmodel::cosim::variables::{
    instantiation_token, Causality, Initial, Start, VarType, DEFAULT_EXPERIMENT, LOG_CATEGORIES,
    MODEL_IDENTIFIER, UNITS, VARIABLES,
};

/// The committed modelDescription.xml (must equal [`model_description`]).
pub const COMMITTED_XML: &str = include_str!("../modelDescription.xml");

/// Escapes `s` for an XML attribute value or text: `&`, `<`, `>`, `"`, `'` become entity
/// references; other control characters than tab, newline and carriage return (not
/// allowed in XML 1.0) become U+FFFD.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => {
                let _ = write!(out, "&#{};", c as u32);
            }
            c if (c as u32) < 0x20 => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// A Real as xs:double text (shortest round-trip form).
fn real(x: f64) -> String {
    format!("{x:?}")
}

/// 1-based indices of the outputs in [`VARIABLES`].
pub fn output_indices() -> Vec<usize> {
    VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect()
}

/// The modelDescription.xml text.
pub fn model_description() -> String {
    let mut x = String::new();
    let (start, stop, step) = DEFAULT_EXPERIMENT;
    let version = env!("CARGO_PKG_VERSION");
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{MODEL_IDENTIFIER}\" guid=\"{}\" description=\"{}\" author=\"HeadModel contributors\" version=\"{version}\" license=\"MIT\" generationTool=\"headmodel-modeldescription {version}\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">",
        instantiation_token(),
        escape("Image-based finite-element human head model with its explicit solver (impact force and blast overpressure in; head kinematics, brain pressures and solver health out)")
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" needsExecutionTool=\"false\" canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"false\"/>"
    );
    x.push_str("  <UnitDefinitions>\n");
    for u in UNITS {
        let mut base = String::new();
        for (name, e) in [("kg", u.kg), ("m", u.m), ("s", u.s)] {
            if e != 0 {
                let _ = write!(base, " {name}=\"{e}\"");
            }
        }
        if u.factor != 1.0 {
            let _ = write!(base, " factor=\"{}\"", real(u.factor));
        }
        let _ = writeln!(
            x,
            "    <Unit name=\"{}\">\n      <BaseUnit{base}/>\n    </Unit>",
            escape(u.name)
        );
    }
    x.push_str("  </UnitDefinitions>\n  <LogCategories>\n");
    for c in LOG_CATEGORIES {
        let _ = writeln!(
            x,
            "    <Category name=\"{}\" description=\"{}\"/>",
            escape(c.name),
            escape(c.description)
        );
    }
    x.push_str("  </LogCategories>\n");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>",
        real(start),
        real(stop),
        real(step)
    );
    x.push_str("  <ModelVariables>\n");
    for (i, v) in VARIABLES.iter().enumerate() {
        let _ = writeln!(x, "    <!-- index {} -->", i + 1);
        let _ = writeln!(
            x,
            "    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"{}>",
            escape(v.name),
            v.vr,
            escape(v.description),
            v.causality.xml_name(),
            v.variability.xml_name(),
            match v.initial {
                Initial::Calculated => String::new(),
                i => format!(" initial=\"{}\"", i.xml_name()),
            }
        );
        let mut a = String::new();
        if let Some(u) = v.unit {
            let _ = write!(a, " unit=\"{}\"", escape(u));
        }
        let num = |x: f64| match v.ty {
            VarType::Integer => format!("{}", x as i64),
            _ => real(x),
        };
        if let Some(m) = v.min {
            let _ = write!(a, " min=\"{}\"", num(m));
        }
        if let Some(m) = v.max {
            let _ = write!(a, " max=\"{}\"", num(m));
        }
        match v.start {
            Start::None => {}
            Start::Real(s) => {
                let _ = write!(a, " start=\"{}\"", real(s));
            }
            Start::Integer(s) => {
                let _ = write!(a, " start=\"{s}\"");
            }
            Start::Boolean(s) => {
                let _ = write!(a, " start=\"{s}\"");
            }
            Start::String(s) => {
                let _ = write!(a, " start=\"{}\"", escape(s));
            }
        }
        let _ = writeln!(x, "      <{}{a}/>\n    </ScalarVariable>", v.ty.xml_name());
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outs = output_indices();
    for i in &outs {
        let _ = writeln!(x, "      <Unknown index=\"{i}\"/>");
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outs {
        let _ = writeln!(x, "      <Unknown index=\"{i}\"/>");
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// documentation/index.html: every variable with its reference, type, causality,
/// variability, start, unit, bounds and description.
pub fn documentation_html() -> String {
    let mut h = String::new();
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{MODEL_IDENTIFIER} FMU</title>\n<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px;font-size:90%}}</style></head>\n<body>\n<h1>{MODEL_IDENTIFIER} {} (FMI 2.0 Co-Simulation)</h1>",
        env!("CARGO_PKG_VERSION")
    );
    h.push_str("<p>The HeadModel image-based finite-element head model and its explicit solver. The mesh is built at fmi2ExitInitializationMode from the default head in <code>resources/</code> (or the label volume named by <code>mesh.labelVolume</code>) at <code>mesh.elementSize</code>. The force input acts on a patch of exterior nodes around the impact site, the overpressure input is a planar incident wave. Solver steps have the fixed stable (or mass-scaling target) step; a communication step is rounded down to whole solver steps (output <code>solver.time</code>). SI units throughout.</p>\n");
    let _ = writeln!(
        h,
        "<p>Instantiation token: <code>{}</code></p>",
        instantiation_token()
    );
    h.push_str("<table>\n<tr><th>#</th><th>name</th><th>vr</th><th>type</th><th>causality</th><th>variability</th><th>start</th><th>unit</th><th>min</th><th>max</th><th>description</th></tr>\n");
    let opt = |x: Option<f64>| x.map_or(String::new(), real);
    for (i, v) in VARIABLES.iter().enumerate() {
        let start = match v.start {
            Start::None => String::new(),
            Start::Real(s) => real(s),
            Start::Integer(s) => s.to_string(),
            Start::Boolean(s) => s.to_string(),
            Start::String(s) => format!("\"{s}\""),
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            i + 1,
            escape(v.name),
            v.vr,
            v.ty.xml_name(),
            v.causality.xml_name(),
            v.variability.xml_name(),
            escape(&start),
            escape(v.unit.unwrap_or("")),
            opt(v.min),
            opt(v.max),
            escape(v.description)
        );
    }
    h.push_str("</table>\n<h2>Log categories</h2>\n<ul>\n");
    for c in LOG_CATEGORIES {
        let _ = writeln!(
            h,
            "<li><code>{}</code>: {}</li>",
            c.name,
            escape(c.description)
        );
    }
    h.push_str("</ul>\n</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The attributes of the `<tag ...>` elements of `xml`, in order (a minimal reader
    /// for the generated, attribute-only document).
    fn elements<'a>(xml: &'a str, tag: &str) -> Vec<Vec<(&'a str, String)>> {
        let open = format!("<{tag} ");
        let mut out = Vec::new();
        let mut rest = xml;
        while let Some(k) = rest.find(&open) {
            let body = &rest[k + open.len()..];
            let end = body.find('>').expect("element closed");
            let mut attrs = Vec::new();
            let mut a = &body[..end];
            while let Some(eq) = a.find("=\"") {
                let name = a[..eq].trim();
                let after = &a[eq + 2..];
                let q = after.find('"').expect("attribute closed");
                let value = after[..q]
                    .replace("&quot;", "\"")
                    .replace("&apos;", "'")
                    .replace("&lt;", "<")
                    .replace("&gt;", ">")
                    .replace("&amp;", "&");
                attrs.push((name, value));
                a = &after[q + 1..];
            }
            out.push(attrs);
            rest = &body[end..];
        }
        out
    }

    fn attr<'a>(attrs: &'a [(&str, String)], name: &str) -> Option<&'a str> {
        attrs
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v.as_str())
    }

    #[test]
    fn escape_handles_markup_and_controls() {
        assert_eq!(escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&apos;");
        assert_eq!(escape("x\u{1}y\nz"), "x\u{fffd}y&#10;z");
        assert_eq!(escape("p(t - d/c) ≥ 0"), "p(t - d/c) ≥ 0");
    }

    #[test]
    fn committed_xml_is_the_generated_one() {
        assert!(
            COMMITTED_XML == model_description(),
            "modeldescription/modelDescription.xml drifted from the variable table: regenerate it with `cargo run -p headmodel-fmu --release -- --write-model-description`"
        );
    }

    #[test]
    fn xml_variables_match_the_table() {
        let xml = model_description();
        let vars = elements(&xml, "ScalarVariable");
        assert_eq!(vars.len(), VARIABLES.len());
        for (a, v) in vars.iter().zip(VARIABLES) {
            assert_eq!(attr(a, "name"), Some(v.name));
            assert_eq!(attr(a, "valueReference"), Some(v.vr.to_string().as_str()));
            assert_eq!(attr(a, "description"), Some(v.description));
            assert_eq!(attr(a, "causality"), Some(v.causality.xml_name()));
            assert_eq!(attr(a, "variability"), Some(v.variability.xml_name()));
        }
        // The type elements follow each ScalarVariable; check units and starts of Reals.
        let reals = elements(&xml, "Real");
        let table_reals: Vec<_> = VARIABLES.iter().filter(|v| v.ty == VarType::Real).collect();
        assert_eq!(reals.len(), table_reals.len());
        for (a, v) in reals.iter().zip(table_reals) {
            assert_eq!(attr(a, "unit"), v.unit, "{}", v.name);
            let start = attr(a, "start").map(|s| s.parse::<f64>().unwrap());
            let want = match v.start {
                Start::Real(s) => Some(s),
                _ => None,
            };
            assert_eq!(start, want, "{}", v.name);
        }
        let head = &elements(&xml, "fmiModelDescription")[0];
        assert_eq!(attr(head, "guid"), Some(instantiation_token().as_str()));
        let cs = &elements(&xml, "CoSimulation")[0];
        for flag in [
            "canHandleVariableCommunicationStepSize",
            "canGetAndSetFMUstate",
            "canSerializeFMUstate",
        ] {
            assert_eq!(attr(cs, flag), Some("true"), "{flag}");
        }
        let units = elements(&xml, "Unit");
        assert_eq!(units.len(), UNITS.len());
        let unknowns: Vec<usize> = elements(&xml, "Unknown")
            .iter()
            .map(|a| attr(a, "index").unwrap().parse().unwrap())
            .collect();
        let outs = output_indices();
        assert_eq!(unknowns.len(), 2 * outs.len());
        for i in &outs {
            assert_eq!(VARIABLES[i - 1].causality, Causality::Output);
        }
        assert_eq!(elements(&xml, "Category").len(), LOG_CATEGORIES.len());
    }

    #[test]
    fn documentation_lists_every_variable() {
        let html = documentation_html();
        for v in VARIABLES {
            assert!(
                html.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
    }
}
