//! YAML reading and writing shared by the OpenCV, ROS and EuRoC formats: a tolerant parse of
//! OpenCV's `%YAML:1.0` dialect, typed access to keys with errors naming the file and key,
//! and number formatting that round-trips exactly.

use std::fmt::Write as _;
use std::path::Path;

use serde_yaml_ng::{Mapping, Value};

use super::error::{read_text, FormatError};

/// A parsed YAML file: its top-level mapping, remembered with its path for error messages.
pub(crate) struct YamlDoc<'p> {
    pub path: &'p Path,
    pub map: Mapping,
    /// The file was FileStorage XML, not YAML.
    pub xml: bool,
}

/// Parse YAML text, or OpenCV FileStorage XML into the same tree (see [`crate::xml`]).
/// OpenCV's `%YAML:1.0` header is not a valid YAML 1.1/1.2 directive, so it is blanked
/// (keeping line numbers) before parsing.
pub(crate) fn parse<'p>(path: &'p Path, text: &str) -> Result<YamlDoc<'p>, FormatError> {
    if crate::xml::looks_like(text) {
        return Ok(YamlDoc {
            path,
            map: crate::xml::parse(path, text)?,
            xml: true,
        });
    }
    let cleaned: String = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("%YAML") {
                ""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let value: Value = serde_yaml_ng::from_str(&cleaned)
        .map_err(|e| FormatError::invalid(path, format!("not valid YAML: {e}")))?;
    match untag(&value) {
        Value::Mapping(map) => Ok(YamlDoc {
            path,
            map: map.clone(),
            xml: false,
        }),
        _ => Err(FormatError::invalid(
            path,
            "expected a YAML mapping of keys at the top level",
        )),
    }
}

/// Read and parse a YAML file.
pub(crate) fn load(path: &Path) -> Result<YamlDoc<'_>, FormatError> {
    let text = read_text(path)?;
    parse(path, &text)
}

/// Strip a tag such as OpenCV's `!!opencv-matrix`.
fn untag(v: &Value) -> &Value {
    match v {
        Value::Tagged(t) => untag(&t.value),
        other => other,
    }
}

/// A number, also from the spellings YAML libraries leave as strings (`.Nan`, `1.`).
fn as_f64(v: &Value) -> Option<f64> {
    match untag(v) {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => match s.trim() {
            ".nan" | ".NaN" | ".Nan" | ".NAN" => Some(f64::NAN),
            ".inf" | ".Inf" | ".INF" | "+.inf" | "+.Inf" => Some(f64::INFINITY),
            "-.inf" | "-.Inf" | "-.INF" => Some(f64::NEG_INFINITY),
            t => t.parse().ok(),
        },
        _ => None,
    }
}

fn describe(v: &Value) -> String {
    match untag(v) {
        Value::Null => "nothing".into(),
        Value::Bool(b) => format!("'{b}'"),
        Value::Number(n) => format!("{n}"),
        Value::String(s) => format!("'{s}'"),
        Value::Sequence(s) => format!("a list of {}", s.len()),
        Value::Mapping(_) => "a mapping".into(),
        Value::Tagged(_) => "a tagged value".into(),
    }
}

/// A row-major matrix as read from a file.
#[derive(Debug, Clone)]
pub(crate) struct RawMatrix {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
}

