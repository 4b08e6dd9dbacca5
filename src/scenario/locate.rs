//! Input errors with file, line, column and field, and how they are located.
//!
//! Parse errors carry the TOML parser's span. Validation errors carry a
//! dotted field path (`law.lambda`, `kinematic.t0[1]`), which is looked up in
//! the document's spanned tree to find where the value was written.

use crate::error::FieldError;
use std::fmt;
use toml::de::{DeTable, DeValue};

/// A bad input: exit status 2, one clear message, no backtrace.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file (or `builtin:NAME`, or a command-line flag) it came from.
    pub source: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// 1-based column (in characters), when known.
    pub column: Option<usize>,
    /// The dotted field path, when known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl InputError {
    /// An error without a position.
    pub fn plain(source: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            source: source.into(),
            line: None,
            column: None,
            field: None,
            message: message.into(),
        }
    }

    /// From a TOML parse/deserialise error.
    pub fn from_toml(source: &str, text: &str, e: &toml::de::Error) -> Self {
        let (line, column) = match e.span() {
            Some(sp) => {
                let (l, c) = line_col(text, sp.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        let message = e.message().trim().replace('\n', " ");
        let field = extract_backticked(&message);
        Self {
            source: source.to_string(),
            line,
            column,
            field,
            message,
        }
    }

    /// From a validation error, locating its field in the text.
    pub fn from_field(source: &str, text: &str, e: &FieldError) -> Self {
        let pos = locate_field(text, &e.field).map(|off| line_col(text, off));
        Self {
            source: source.to_string(),
            line: pos.map(|p| p.0),
            column: pos.map(|p| p.1),
            field: Some(e.field.clone()),
            message: e.message.clone(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.source)?;
        if let (Some(l), Some(c)) = (self.line, self.column) {
            write!(f, ":{l}:{c}")?;
        }
        match &self.field {
            Some(field) if !self.message.contains(&format!("`{field}`")) => {
                write!(f, ": field `{field}`: {}", self.message)
            }
            _ => write!(f, ": {}", self.message),
        }
    }
}

impl std::error::Error for InputError {}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

fn extract_backticked(msg: &str) -> Option<String> {
    let start = msg.find('`')? + 1;
    let len = msg[start..].find('`')?;
    Some(msg[start..start + len].to_string())
}

/// Byte offset of the value at a dotted path (`a.b[2].c`) in TOML text; falls
/// back to the deepest enclosing key or table that exists.
pub fn locate_field(text: &str, path: &str) -> Option<usize> {
    let root = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut table: Option<&DeTable> = Some(root.get_ref());
    let mut value: Option<&DeValue> = None;
    for segment in path.split('.') {
        let (key, indices) = split_indices(segment);
        let t = match (table, value) {
            (Some(t), _) => t,
            (None, Some(DeValue::Table(t))) => t,
            _ => break,
        };
        let Some((k, v)) = t.iter().find(|(k, _)| k.get_ref().as_ref() == key) else {
            break;
        };
        best = Some(if v.span().start > 0 {
            v.span().start
        } else {
            k.span().start
        });
        let mut cur = v;
        for idx in indices {
            match cur.get_ref() {
                DeValue::Array(a) if idx < a.len() => {
                    cur = &a[idx];
                    best = Some(cur.span().start);
                }
                _ => break,
            }
        }
        table = None;
        value = Some(cur.get_ref());
    }
    best
}

fn split_indices(segment: &str) -> (&str, Vec<usize>) {
    match segment.find('[') {
        None => (segment, Vec::new()),
        Some(i) => {
            let idx = segment[i..]
                .split(['[', ']'])
                .filter(|s| !s.is_empty())
                .filter_map(|s| s.parse().ok())
                .collect();
            (&segment[..i], idx)
        }
    }
}
