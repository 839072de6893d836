//! Numeric CSV tables: a header row naming the columns, one row of numbers
//! per record, `#` comment lines (which are kept, since some files carry
//! metadata there). Every failure names the file, the line and the field.

use std::collections::BTreeMap;
use std::path::Path;

/// Why a numeric CSV table cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        message: String,
    },
    /// A required column is missing from the header.
    #[error("{path}: line {line}: header has no column {column:?} (it has: {have}); expected columns {expected}")]
    MissingColumn {
        /// The file.
        path: String,
        /// The header's line (1-based).
        line: u64,
        /// The missing column.
        column: String,
        /// The columns the header has.
        have: String,
        /// What the caller expected, in words.
        expected: String,
    },
    /// A row is malformed (wrong number of fields, bad UTF-8).
    #[error("{path}: line {line}: {message}")]
    Row {
        /// The file.
        path: String,
        /// The row's line (1-based).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A field is not a finite number.
    #[error("{path}: line {line}: field {field}: {value:?} is not a finite number")]
    Field {
        /// The file.
        path: String,
        /// The row's line (1-based).
        line: u64,
        /// The column name.
        field: String,
        /// The text found.
        value: String,
    },
    /// The table has a header but no rows.
    #[error("{path}: no data rows")]
    Empty {
        /// The file.
        path: String,
    },
}

/// A numeric table: named columns, rows with their line numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The file the table came from (for messages).
    pub path: String,
    /// Column names, trimmed, in header order.
    pub columns: Vec<String>,
    /// The rows: (line number, values in column order). Empty fields of
    /// optional columns are NaN.
    pub rows: Vec<(u64, Vec<f64>)>,
    /// `#` comment lines (without the `#`), in order.
    pub comments: Vec<String>,
}

impl Table {
    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Whether the table has all the named columns.
    pub fn has_all(&self, names: &[&str]) -> bool {
        names.iter().all(|n| self.column(n).is_some())
    }

    /// Indices of the named columns, or the error naming the first missing.
    pub fn require(&self, names: &[&str], expected: &str) -> Result<Vec<usize>, TableError> {
        names
            .iter()
            .map(|n| {
                self.column(n).ok_or_else(|| TableError::MissingColumn {
                    path: self.path.clone(),
                    line: 1,
                    column: (*n).to_string(),
                    have: self.columns.join(","),
                    expected: expected.to_string(),
                })
            })
            .collect()
    }
}