impl YamlDoc<'_> {
    pub fn has(&self, key: &str) -> bool {
        self.map.contains_key(key)
    }

    pub fn get(&self, key: &str) -> Option<&Value> {
        self.map.get(key).map(untag)
    }

    pub fn err(&self, key: &str, what: impl std::fmt::Display) -> FormatError {
        FormatError::invalid(self.path, format!("key '{key}': {what}"))
    }

    fn require(&self, key: &str, expected: &str) -> Result<&Value, FormatError> {
        self.get(key)
            .ok_or_else(|| FormatError::invalid(self.path, format!("missing key '{key}' ({expected})")))
    }

    /// A string value.
    pub fn str(&self, key: &str, expected: &str) -> Result<String, FormatError> {
        match self.require(key, expected)? {
            Value::String(s) => Ok(s.clone()),
            other => Err(self.err(key, format!("expected {expected}, found {}", describe(other)))),
        }
    }

    /// A non-negative integer that fits `u32`.
    pub fn uint(&self, key: &str, expected: &str) -> Result<u32, FormatError> {
        let v = self.require(key, expected)?;
        value_uint(v).ok_or_else(|| self.err(key, format!("expected {expected}, found {}", describe(v))))
    }

    /// A list of exactly `count` numbers (any count when `None`).
    pub fn numbers(&self, key: &str, count: Option<usize>, expected: &str) -> Result<Vec<f64>, FormatError> {
        let v = self.require(key, expected)?;
        self.numbers_of(key, v, count, expected)
    }

    fn numbers_of(
        &self,
        key: &str,
        v: &Value,
        count: Option<usize>,
        expected: &str,
    ) -> Result<Vec<f64>, FormatError> {
        let Value::Sequence(seq) = untag(v) else {
            return Err(self.err(key, format!("expected {expected}, found {}", describe(v))));
        };
        let mut out = Vec::with_capacity(seq.len());
        for (i, item) in seq.iter().enumerate() {
            match as_f64(item) {
                Some(x) => out.push(x),
                None => {
                    return Err(self.err(
                        key,
                        format!("item {}: expected a number, found {}", i + 1, describe(item)),
                    ))
                }
            }
        }
        if let Some(n) = count {
            if out.len() != n {
                return Err(self.err(key, format!("expected {expected}, found {} numbers", out.len())));
            }
        }
        Ok(out)
    }

    /// A matrix `{rows, cols, data}` (OpenCV's `!!opencv-matrix`, ROS and EuRoC alike).
    pub fn matrix(&self, key: &str) -> Result<RawMatrix, FormatError> {
        let v = self.require(key, "a matrix with rows, cols and data")?;
        let Value::Mapping(m) = v else {
            return Err(self.err(
                key,
                format!(
                    "expected a matrix with rows, cols and data, found {}",
                    describe(v)
                ),
            ));
        };
        let dim = |name: &str| -> Result<usize, FormatError> {
            let d = m
                .get(name)
                .ok_or_else(|| self.err(key, format!("matrix has no '{name}'")))?;
            value_uint(d).map(|x| x as usize).ok_or_else(|| {
                self.err(
                    key,
                    format!("'{name}': expected a non-negative integer, found {}", describe(d)),
                )
            })
        };
        let rows = dim("rows")?;
        let cols = dim("cols")?;
        let data_v = m
            .get("data")
            .ok_or_else(|| self.err(key, "matrix has no 'data'"))?;
        let data = self.numbers_of(key, data_v, None, "a list of numbers")?;
        if data.len() != rows * cols {
            return Err(self.err(
                key,
                format!(
                    "rows: {rows}, cols: {cols} needs {} numbers in 'data', found {}",
                    rows * cols,
                    data.len()
                ),
            ));
        }
        Ok(RawMatrix { rows, cols, data })
    }

    /// A matrix of exactly `rows` x `cols`.
    pub fn matrix_shape(&self, key: &str, rows: usize, cols: usize) -> Result<RawMatrix, FormatError> {
        let m = self.matrix(key)?;
        if m.rows != rows || m.cols != cols {
            return Err(self.err(
                key,
                format!("expected a {rows}x{cols} matrix, found {}x{}", m.rows, m.cols),
            ));
        }
        Ok(m)
    }

    /// A vector stored as a 1xN or Nx1 matrix.
    pub fn vector(&self, key: &str) -> Result<Vec<f64>, FormatError> {
        let m = self.matrix(key)?;
        if m.rows != 1 && m.cols != 1 && !m.data.is_empty() {
            return Err(self.err(
                key,
                format!("expected a 1xN or Nx1 matrix, found {}x{}", m.rows, m.cols),
            ));
        }
        Ok(m.data)
    }
}

fn value_uint(v: &Value) -> Option<u32> {
    match untag(v) {
        Value::Number(n) => n.as_u64().and_then(|x| u32::try_from(x).ok()),
        _ => None,
    }
}

impl RawMatrix {
    /// As a fixed-size nalgebra matrix (the shape must already be checked).
    pub fn to_smatrix<const R: usize, const C: usize>(&self) -> nalgebra::SMatrix<f64, R, C> {
        nalgebra::SMatrix::from_fn(|r, c| self.data.get(r * self.cols + c).copied().unwrap_or(f64::NAN))
    }
}

/// A number in its shortest exact form (`{:?}`), with YAML's spellings of non-finite values
/// (which OpenCV's `FileStorage` also reads).
pub(crate) fn num(x: f64) -> String {
    if x.is_nan() {
        ".nan".into()
    } else if x == f64::INFINITY {
        ".inf".into()
    } else if x == f64::NEG_INFINITY {
        "-.inf".into()
    } else {
        format!("{x:?}")
    }
}

/// `[ a, b, c ]` with exact numbers.
pub(crate) fn flow_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|&v| num(v)).collect();
    format!("[ {} ]", items.join(", "))
}

/// Row-major data of a nalgebra matrix.
pub(crate) fn row_major<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<f64> {
    (0..R).flat_map(|r| (0..C).map(move |c| m[(r, c)])).collect()
}

/// Append a ROS-style `{rows, cols, data}` block (OpenCV's tagged matrices are written by
/// [`crate::filestorage::StorageWriter`]).
pub(crate) fn write_matrix(out: &mut String, key: &str, rows: usize, cols: usize, data: &[f64]) {
    let _ = writeln!(out, "{key}:");
    let _ = writeln!(out, "  rows: {rows}");
    let _ = writeln!(out, "  cols: {cols}");
    let _ = writeln!(out, "  data: {}", flow_list(data));
}
