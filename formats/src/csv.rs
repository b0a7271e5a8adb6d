//! The metrics CSV: a header once, then one row per call, each written with one `write` so
//! that a crash loses at most the row being written.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Appends rows of numbers to a CSV file such as `metrics.csv`.
///
/// Each row is formatted into one string and handed to the OS with a single `write` (no
/// user-space buffer), so after a crash or `kill -9` the file holds every complete row that
/// was written. Numbers are written with Rust's shortest round-trip formatting (`0.1` stays
/// `0.1`, `29.812345678` keeps all its digits, integers such as steps have no `.0`), missing
/// values as empty fields, non-finite ones as `NaN`, `inf`, `-inf` (which Python, pandas and
/// numpy all read).
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("metrics.csv");
/// let mut w = formats::MetricsWriter::create(&path, &["step", "seconds", "psnr"]).unwrap();
/// w.write_row(&[100.0, 1.25, 24.2]).unwrap();
/// w.write_row_opt(&[Some(200.0), Some(2.5), None]).unwrap();
/// assert_eq!(std::fs::read_to_string(&path).unwrap(), "step,seconds,psnr\n100,1.25,24.2\n200,2.5,\n");
/// ```
#[derive(Debug)]
pub struct MetricsWriter {
    file: File,
    path: PathBuf,
    columns: Vec<String>,
}

fn check_columns(path: &Path, columns: &[&str]) -> Result<()> {
    if columns.is_empty() {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            reason: "a metrics file needs at least one column".into(),
        });
    }
    for (i, c) in columns.iter().enumerate() {
        if c.is_empty() || c.contains([',', '"', '\n', '\r']) || c.trim() != *c {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                reason: format!(
                    "column name {c:?} must be non-empty, without commas, quotes, newlines or surrounding spaces"
                ),
            });
        }
        if columns[..i].contains(c) {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                reason: format!("column name {c:?} appears twice"),
            });
        }
    }
    Ok(())
}

/// Format one value: integers exactly without `.0`, other finite values with the shortest
/// representation that reads back to the same f64.
pub(crate) fn format_value(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

impl MetricsWriter {
    /// Create (or truncate) `path` and write the header `columns` joined by commas.
    pub fn create(path: impl AsRef<Path>, columns: &[&str]) -> Result<Self> {
        let path = path.as_ref();
        check_columns(path, columns)?;
        let mut file = File::create(path).map_err(|e| Error::io("create", path, e))?;
        let header = columns.join(",") + "\n";
        file.write_all(header.as_bytes())
            .map_err(|e| Error::io("write", path, e))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            columns: columns.iter().map(|s| s.to_string()).collect(),
        })
    }

    /// Reopen `path` to append rows for a resumed run.
    ///
    /// If the file does not exist or is empty it is created with the header. Otherwise its
    /// first line must equal the header `columns` (else an error naming both); a partial last
    /// line left by a crash mid-write (no final newline) is cut off so that the next row
    /// starts on a line of its own.
    pub fn append(path: impl AsRef<Path>, columns: &[&str]) -> Result<Self> {
        let path = path.as_ref();
        check_columns(path, columns)?;
        let len = match fs::metadata(path) {
            Ok(m) => m.len(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
            Err(e) => return Err(Error::io("read", path, e)),
        };
        if len == 0 {
            return Self::create(path, columns);
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| Error::io("open", path, e))?;
        let mut text = Vec::new();
        file.read_to_end(&mut text)
            .map_err(|e| Error::io("read", path, e))?;
        let header_end = text.iter().position(|&b| b == b'\n').unwrap_or(text.len());
        let found = String::from_utf8_lossy(&text[..header_end]);
        let found = found.trim_end_matches('\r');
        let expected = columns.join(",");
        if found != expected {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                reason: format!(
                    "its header `{found}` does not match the expected `{expected}` (a different run's file?)"
                ),
            });
        }
        // Keep everything up to and including the last newline.
        let keep = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        if keep < text.len() {
            file.set_len(keep as u64)
                .map_err(|e| Error::io("truncate", path, e))?;
        }
        file.seek(SeekFrom::End(0))
            .map_err(|e| Error::io("seek", path, e))?;
        let mut w = Self {
            file,
            path: path.to_path_buf(),
            columns: columns.iter().map(|s| s.to_string()).collect(),
        };
        if keep == 0 {
            // Only a partial header was there: write it again.
            let header = expected + "\n";
            w.file
                .write_all(header.as_bytes())
                .map_err(|e| Error::io("write", path, e))?;
        }
        Ok(w)
    }

    /// The column names.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Append one row; `values.len()` must equal the number of columns.
    pub fn write_row(&mut self, values: &[f64]) -> Result<()> {
        let cells: Vec<String> = values.iter().map(|&v| format_value(v)).collect();
        self.write_cells(&cells)
    }

    /// Append one row in which `None` is a missing value (an empty field), e.g. a validation
    /// PSNR on a step without evaluation.
    pub fn write_row_opt(&mut self, values: &[Option<f64>]) -> Result<()> {
        let cells: Vec<String> = values
            .iter()
            .map(|v| v.map(format_value).unwrap_or_default())
            .collect();
        self.write_cells(&cells)
    }

    fn write_cells(&mut self, cells: &[String]) -> Result<()> {
        if cells.len() != self.columns.len() {
            return Err(Error::Csv {
                path: self.path.clone(),
                reason: format!(
                    "a row has {} values but the header has {} columns ({})",
                    cells.len(),
                    self.columns.len(),
                    self.columns.join(",")
                ),
            });
        }
        let line = cells.join(",") + "\n";
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| Error::io("write", &self.path, e))
    }

    /// Flush the file's data to disk (`fsync`); rows already survive a process crash
    /// without this, it only matters for a power cut.
    pub fn sync(&mut self) -> Result<()> {
        self.file
            .sync_data()
            .map_err(|e| Error::io("sync", &self.path, e))
    }
}

/// A metrics CSV read back: its header and its rows (`None` for empty fields).
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Column names, in file order.
    pub columns: Vec<String>,
    /// One entry per row, one value per column.
    pub rows: Vec<Vec<Option<f64>>>,
}

impl Metrics {
    /// The values of column `name`, one per row, or `None` when there is no such column.
    pub fn column(&self, name: &str) -> Option<Vec<Option<f64>>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

/// Read a metrics CSV written by [`MetricsWriter`] (a trailing partial row is ignored).
pub fn read_metrics(path: impl AsRef<Path>) -> Result<Metrics> {
    let path = path.as_ref();
    let text = fs::read_to_string(path).map_err(|e| Error::io("read", path, e))?;
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut lines = complete.lines();
    let header = lines.next().ok_or_else(|| Error::Csv {
        path: path.to_path_buf(),
        reason: "the file has no header line".into(),
    })?;
    let columns: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != columns.len() {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                reason: format!(
                    "line {} has {} fields, the header has {}",
                    n + 2,
                    cells.len(),
                    columns.len()
                ),
            });
        }
        let row = cells
            .iter()
            .map(|c| {
                let c = c.trim();
                if c.is_empty() {
                    Ok(None)
                } else {
                    c.parse::<f64>().map(Some).map_err(|_| Error::Csv {
                        path: path.to_path_buf(),
                        reason: format!("line {}: {c:?} is not a number", n + 2),
                    })
                }
            })
            .collect::<Result<Vec<_>>>()?;
        rows.push(row);
    }
    Ok(Metrics { columns, rows })
}
