//! Data tables: inline columns, CSV files with a header row, OpenSim .mot/.sto files.

use crate::spec::DataSpec;
use std::path::Path;

/// A table of named columns of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// (name, values) in file order.
    pub columns: Vec<(String, Vec<f64>)>,
}

impl Table {
    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map(|c| c.1.len()).unwrap_or(0)
    }
}

/// Loads a table; errors are messages for the caller to locate.
pub fn load_table(dir: &Path, spec: &DataSpec) -> Result<Table, String> {
    let table = match (&spec.file, spec.columns.is_empty()) {
        (Some(_), false) => return Err("give either `file` or `columns`, not both".into()),
        (None, true) => return Err("a data table needs `file` or `columns`".into()),
        (None, false) => Table {
            columns: spec
                .columns
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
        },
        (Some(f), true) => read_file(&dir.join(f))?,
    };
    let n = table.rows();
    if n == 0 {
        return Err("the table has no rows".into());
    }
    for (name, v) in &table.columns {
        if v.len() != n {
            return Err(format!(
                "column '{name}' has {} values but the first column has {n}",
                v.len()
            ));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!(
                "column '{name}' has a non-finite value at row {}",
                i + 1
            ));
        }
    }
    Ok(table)
}

/// Reads a CSV (comma, header row) or an OpenSim .mot/.sto (header up to `endheader`, then
/// tab- or whitespace-separated columns with a header row).
pub fn read_file(path: &Path) -> Result<Table, String> {
    let bytes = crate::spec::read_limited(path, crate::motion::MAX_FILE_SIZE, "data file")
        .map_err(|m| format!("{} ({})", m, path.display()))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| format!("the data file {} is not valid UTF-8 text", path.display()))?;
    parse_table(&text, path)
}

/// Parses the text of a data file; `path` names it in messages and its extension picks the
/// format, as in [`read_file`].
pub fn parse_table(text: &str, path: &Path) -> Result<Table, String> {
    // a UTF-8 byte order mark (spreadsheet exports) is not part of the header
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (body, first_line) = if ext == "mot" || ext == "sto" {
        let Some(i) = text.find("endheader") else {
            return Err(format!("{}: no `endheader` line", path.display()));
        };
        let after = &text[i..];
        let nl = after.find('\n').map(|k| k + 1).unwrap_or(after.len());
        let skipped = text[..i + nl].lines().count();
        (&text[i + nl..], skipped + 1)
    } else {
        (text, 1)
    };
    let mut lines = body
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(format!("{}: no header row", path.display()));
    };
    let split = |l: &str| -> Vec<String> {
        if l.contains(',') {
            l.split(',').map(|s| s.trim().to_string()).collect()
        } else {
            l.split_whitespace().map(|s| s.to_string()).collect()
        }
    };
    let names = split(header);
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (k, line) in lines {
        let cells = split(line);
        if cells.len() != names.len() {
            return Err(format!(
                "{}:{}: {} values but {} columns",
                path.display(),
                first_line + k,
                cells.len(),
                names.len()
            ));
        }
        for (j, c) in cells.iter().enumerate() {
            let v: f64 = c.parse().map_err(|_| {
                format!(
                    "{}:{}: '{c}' in column '{}' is not a number",
                    path.display(),
                    first_line + k,
                    names[j]
                )
            })?;
            if !v.is_finite() {
                return Err(format!(
                    "{}:{}: '{c}' in column '{}' is not a finite number; \
                     every cell of a table must be one",
                    path.display(),
                    first_line + k,
                    names[j]
                ));
            }
            cols[j].push(v);
        }
    }
    Ok(Table {
        columns: names.into_iter().zip(cols).collect(),
    })
}
