//! Time histories: named columns with units, one row per output time, streamed to CSV.
//!
//! A [`History`] keeps every row in memory (for the plots and the report) and, when opened on
//! a file, also appends each row to the CSV as soon as it is recorded and flushes it, so a
//! run that stops early keeps every row written so far. The CSV is plain: one header line
//! `name [unit],…`, then rows of `{:.9e}` numbers; the first column is always `time [s]`.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::ScenarioError;

/// A column: its name and its unit (SI; `"1"` for dimensionless, `"%"` for percentages).
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Name, e.g. `"pressure frontal"`.
    pub name: String,
    /// Unit, e.g. `"Pa"`.
    pub unit: String,
}

impl Column {
    /// A column named `name` in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }

    /// The CSV header cell, `name [unit]`.
    pub fn header(&self) -> String {
        format!("{} [{}]", self.name, self.unit)
    }
}

/// A time-history table; column 0 is time in seconds.
#[derive(Debug)]
pub struct History {
    columns: Vec<Column>,
    rows: Vec<Vec<f64>>,
    file: Option<(PathBuf, std::io::BufWriter<std::fs::File>)>,
}

impl History {
    /// An in-memory history with `time [s]` followed by `columns`.
    pub fn new(columns: Vec<Column>) -> Self {
        let mut all = vec![Column::new("time", "s")];
        all.extend(columns);
        Self {
            columns: all,
            rows: Vec::new(),
            file: None,
        }
    }

    /// A history that also streams to the CSV file `path` (created or truncated; the header
    /// is written at once).
    pub fn create(path: &Path, columns: Vec<Column>) -> Result<Self, ScenarioError> {
        let mut h = Self::new(columns);
        let f = std::fs::File::create(path).map_err(|e| ScenarioError::io(path, e))?;
        let mut w = std::io::BufWriter::new(f);
        let header: Vec<String> = h.columns.iter().map(Column::header).collect();
        writeln!(w, "{}", header.join(",")).map_err(|e| ScenarioError::io(path, e))?;
        w.flush().map_err(|e| ScenarioError::io(path, e))?;
        h.file = Some((path.to_path_buf(), w));
        Ok(h)
    }

    /// The columns, time first.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The recorded rows (time first).
    pub fn rows(&self) -> &[Vec<f64>] {
        &self.rows
    }

    /// Index of the column called `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// The values of column `name` over time.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.index(name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    /// The times of the rows, s.
    pub fn times(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r[0]).collect()
    }

    /// Appends a row at time `t` with `values` (one per non-time column), writing it to the
    /// CSV when the history streams to a file. Times must increase strictly.
    pub fn push(&mut self, t: f64, values: &[f64]) -> Result<(), ScenarioError> {
        if values.len() + 1 != self.columns.len() {
            return Err(ScenarioError::Internal(format!(
                "history row has {} values for {} columns",
                values.len(),
                self.columns.len() - 1
            )));
        }
        if let Some(last) = self.rows.last() {
            if t <= last[0] {
                return Err(ScenarioError::Internal(format!(
                    "history time {t} s does not follow {} s",
                    last[0]
                )));
            }
        }
        let mut row = Vec::with_capacity(values.len() + 1);
        row.push(t);
        row.extend_from_slice(values);
        if let Some((path, w)) = &mut self.file {
            let cells: Vec<String> = row.iter().map(|v| format!("{v:.9e}")).collect();
            writeln!(w, "{}", cells.join(","))
                .and_then(|_| w.flush())
                .map_err(|e| ScenarioError::io(path, e))?;
        }
        self.rows.push(row);
        Ok(())
    }

    /// The path of the CSV file, if the history streams to one.
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(|(p, _)| p.as_path())
    }
}

/// Reads a CSV of numbers with one header line (as [`History`] writes, `#` comment lines
/// allowed): the header cells and the rows. Errors name the file, line and cell.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::io(path, e))?;
    parse_csv(&text, &path.display().to_string())
}

/// [`read_csv`] on text; `origin` names the source in errors.
pub fn parse_csv(text: &str, origin: &str) -> Result<(Vec<String>, Vec<Vec<f64>>), ScenarioError> {
    let mut header = None;
    let mut rows = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        match &header {
            None => header = Some(cells.iter().map(|s| s.to_string()).collect::<Vec<_>>()),
            Some(h) => {
                if cells.len() != h.len() {
                    return Err(ScenarioError::Csv {
                        origin: origin.to_string(),
                        line: ln + 1,
                        reason: format!("{} cells, the header has {}", cells.len(), h.len()),
                    });
                }
                let mut row = Vec::with_capacity(cells.len());
                for c in cells {
                    let v: f64 = c.parse().map_err(|_| ScenarioError::Csv {
                        origin: origin.to_string(),
                        line: ln + 1,
                        reason: format!("'{c}' is not a number"),
                    })?;
                    if !v.is_finite() {
                        return Err(ScenarioError::Csv {
                            origin: origin.to_string(),
                            line: ln + 1,
                            reason: format!("'{c}' is not finite"),
                        });
                    }
                    row.push(v);
                }
                rows.push(row);
            }
        }
    }
    let header = header.ok_or_else(|| ScenarioError::Csv {
        origin: origin.to_string(),
        line: 0,
        reason: "no header line".into(),
    })?;
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_rows_and_reads_them_back() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.csv");
        let mut h = History::create(&p, vec![Column::new("force", "N")]).unwrap();
        h.push(0.0, &[1.5]).unwrap();
        h.push(1e-4, &[-2.25e3]).unwrap();
        // Written already, before the history is dropped.
        let (head, rows) = read_csv(&p).unwrap();
        assert_eq!(head, vec!["time [s]", "force [N]"]);
        assert_eq!(rows, vec![vec![0.0, 1.5], vec![1e-4, -2.25e3]]);
        assert_eq!(h.column("force").unwrap(), vec![1.5, -2.25e3]);
        assert!(h.push(1e-4, &[0.0]).is_err(), "non-increasing time");
        assert!(h.push(2e-4, &[0.0, 1.0]).is_err(), "wrong width");
    }

    #[test]
    fn csv_errors_name_line_and_cell() {
        let e = parse_csv("t,f\n0,1\n1,abc\n", "x.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.csv") && e.contains("line 3") && e.contains("abc"),
            "{e}"
        );
        let e = parse_csv("t,f\n0,1,2\n", "y.csv").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        assert!(parse_csv("# only a comment\n", "z.csv").is_err());
    }
}
