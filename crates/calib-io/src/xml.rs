//! Reading OpenCV FileStorage XML (`<opencv_storage>`) into the same YAML value tree the
//! YAML dialect gives, so that one set of key readers serves both: an element with child
//! elements becomes a mapping (a sequence when its children are all `<_>`), an
//! `opencv-matrix` gets its `data` as a list of numbers, and text becomes a number, a list of
//! numbers (whitespace-separated) or a string. DTDs are refused (no entity expansion).

use std::path::Path;

use serde_yaml_ng::{Mapping, Number, Value};

use crate::FormatError;

/// True when the text is XML rather than YAML (its first non-blank character is `<`).
pub(crate) fn looks_like(text: &str) -> bool {
    text.trim_start().starts_with('<')
}

/// Parse OpenCV FileStorage XML into a mapping of its top-level keys.
pub(crate) fn parse(path: &Path, text: &str) -> Result<Mapping, FormatError> {
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| FormatError::invalid(path, format!("not valid XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "opencv_storage" {
        return Err(FormatError::invalid(
            path,
            format!(
                "expected OpenCV FileStorage XML with an <opencv_storage> root element, found <{}>",
                root.tag_name().name()
            ),
        ));
    }
    match element(&root) {
        Value::Mapping(m) => Ok(m),
        _ => Ok(Mapping::new()),
    }
}

fn element(node: &roxmltree::Node) -> Value {
    let children: Vec<roxmltree::Node> = node.children().filter(|n| n.is_element()).collect();
    let is_matrix = node
        .attribute("type_id")
        .is_some_and(|t| t == "opencv-matrix" || t == "opencv-nd-matrix");
    if children.is_empty() {
        return text_value(&all_text(node));
    }
    if children.iter().all(|c| c.tag_name().name() == "_") {
        return Value::Sequence(children.iter().map(element).collect());
    }
    let mut map = Mapping::new();
    for c in &children {
        let name = c.tag_name().name();
        let value = if is_matrix && name == "data" {
            Value::Sequence(all_text(c).split_whitespace().map(token).collect())
        } else {
            element(c)
        };
        map.insert(Value::String(name.to_owned()), value);
    }
    Value::Mapping(map)
}

fn all_text(node: &roxmltree::Node) -> String {
    node.children()
        .filter(|n| n.is_text())
        .filter_map(|n| n.text())
        .collect()
}

fn text_value(text: &str) -> Value {
    let tokens: Vec<&str> = text.split_whitespace().collect();
    match tokens.as_slice() {
        [] => Value::Null,
        [one] => token(one),
        many if many.iter().all(|t| !matches!(token(t), Value::String(_))) => {
            Value::Sequence(many.iter().map(|t| token(t)).collect())
        }
        _ => Value::String(text.trim().trim_matches('"').to_owned()),
    }
}

/// One token: an integer, a real (OpenCV writes `1.` and `.Nan`, which stay strings that the
/// number reader understands), or a string (quotes removed).
fn token(t: &str) -> Value {
    if let Ok(i) = t.parse::<i64>() {
        return Value::Number(Number::from(i));
    }
    if let Ok(x) = t.parse::<f64>() {
        if x.is_finite() {
            return Value::Number(Number::from(x));
        }
    }
    Value::String(t.trim_matches('"').to_owned())
}
