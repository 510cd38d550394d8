//! Writing OpenCV `FileStorage` text in either of its dialects, YAML (`%YAML:1.0`) or XML
//! (`<opencv_storage>`), key by key: integers, reals, integer lists and `opencv-matrix`
//! blocks of doubles. Numbers are written in Rust's shortest exact form, so a file read back
//! (here or by OpenCV) gives the same doubles.
//!
//! The calibration writers of [`crate::opencv_yaml`] use it, and so can a tool that adds
//! keys of its own to a calibration file (`stereo-synth` writes its board poses so).

use std::fmt::Write as _;
use std::path::Path;

use crate::yaml::{flow_list, num};

/// OpenCV FileStorage's two text dialects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// `%YAML:1.0` with `!!opencv-matrix` tags.
    Yaml,
    /// `<?xml version="1.0"?>` with an `<opencv_storage>` root and `type_id="opencv-matrix"`.
    Xml,
}

impl Dialect {
    /// The dialect OpenCV would pick for this file name: XML for `.xml`, YAML otherwise.
    pub fn of_path(path: &Path) -> Dialect {
        let xml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml"));
        if xml {
            Dialect::Xml
        } else {
            Dialect::Yaml
        }
    }
}

/// A FileStorage text being written, key after key; [`StorageWriter::finish`] gives it.
#[derive(Debug)]
pub struct StorageWriter {
    dialect: Dialect,
    out: String,
}

/// A number as OpenCV's XML writer spells it (`.Nan`, `.Inf`, `-.Inf` for non-finite).
fn xml_num(x: f64) -> String {
    if x.is_nan() {
        ".Nan".into()
    } else if x == f64::INFINITY {
        ".Inf".into()
    } else if x == f64::NEG_INFINITY {
        "-.Inf".into()
    } else {
        format!("{x:?}")
    }
}

impl StorageWriter {
    /// Start a file with the dialect's header.
    pub fn new(dialect: Dialect) -> Self {
        let out = match dialect {
            Dialect::Yaml => "%YAML:1.0\n---\n".to_owned(),
            Dialect::Xml => "<?xml version=\"1.0\"?>\n<opencv_storage>\n".to_owned(),
        };
        StorageWriter { dialect, out }
    }

    /// The dialect being written.
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// A comment line (`--` is not allowed inside an XML comment and is replaced).
    pub fn comment(&mut self, text: &str) -> &mut Self {
        match self.dialect {
            Dialect::Yaml => {
                let _ = writeln!(self.out, "# {text}");
            }
            Dialect::Xml => {
                let _ = writeln!(self.out, "<!-- {} -->", text.replace("--", "- -"));
            }
        }
        self
    }

    /// An integer scalar.
    pub fn int(&mut self, key: &str, value: i64) -> &mut Self {
        match self.dialect {
            Dialect::Yaml => {
                let _ = writeln!(self.out, "{key}: {value}");
            }
            Dialect::Xml => {
                let _ = writeln!(self.out, "<{key}>{value}</{key}>");
            }
        }
        self
    }

    /// A real scalar.
    pub fn real(&mut self, key: &str, value: f64) -> &mut Self {
        match self.dialect {
            Dialect::Yaml => {
                let _ = writeln!(self.out, "{key}: {}", num(value));
            }
            Dialect::Xml => {
                let _ = writeln!(self.out, "<{key}>{}</{key}>", xml_num(value));
            }
        }
        self
    }

    /// A list of integers (a FileStorage sequence, e.g. `validRoi1`).
    pub fn int_list(&mut self, key: &str, values: &[i64]) -> &mut Self {
        let items: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        match self.dialect {
            Dialect::Yaml => {
                let _ = writeln!(self.out, "{key}: [ {} ]", items.join(", "));
            }
            Dialect::Xml => {
                let _ = writeln!(self.out, "<{key}>\n  {}</{key}>", items.join(" "));
            }
        }
        self
    }

    /// A `rows` x `cols` matrix of doubles (`dt: d`), `data` row-major.
    pub fn matrix(&mut self, key: &str, rows: usize, cols: usize, data: &[f64]) -> &mut Self {
        match self.dialect {
            Dialect::Yaml => {
                let _ = writeln!(self.out, "{key}: !!opencv-matrix");
                let _ = writeln!(self.out, "   rows: {rows}");
                let _ = writeln!(self.out, "   cols: {cols}");
                let _ = writeln!(self.out, "   dt: d");
                let _ = writeln!(self.out, "   data: {}", flow_list(data));
            }
            Dialect::Xml => {
                let items: Vec<String> = data.iter().map(|&v| xml_num(v)).collect();
                let _ = writeln!(self.out, "<{key} type_id=\"opencv-matrix\">");
                let _ = writeln!(self.out, "  <rows>{rows}</rows>");
                let _ = writeln!(self.out, "  <cols>{cols}</cols>");
                let _ = writeln!(self.out, "  <dt>d</dt>");
                let _ = writeln!(self.out, "  <data>\n    {}</data></{key}>", items.join(" "));
            }
        }
        self
    }

    /// The whole text.
    pub fn finish(mut self) -> String {
        if self.dialect == Dialect::Xml {
            self.out.push_str("</opencv_storage>\n");
        }
        self.out
    }
}