/// Read a numeric CSV file. `required` columns must be present and hold a
/// finite number in every row; other columns may be empty (NaN) but, when
/// filled, must be numbers too. Columns named in `text_columns` are kept
/// as NaN without parsing (free text such as a label).
pub fn read_table(
    path: &Path,
    required: &[&str],
    text_columns: &[&str],
    expected: &str,
) -> Result<Table, TableError> {
    let text = std::fs::read_to_string(path).map_err(|e| TableError::Read {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    parse_table(
        &text,
        &path.display().to_string(),
        required,
        text_columns,
        expected,
    )
}

/// Parse numeric CSV text (see [`read_table`]); `path` is used in messages.
pub fn parse_table(
    text: &str,
    path: &str,
    required: &[&str],
    text_columns: &[&str],
    expected: &str,
) -> Result<Table, TableError> {
    let mut comments = Vec::new();
    for line in text.lines() {
        if let Some(c) = line.trim_start().strip_prefix('#') {
            comments.push(c.trim().to_string());
        }
    }
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(text.as_bytes());
    let headers = rdr.headers().map_err(|e| TableError::Row {
        path: path.to_string(),
        line: 1,
        message: format!("bad header: {e}"),
    })?;
    let columns: Vec<String> = headers.iter().map(|h| h.trim().to_string()).collect();
    let header_line = headers
        .position()
        .map(|p| line_of(text, p.byte()))
        .unwrap_or(1);
    let mut table = Table {
        path: path.to_string(),
        columns,
        rows: Vec::new(),
        comments,
    };
    let req_idx = table.require(required, expected).map_err(|e| match e {
        TableError::MissingColumn {
            path,
            column,
            have,
            expected,
            ..
        } => TableError::MissingColumn {
            path,
            line: header_line,
            column,
            have,
            expected,
        },
        other => other,
    })?;
    let mut dup = BTreeMap::new();
    for (i, c) in table.columns.iter().enumerate() {
        if let Some(first) = dup.insert(c.clone(), i) {
            return Err(TableError::Row {
                path: path.to_string(),
                line: header_line,
                message: format!(
                    "column {c:?} appears twice (columns {} and {})",
                    first + 1,
                    i + 1
                ),
            });
        }
    }
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| line_of(text, p.byte())).unwrap_or(0);
            TableError::Row {
                path: path.to_string(),
                line,
                message: match e.kind() {
                    csv::ErrorKind::UnequalLengths {
                        expected_len, len, ..
                    } => format!("{len} fields, the header has {expected_len}"),
                    _ => e.to_string(),
                },
            }
        })?;
        // The csv crate's own line count skips blank lines; count from the byte offset.
        let line = rec.position().map(|p| line_of(text, p.byte())).unwrap_or(0);
        let mut values = Vec::with_capacity(table.columns.len());
        for (i, field) in rec.iter().enumerate() {
            let name = &table.columns[i];
            if text_columns.contains(&name.as_str()) {
                values.push(f64::NAN);
                continue;
            }
            let is_required = req_idx.contains(&i);
            if field.is_empty() && !is_required {
                values.push(f64::NAN);
                continue;
            }
            match field.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    return Err(TableError::Field {
                        path: path.to_string(),
                        line,
                        field: name.clone(),
                        value: field.to_string(),
                    })
                }
            }
        }
        table.rows.push((line, values));
    }
    if table.rows.is_empty() {
        return Err(TableError::Empty {
            path: path.to_string(),
        });
    }
    Ok(table)
}

/// The 1-based line number of a byte offset, skipping the blank and
/// comment lines the csv reader passes over before a record.
fn line_of(text: &str, byte: u64) -> u64 {
    let byte = (byte as usize).min(text.len());
    let mut line = text.as_bytes()[..byte]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u64
        + 1;
    // The offset may point at skipped blank/comment lines before the record.
    for l in text[byte..].split('\n') {
        let t = l.trim();
        if t.is_empty() || t.starts_with('#') {
            line += 1;
        } else {
            break;
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_numbers_comments_and_lines() {
        let t = parse_table(
            "# anchors: 1,2 3,4\nu1, u2,u3\n1,2,3\n\n4,5,6\n",
            "m.csv",
            &["u1", "u2", "u3"],
            &[],
            "u1,u2,u3",
        )
        .unwrap();
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.rows[0], (3, vec![1.0, 2.0, 3.0]));
        assert_eq!(t.rows[1].0, 5);
        assert_eq!(t.comments, vec!["anchors: 1,2 3,4".to_string()]);
    }

    #[test]
    fn bad_field_names_file_line_field() {
        let err = parse_table("u1,u2\n1,2\n3,abc\n", "m.csv", &["u1", "u2"], &[], "")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("m.csv") && err.contains("line 3") && err.contains("u2"),
            "{err}"
        );
    }

    #[test]
    fn missing_column_and_ragged_row_are_named() {
        let err = parse_table("u1,u2\n1,2\n", "m.csv", &["u1", "u3"], &[], "u1,u2,u3")
            .unwrap_err()
            .to_string();
        assert!(err.contains("u3"), "{err}");
        let err = parse_table("u1,u2\n1,2\n3\n", "m.csv", &["u1"], &[], "")
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 3"), "{err}");
    }

    #[test]
    fn empty_and_nan_are_refused() {
        assert!(matches!(
            parse_table("u1\n", "m.csv", &["u1"], &[], ""),
            Err(TableError::Empty { .. })
        ));
        let err = parse_table("u1\nNaN\n", "m.csv", &["u1"], &[], "").unwrap_err();
        assert!(matches!(err, TableError::Field { line: 2, .. }), "{err}");
    }
}
