//! Reading `modelDescription.xml`: the attributes the importer needs and the ScalarVariables. A small reader
//! for the flat, attribute-only elements it looks at (no XML library): every look-up that fails is an error
//! naming the element or the variable.

use crate::api::Vr;
use std::collections::HashMap;

/// A model description that lacks what the importer needs, or does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct DescriptionError(pub String);

/// A variable of the model description.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub name: String,
    pub vr: Vr,
    /// Real, Integer, Boolean or String.
    pub ty: String,
    pub causality: String,
    pub variability: String,
    pub start: Option<String>,
}

/// Reads `name="value"` attributes of the element text `tag` (a start tag without `<` and `>`).
fn attrs(tag: &str) -> HashMap<String, String> {
    let mut out = HashMap::new();
    let mut rest = tag;
    while let Some(eq) = rest.find("=\"") {
        let name = rest[..eq]
            .rsplit(|c: char| c.is_whitespace())
            .next()
            .unwrap_or("")
            .to_string();
        let after = &rest[eq + 2..];
        let Some(end) = after.find('"') else { break };
        let value = after[..end]
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&amp;", "&");
        out.insert(name, value);
        rest = &after[end + 1..];
    }
    out
}

/// The ScalarVariables of a model description (name, VR, type, causality, variability, start).
pub fn parse_variables(xml: &str) -> Result<Vec<Var>, DescriptionError> {
    let mut vars = Vec::new();
    let mut rest = xml;
    while let Some(i) = rest.find("<ScalarVariable") {
        let k = vars.len() + 1;
        rest = &rest[i + "<ScalarVariable".len()..];
        let end = rest.find('>').ok_or_else(|| {
            DescriptionError(format!("ScalarVariable {k}: the start tag does not end"))
        })?;
        let a = attrs(&rest[..end]);
        rest = &rest[end + 1..];
        let ty_start = rest.find('<').ok_or_else(|| {
            DescriptionError(format!("ScalarVariable {k}: no type element follows"))
        })?;
        let ty_end = rest[ty_start..].find("/>").ok_or_else(|| {
            DescriptionError(format!("ScalarVariable {k}: the type element is not empty"))
        })? + ty_start;
        let ty_tag = &rest[ty_start + 1..ty_end];
        let ty = ty_tag.split_whitespace().next().unwrap_or("").to_string();
        let ta = attrs(ty_tag);
        let name = a
            .get("name")
            .cloned()
            .ok_or_else(|| DescriptionError(format!("ScalarVariable {k} has no name")))?;
        let vr = a
            .get("valueReference")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| {
                DescriptionError(format!(
                    "ScalarVariable {name}: valueReference is missing or not a number"
                ))
            })?;
        vars.push(Var {
            name,
            vr,
            ty,
            causality: a
                .get("causality")
                .cloned()
                .unwrap_or_else(|| "local".into()),
            variability: a
                .get("variability")
                .cloned()
                .unwrap_or_else(|| "continuous".into()),
            start: ta.get("start").cloned(),
        });
    }
    Ok(vars)
}

/// The attribute `name` of the first element `element`.
pub(crate) fn attr_of(xml: &str, element: &str, name: &str) -> Result<String, DescriptionError> {
    let i = xml
        .find(&format!("<{element}"))
        .ok_or_else(|| DescriptionError(format!("no <{element}> in the model description")))?;
    let end = xml[i..]
        .find('>')
        .ok_or_else(|| DescriptionError(format!("the <{element}> tag does not end")))?
        + i;
    attrs(&xml[i + element.len() + 1..end])
        .remove(name)
        .ok_or_else(|| DescriptionError(format!("<{element}> has no {name}")))
}
