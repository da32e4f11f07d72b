//! Minimal comma-separated tables (Sinew's CSV inputs and outputs: no quoting, a header row).

use std::path::{Path, PathBuf};

use crate::ImportError;

/// A parsed CSV table with the source line of every row.
#[derive(Debug, Clone)]
pub struct Table {
    /// File the table came from (for messages).
    pub path: PathBuf,
    /// Column names.
    pub header: Vec<String>,
    /// Cells, row by row (every row has `header.len()` cells).
    pub rows: Vec<Vec<String>>,
    /// 1-based source line of each row.
    pub lines: Vec<usize>,
}

/// Reads a CSV file.
///
/// # Errors
/// [`ImportError::Io`] or [`ImportError::Table`] naming the line.
pub fn read_csv(path: &Path) -> Result<Table, ImportError> {
    // Bounded: a device, a pipe or an oversized file is refused, not read forever.
    let text = crate::read_text(path, crate::MAX_INPUT_BYTES)?;
    parse_csv(&text, path)
}

/// Parses CSV text: the first non-empty line is the header; blank lines are skipped.
///
/// # Errors
/// [`ImportError::Table`] for an empty file or a row with the wrong number of cells.
pub fn parse_csv(text: &str, path: &Path) -> Result<Table, ImportError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header_line) = lines.next().ok_or_else(|| ImportError::Table {
        path: path.to_owned(),
        line: 1,
        message: "empty file: expected a header row".to_owned(),
    })?;
    let header: Vec<String> = header_line.split(',').map(|s| s.trim().to_owned()).collect();
    let mut rows = Vec::new();
    let mut row_lines = Vec::new();
    for (i, line) in lines {
        let cells: Vec<String> = line.split(',').map(|s| s.trim().to_owned()).collect();
        if cells.len() != header.len() {
            return Err(ImportError::Table {
                path: path.to_owned(),
                line: i + 1,
                message: format!("{} cells, but the header has {} columns", cells.len(), header.len()),
            });
        }
        rows.push(cells);
        row_lines.push(i + 1);
    }
    Ok(Table { path: path.to_owned(), header, rows, lines: row_lines })
}

impl Table {
    /// Index of a column by name.
    #[must_use]
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Index of a column that must exist.
    ///
    /// # Errors
    /// [`ImportError::Table`] naming the missing column.
    pub fn require_column(&self, name: &str) -> Result<usize, ImportError> {
        self.column(name).ok_or_else(|| ImportError::Table {
            path: self.path.clone(),
            line: 1,
            message: format!("missing column `{name}`"),
        })
    }

    /// Cell `(row, col)` as a finite number.
    ///
    /// # Errors
    /// [`ImportError::Table`] naming line and column for text that is not a finite number.
    pub fn number(&self, row: usize, col: usize) -> Result<f64, ImportError> {
        let cell = &self.rows[row][col];
        match cell.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(ImportError::Table {
                path: self.path.clone(),
                line: self.lines[row],
                message: format!("column `{}`: `{cell}` is not a finite number", self.header[col]),
            }),
        }
    }
}
