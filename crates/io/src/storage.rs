//! OpenSim motion and storage files (`.mot`, `.sto`): reading, writing, and conversion to SI.
//!
//! The format: a name line, header lines (`key=value` pairs such as `version=1`, `nRows=211`,
//! `nColumns=24`, `inDegrees=yes`, and free text) up to a line `endheader`, then a line of
//! column labels starting with `time`, then one row of numbers per time. Labels are
//! tab-separated (space-separated if the line has no tab); values are separated by any
//! whitespace, and trailing tabs are allowed.
//!
//! ```
//! use std::path::Path;
//! use sinew_io::storage::{parse_storage, storage_to_string};
//!
//! let text = "Coordinates\nversion=1\nnRows=2\nnColumns=2\ninDegrees=yes\nendheader\n\
//!             time\tknee_angle_r\n0.5\t-19.85\n0.51666667\t-13.62\n";
//! let mut motion = parse_storage(text, Path::new("walk.mot")).unwrap();
//! assert_eq!(motion.nrows(), 2);
//! assert!(motion.in_degrees());
//! motion.to_si_mut(&|label: &str| label.ends_with("_angle_r"));
//! assert!((motion.column("knee_angle_r").unwrap()[0] - (-19.85f64).to_radians()).abs() < 1e-15);
//! let again = parse_storage(&storage_to_string(&motion), Path::new("copy.sto")).unwrap();
//! assert_eq!(again.columns(), motion.columns());
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::ImportError;

/// A table of samples over time, as in an OpenSim `.mot` / `.sto` file.
///
/// Shape (always): one column per label, one value per time in every column. Content
/// invariants, guaranteed by [`parse_storage`] and [`Storage::try_new`] and checked by
/// [`write_storage`] (not by [`Storage::new`], whose data may come from a computation that
/// went wrong): `time` is finite and strictly increasing, every value is finite, and labels
/// are non-empty, unique, not `time`, and free of tabs and line breaks.
/// Values are in the file's units: angles are in degrees when [`Storage::in_degrees`] says so
/// (use [`Storage::to_si`] to convert); everything else is SI in OpenSim's files.
#[derive(Debug, Clone, PartialEq)]
pub struct Storage {
    name: String,
    header: Vec<(String, String)>,
    description: Vec<String>,
    in_degrees: bool,
    labels: Vec<String>,
    time: Vec<f64>,
    columns: Vec<Vec<f64>>,
}

/// The most data columns (besides `time`) a `.mot` / `.sto` file may have: far more than any
/// model's coordinates, muscles and states, and small enough that a label line of garbage
/// cannot make the reader allocate gigabytes before the first row.
pub const MAX_STORAGE_COLUMNS: usize = 1 << 20;

impl Storage {
    /// A storage from columns: `labels[j]` names `columns[j]` (the time column is separate and
    /// has no label here). The header is empty; the writer generates `version`, `nRows`,
    /// `nColumns` and `inDegrees`.
    ///
    /// The content is not checked here (values may be NaN or huge, times may repeat, labels
    /// may be odd): [`write_storage`] reports such data as [`ImportError::InvalidData`]
    /// naming the column and row, and [`Storage::try_new`] checks it up front.
    ///
    /// # Panics
    /// Only if the shapes disagree (not one label per column, or a column whose length is
    /// not the number of times): a bug in the caller, never a property of the data.
    #[must_use]
    pub fn new(
        name: impl Into<String>,
        labels: Vec<String>,
        time: Vec<f64>,
        columns: Vec<Vec<f64>>,
        in_degrees: bool,
    ) -> Self {
        assert_eq!(labels.len(), columns.len(), "Storage::new: one label per column");
        for (label, column) in labels.iter().zip(&columns) {
            assert_eq!(column.len(), time.len(), "Storage::new: column `{label}` has the wrong length");
        }
        let name = name.into().replace(['\n', '\r'], " ");
        Self { name, header: Vec::new(), description: Vec::new(), in_degrees, labels, time, columns }
    }

    /// [`Storage::new`] with every invariant checked: shapes, finite and strictly increasing
    /// times, finite values, and valid, unique labels.
    ///
    /// # Errors
    /// [`ImportError::InvalidData`] (with `path: None`) naming the column, row and value.
    pub fn try_new(
        name: impl Into<String>,
        labels: Vec<String>,
        time: Vec<f64>,
        columns: Vec<Vec<f64>>,
        in_degrees: bool,
    ) -> Result<Self, ImportError> {
        let invalid = |column: Option<&str>, message: String| ImportError::InvalidData {
            path: None,
            column: column.map(str::to_owned),
            row: None,
            value: None,
            message,
        };
        if labels.len() != columns.len() {
            return Err(invalid(None, format!("{} labels for {} columns", labels.len(), columns.len())));
        }
        for (label, column) in labels.iter().zip(&columns) {
            if column.len() != time.len() {
                return Err(invalid(Some(label), format!("{} values for {} times", column.len(), time.len())));
            }
        }
        let storage = Self::new(name, labels, time, columns, in_degrees);
        storage.check(None)?;
        Ok(storage)
    }

    /// Checks the content invariants (see [`Storage`]); `path` names the file being written.
    fn check(&self, path: Option<&Path>) -> Result<(), ImportError> {
        let invalid =
            |column: Option<&str>, row: Option<usize>, value: Option<f64>, message: &str| ImportError::InvalidData {
                path: path.map(Path::to_owned),
                column: column.map(str::to_owned),
                row,
                value,
                message: message.to_owned(),
            };
        if let Some(i) = self.time.iter().position(|t| !t.is_finite()) {
            return Err(invalid(Some("time"), Some(i), Some(self.time[i]), "the time is NaN or infinite"));
        }
        if let Some(i) = self.time.windows(2).position(|w| w[0] >= w[1]) {
            let message = format!("the time does not increase after {} s (times must strictly increase)", self.time[i]);
            return Err(invalid(Some("time"), Some(i + 1), Some(self.time[i + 1]), &message));
        }
        let mut seen = std::collections::HashSet::with_capacity(self.labels.len());
        for (label, column) in self.labels.iter().zip(&self.columns) {
            if label.is_empty() || label.contains(['\t', '\n', '\r']) {
                return Err(invalid(Some(label), None, None, "the label is empty or contains a tab or line break"));
            }
            if label.eq_ignore_ascii_case("time") || !seen.insert(label.as_str()) {
                return Err(invalid(Some(label), None, None, "duplicate column label"));
            }
            if let Some(i) = column.iter().position(|v| !v.is_finite()) {
                let message = format!("the value at time {} s is NaN or infinite", self.time[i]);
                return Err(invalid(Some(label), Some(i), Some(column[i]), &message));
            }
        }
        Ok(())
    }

    /// The name (the file's first line, e.g. `Coordinates`).
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sets the name (line breaks are replaced by spaces).
    pub fn set_name(&mut self, name: &str) {
        self.name = name.replace(['\n', '\r'], " ");
    }

    /// The `key=value` header lines as read, in file order (keys and values trimmed). Empty for
    /// a storage built with [`Storage::new`]. The writer regenerates `version`, `nRows`,
    /// `nColumns` and `inDegrees` from the data and copies the other pairs.
    #[must_use]
    pub fn header(&self) -> &[(String, String)] {
        &self.header
    }

    /// The value of header key `key` (exact, case-sensitive match), if present.
    #[must_use]
    pub fn header_value(&self, key: &str) -> Option<&str> {
        self.header.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The header's free-text lines (those without `=`, blank lines dropped), in file order.
    #[must_use]
    pub fn description(&self) -> &[String] {
        &self.description
    }

    /// Whether the rotational columns are in degrees (`inDegrees=yes`; `false` when the header
    /// has no `inDegrees`, as in OpenSim).
    #[must_use]
    pub fn in_degrees(&self) -> bool {
        self.in_degrees
    }

    /// Sets the `inDegrees` flag without touching the values (for files whose header is wrong,
    /// such as `subject01_walk1_RRA_Kinematics_q.sto`, which holds degrees but says `no`).
    pub fn set_in_degrees(&mut self, in_degrees: bool) {
        self.in_degrees = in_degrees;
        self.sync_in_degrees_header();
    }

    /// The column labels, without `time`.
    #[must_use]
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The time stamps \[s\], strictly increasing, length [`Storage::nrows`].
    #[must_use]
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// The data, column-major: `columns()[j][i]` is column `labels()[j]` at `time()[i]`.
    #[must_use]
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.columns
    }

    /// Index of the column labelled `label` (into [`Storage::labels`] and
    /// [`Storage::columns`]).
    #[must_use]
    pub fn column_index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// The column labelled `label`, one value per time.
    #[must_use]
    pub fn column(&self, label: &str) -> Option<&[f64]> {
        self.column_index(label).map(|j| self.columns[j].as_slice())
    }

    /// The column labelled `label`, mutable (its length is fixed). Keep the values finite:
    /// [`write_storage`] refuses NaN and infinite values.
    pub fn column_mut(&mut self, label: &str) -> Option<&mut [f64]> {
        self.column_index(label).map(|j| self.columns[j].as_mut_slice())
    }

    /// Number of rows (time stamps).
    #[must_use]
    pub fn nrows(&self) -> usize {
        self.time.len()
    }

    /// Number of data columns, not counting `time`.
    #[must_use]
    pub fn ncolumns(&self) -> usize {
        self.labels.len()
    }

    /// A copy in SI units: if [`Storage::in_degrees`], the columns for which
    /// `is_rotational(label)` is true are converted from degrees to radians and the flag is
    /// cleared; otherwise an unchanged copy.
    #[must_use]
    pub fn to_si(&self, is_rotational: &dyn Fn(&str) -> bool) -> Storage {
        let mut s = self.clone();
        s.to_si_mut(is_rotational);
        s
    }

    /// In-place [`Storage::to_si`]: degrees → radians (x · π/180) on the rotational columns if
    /// the storage is in degrees; then `in_degrees() == false`.
    pub fn to_si_mut(&mut self, is_rotational: &dyn Fn(&str) -> bool) {
        if !self.in_degrees {
            return;
        }
        for (label, column) in self.labels.iter().zip(&mut self.columns) {
            if is_rotational(label) {
                for v in column.iter_mut() {
                    *v = v.to_radians();
                }
            }
        }
        self.in_degrees = false;
        self.sync_in_degrees_header();
    }

    fn sync_in_degrees_header(&mut self) {
        let value = if self.in_degrees { "yes" } else { "no" };
        for (k, v) in &mut self.header {
            if k == "inDegrees" {
                value.clone_into(v);
            }
        }
    }
}

/// Reads a `.mot` / `.sto` file (a regular file of at most [`crate::MAX_INPUT_BYTES`]).
///
/// # Errors
/// [`ImportError::Io`] if the file cannot be read, [`ImportError::NotAFile`] /
/// [`ImportError::TooLarge`] as [`crate::read_text`], otherwise as [`parse_storage`].
pub fn read_storage(path: &Path) -> Result<Storage, ImportError> {
    let text = crate::read_text(path, crate::MAX_INPUT_BYTES)?;
    parse_storage(&text, path)
}

/// Where a file's rows lie in time, whichever of them were kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StorageExtent {
    /// Time of the file's first row \[s\].
    pub start: f64,
    /// Time of its last row \[s\].
    pub end: f64,
    /// Number of data rows in the file.
    pub rows: usize,
}

/// Reads a `.mot` / `.sto` file keeping only the rows whose time, counted from the file's
/// first row, lies in `span` (`[from, to]` \[s\]; `None`: every row), and the file's extent.
///
/// Every row is still checked for its time (a number, strictly increasing) and its number of
/// values; the values of rows outside the span are not parsed (nor used), so a long file costs
/// little more than reading it when only a window of it is wanted. The header's `nRows` is
/// checked against the whole file.
///
/// # Errors
/// As [`read_storage`]; a span that keeps no row is [`ImportError::Motion`].
pub fn read_storage_span(path: &Path, span: Option<(f64, f64)>) -> Result<(Storage, StorageExtent), ImportError> {
    let (file, _) = crate::open_checked(path, crate::MAX_INPUT_BYTES)?;
    // Streamed: the header and the labels first, then a row at a time (a long file never sits
    // in memory whole).
    // Never more than the input limit (and one byte to tell), even from a file that grows.
    let bounded = std::io::Read::take(file, crate::MAX_INPUT_BYTES + 1);
    let mut reader = StreamLines::new(std::io::BufReader::with_capacity(1 << 18, bounded), path);
    let mut head = String::new();
    let mut ended = false;
    while let Some((_, line)) = reader.next_line()? {
        head.push_str(line);
        head.push('\n');
        if ended && !line.trim().is_empty() {
            break;
        }
        ended |= line.trim().eq_ignore_ascii_case("endheader");
    }
    let err = motion_error(path);
    let (header, in_degrees, labels) = parse_head(&mut numbered_lines(&head), &err)?;
    let mut failure = None;
    let rows = std::iter::from_fn(|| match reader.next_line() {
        Ok(Some((n, line))) => Some((n, line.to_owned())),
        Ok(None) => None,
        Err(e) => {
            failure = Some(e);
            None
        }
    });
    let rows = Rows::parse(rows, &labels, span, &err);
    if let Some(e) = failure {
        return Err(e);
    }
    let rows = rows?;
    finish_storage(header, in_degrees, &labels, rows, span, &err)
}

/// Lines of a reader as text, numbered from 1, without their line ends; a line that is not
/// UTF-8 or a read that fails is [`ImportError::Io`], a file above the input limit
/// [`ImportError::TooLarge`].
struct StreamLines<'p, R> {
    reader: R,
    path: &'p Path,
    buf: Vec<u8>,
    read: u64,
    /// The number of the last line returned.
    line: usize,
}

impl<'p, R: std::io::BufRead> StreamLines<'p, R> {
    fn new(reader: R, path: &'p Path) -> Self {
        Self { reader, path, buf: Vec::new(), read: 0, line: 0 }
    }

    fn next_line(&mut self) -> Result<Option<(usize, &str)>, ImportError> {
        let io = |source: std::io::Error| ImportError::Io { path: self.path.to_owned(), source };
        self.buf.clear();
        let n = self.reader.read_until(b'\n', &mut self.buf).map_err(io)?;
        if n == 0 {
            return Ok(None);
        }
        self.read += n as u64;
        if self.read > crate::MAX_INPUT_BYTES {
            return Err(ImportError::TooLarge {
                path: self.path.to_owned(),
                size: self.read,
                limit: crate::MAX_INPUT_BYTES,
            });
        }
        self.line += 1;
        let mut end = self.buf.len();
        if self.buf.last() == Some(&b'\n') {
            end -= 1;
        }
        while end > 0 && self.buf[end - 1] == b'\r' {
            end -= 1;
        }
        let line = std::str::from_utf8(&self.buf[..end])
            .map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
        Ok(Some((self.line, line)))
    }
}

/// Header keys the writer generates from the data.
const GENERATED_KEYS: [&str; 4] = ["version", "nRows", "nColumns", "inDegrees"];

/// How a message becomes an [`ImportError`] at a line (and column) of the file.
type CellError<'e> = dyn Fn(usize, Option<&str>, String) -> ImportError + 'e;

/// Parses the text of a `.mot` / `.sto` file; `path` is used in messages.
///
/// # Errors
/// [`ImportError::Motion`] naming the line (and the column where it applies) for: no
/// `endheader` line, no label line, a first column other than `time`, an empty or duplicated
/// label, more than [`MAX_STORAGE_COLUMNS`] columns, a row with the wrong number of values,
/// a value that is not a number or is NaN/inf,
/// times that do not strictly increase, no data rows, an `nRows` / `nColumns` that disagrees
/// with the data, an `inDegrees` other than yes/no, or a `DataType` other than `double`.
pub fn parse_storage(text: &str, path: &Path) -> Result<Storage, ImportError> {
    parse_storage_span(text, path, None).map(|(storage, _)| storage)
}

/// [`parse_storage`] keeping only the rows of `span` (see [`read_storage_span`]).
///
/// # Errors
/// As [`parse_storage`]; a span that keeps no row.
pub fn parse_storage_span(
    text: &str,
    path: &Path,
    span: Option<(f64, f64)>,
) -> Result<(Storage, StorageExtent), ImportError> {
    let err = motion_error(path);
    let mut lines = numbered_lines(text);
    let (header, in_degrees, labels) = parse_head(&mut lines, &err)?;
    let rows = Rows::parse(lines, &labels, span, &err)?;
    finish_storage(header, in_degrees, &labels, rows, span, &err)
}

/// How a message at a line (and column) of `path` becomes an [`ImportError::Motion`].
fn motion_error(path: &Path) -> impl Fn(usize, Option<&str>, String) -> ImportError + '_ {
    move |line, column, message| ImportError::Motion {
        path: path.to_owned(),
        line,
        column: column.map(str::to_owned),
        message,
    }
}

/// The lines of `text` numbered from 1, without their line ends.
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines().enumerate().map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
}

/// The header (checked: angle unit, data type) and the column labels.
fn parse_head<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    err: &CellError<'_>,
) -> Result<(Header, bool, Labels<'a>), ImportError> {
    let header = Header::parse(lines, err)?;
    let in_degrees = header.in_degrees(err)?;
    header.check_data_type(err)?;
    let labels = Labels::parse(lines, header.last_line, err)?;
    Ok((header, in_degrees, labels))
}

/// The checks after the rows (sizes against the header, a span that kept a row) and the
/// storage with its extent.
fn finish_storage(
    header: Header,
    in_degrees: bool,
    labels: &Labels<'_>,
    rows: Rows,
    span: Option<(f64, f64)>,
    err: &CellError<'_>,
) -> Result<(Storage, StorageExtent), ImportError> {
    header.check_sizes(&rows, labels.all.len(), err)?;
    if rows.time.is_empty() {
        let (from, to) = span.unwrap_or((0.0, 0.0));
        return Err(err(
            rows.last_line,
            None,
            format!(
                "no row between {from} s and {to} s from the start (the file spans {} s)",
                rows.extent.end - rows.extent.start
            ),
        ));
    }
    let labels = labels.all[1..].iter().map(|l| (*l).to_owned()).collect();
    let header_pairs = header.pairs.into_iter().map(|(k, v, _)| (k, v)).collect();
    Ok((
        Storage {
            name: header.name,
            header: header_pairs,
            description: header.description,
            in_degrees,
            labels,
            time: rows.time,
            columns: rows.columns,
        },
        rows.extent,
    ))
}

/// The header: the name line, then key=value pairs and free text up to `endheader`.
struct Header {
    name: String,
    /// `(key, value, line)`.
    pairs: Vec<(String, String, usize)>,
    description: Vec<String>,
    /// The line of `endheader`.
    last_line: usize,
}

impl Header {
    /// Reads the lines up to and including `endheader`.
    fn parse<'a>(lines: &mut impl Iterator<Item = (usize, &'a str)>, err: &CellError<'_>) -> Result<Self, ImportError> {
        let mut name = String::new();
        let mut pairs: Vec<(String, String, usize)> = Vec::new();
        let mut description = Vec::new();
        let mut found_end = false;
        let mut last_line = 0;
        for (n, raw) in lines.by_ref() {
            last_line = n;
            let line = raw.trim();
            if line.eq_ignore_ascii_case("endheader") {
                found_end = true;
                break;
            }
            if let Some((k, v)) = line.split_once('=') {
                pairs.push((k.trim().to_owned(), v.trim().to_owned(), n));
            } else if n == 1 {
                line.clone_into(&mut name);
            } else if !line.is_empty() {
                description.push(line.to_owned());
            }
        }
        if !found_end {
            return Err(err(
                last_line.max(1),
                None,
                "no `endheader` line: the header of an OpenSim .mot/.sto file ends with a line `endheader`".to_owned(),
            ));
        }
        Ok(Self { name, pairs, description, last_line })
    }

    /// The value of `key` and its line.
    fn value_of(&self, key: &str) -> Option<(&str, usize)> {
        self.pairs.iter().find(|(k, _, _)| k == key).map(|(_, v, n)| (v.as_str(), *n))
    }

    /// `inDegrees` (yes/no, default no).
    fn in_degrees(&self, err: &CellError<'_>) -> Result<bool, ImportError> {
        match self.value_of("inDegrees") {
            None => Ok(false),
            Some((v, n)) => match v.to_ascii_lowercase().as_str() {
                "yes" | "true" => Ok(true),
                "no" | "false" => Ok(false),
                _ => Err(err(n, None, format!("inDegrees=`{v}`: expected yes or no"))),
            },
        }
    }

    /// `DataType`, if given, is `double`.
    fn check_data_type(&self, err: &CellError<'_>) -> Result<(), ImportError> {
        if let Some((v, n)) = self.value_of("DataType")
            && !v.eq_ignore_ascii_case("double")
        {
            return Err(err(
                n,
                None,
                format!("DataType=`{v}`: only tables of plain numbers (DataType=double) are supported"),
            ));
        }
        Ok(())
    }

    /// The header's sizes, when given, agree with the data (`width` columns with time).
    fn check_sizes(&self, rows: &Rows, width: usize, err: &CellError<'_>) -> Result<(), ImportError> {
        for (key, actual, what) in
            [("nRows", rows.extent.rows, "data rows"), ("nColumns", width, "columns (including time)")]
        {
            if let Some((v, n)) = self.value_of(key) {
                match v.parse::<usize>() {
                    Ok(stated) if stated == actual => {}
                    Ok(stated) => {
                        return Err(err(
                            n,
                            None,
                            format!(
                                "{key}={stated}, but the file has {actual} {what} (line {} is the last)",
                                rows.last_line
                            ),
                        ));
                    }
                    Err(_) => return Err(err(n, None, format!("{key}=`{v}` is not a whole number"))),
                }
            }
        }
        Ok(())
    }
}

/// The column labels: the first non-blank line after `endheader`.
struct Labels<'a> {
    /// Its line.
    line: usize,
    /// Every label, `time` first.
    all: Vec<&'a str>,
}

impl<'a> Labels<'a> {
    /// Reads the label line (tab-separated if it has tabs, else whitespace-separated) and checks
    /// that `time` comes first and no label repeats.
    fn parse(
        lines: &mut impl Iterator<Item = (usize, &'a str)>,
        last_line: usize,
        err: &CellError<'_>,
    ) -> Result<Self, ImportError> {
        let Some((label_line, label_text)) = lines.by_ref().find(|(_, l)| !l.trim().is_empty()) else {
            return Err(err(last_line, None, "no column labels after `endheader`".to_owned()));
        };
        let all: Vec<&str> = if label_text.contains('\t') {
            label_text.split('\t').map(str::trim).filter(|l| !l.is_empty()).collect()
        } else {
            label_text.split_whitespace().collect()
        };
        match all.first() {
            Some(first) if first.eq_ignore_ascii_case("time") => {}
            first => {
                return Err(err(
                    label_line,
                    first.copied(),
                    "the first column must be `time` (is the label line missing?)".to_owned(),
                ));
            }
        }
        if all.len() - 1 > MAX_STORAGE_COLUMNS {
            return Err(err(
                label_line,
                None,
                format!("{} column labels, more than the limit of {MAX_STORAGE_COLUMNS}", all.len() - 1),
            ));
        }
        let labels = &all[1..];
        let mut seen = std::collections::HashSet::with_capacity(labels.len());
        for label in labels {
            if !seen.insert(*label) || label.eq_ignore_ascii_case("time") {
                return Err(err(label_line, Some(label), "duplicate column label".to_owned()));
            }
        }
        Ok(Self { line: label_line, all })
    }
}

/// The data rows, by columns.
struct Rows {
    /// Strictly increasing times \[s\] (of the rows kept).
    time: Vec<f64>,
    /// One column per label after `time` (of the rows kept).
    columns: Vec<Vec<f64>>,
    /// The line of the last row.
    last_line: usize,
    /// Every row's extent.
    extent: StorageExtent,
}

impl Rows {
    /// Reads the non-blank lines after the labels: one finite value per label, times strictly
    /// increasing, at least one row. Only rows whose time from the first row's is within `span`
    /// are kept; the others are checked for their time and their number of values only.
    fn parse<L: AsRef<str>>(
        lines: impl Iterator<Item = (usize, L)>,
        labels: &Labels<'_>,
        span: Option<(f64, f64)>,
        err: &CellError<'_>,
    ) -> Result<Self, ImportError> {
        let (all_labels, label_line) = (&labels.all, labels.line);
        let width = all_labels.len();
        let mut time = Vec::new();
        let mut columns: Vec<Vec<f64>> = vec![Vec::new(); width - 1];
        let mut last_data_line = label_line;
        let (mut first, mut prev, mut count_rows) = (None::<f64>, None::<f64>, 0_usize);
        let number = |n: usize, j: usize, cell: &str| -> Result<f64, ImportError> {
            let label = all_labels[j];
            let v: f64 = cell.parse().map_err(|_| err(n, Some(label), format!("`{cell}` is not a number")))?;
            if v.is_finite() { Ok(v) } else { Err(err(n, Some(label), format!("`{cell}` is NaN or infinite"))) }
        };
        for (n, line) in lines {
            let line = line.as_ref();
            if line.trim().is_empty() {
                continue;
            }
            last_data_line = n;
            let line = line.trim_start();
            let (first_cell, rest) = line.split_at(line.find(char::is_whitespace).unwrap_or(line.len()));
            let t = number(n, 0, first_cell)?;
            if let Some(p) = prev
                && t <= p
            {
                return Err(err(
                    n,
                    Some(all_labels[0]),
                    format!("time {t} s does not increase after {p} s (times must be strictly increasing)"),
                ));
            }
            prev = Some(t);
            count_rows += 1;
            let t0 = *first.get_or_insert(t);
            let keep = span.is_none_or(|(from, to)| (from..=to).contains(&(t - t0)));
            let mut count = 1;
            if keep {
                time.push(t);
                for (j, cell) in rest.split_whitespace().enumerate() {
                    count += 1;
                    if j + 1 < width {
                        columns[j].push(number(n, j + 1, cell)?);
                    }
                }
            } else {
                count += count_cells(rest);
            }
            if count != width {
                return Err(err(
                    n,
                    None,
                    format!("{count} values, but the label line (line {label_line}) has {width} columns"),
                ));
            }
        }
        let (Some(start), Some(end)) = (first, prev) else {
            return Err(err(label_line, None, "no data rows after the column labels".to_owned()));
        };
        Ok(Self { time, columns, last_line: last_data_line, extent: StorageExtent { start, end, rows: count_rows } })
    }
}

/// The number of cells of a row's text, separated by ASCII whitespace (or other control
/// bytes, which no number contains): the check of a row that is not parsed. A cell starts at a
/// byte above ' ' that follows one at or below it; counted branch-free in chunks with byte
/// partial sums, which vectorize (about 65 ns for a 24-column row, 7× a plain count).
fn count_cells(text: &str) -> usize {
    let b = text.as_bytes();
    let Some(&first) = b.first() else { return 0 };
    let mut n = usize::from(first > b' ');
    let (prev, next) = (&b[..b.len() - 1], &b[1..]);
    for (p, c) in prev.chunks(128).zip(next.chunks(128)) {
        let mut s: u8 = 0;
        for (x, y) in p.iter().zip(c) {
            s = s.wrapping_add(u8::from(*x <= b' ') & u8::from(*y > b' '));
        }
        n += usize::from(s);
    }
    n
}

/// Formats a number so that it reads back as the same `f64` (shortest round-trip form), in
/// positional notation for ordinary magnitudes and exponent notation for tiny or huge ones.
fn push_number(out: &mut String, v: f64) {
    let a = v.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        let _ = write!(out, "{v}");
    } else {
        let _ = write!(out, "{v:e}");
    }
}

/// The text of an OpenSim-readable `.sto`/`.mot` file: the name line, `version=1`, `nRows`,
/// `nColumns` (including time), `inDegrees=yes|no`, the storage's other header pairs and
/// description lines, `endheader`, the tab-separated labels, and one tab-separated row per
/// time with every number at full (round-trip) precision. The content is not checked (a NaN
/// is written as `NaN`, which no reader accepts): [`write_storage`] checks it.
#[must_use]
pub fn storage_to_string(storage: &Storage) -> String {
    let mut s = String::with_capacity(64 + storage.nrows() * (storage.ncolumns() + 1) * 20);
    let _ = writeln!(s, "{}", storage.name);
    let _ = writeln!(s, "version=1");
    let _ = writeln!(s, "nRows={}", storage.nrows());
    let _ = writeln!(s, "nColumns={}", storage.ncolumns() + 1);
    let _ = writeln!(s, "inDegrees={}", if storage.in_degrees { "yes" } else { "no" });
    for (k, v) in &storage.header {
        if !GENERATED_KEYS.contains(&k.as_str()) {
            let _ = writeln!(s, "{k}={v}");
        }
    }
    for line in &storage.description {
        let _ = writeln!(s, "{line}");
    }
    s.push_str("endheader\ntime");
    for label in &storage.labels {
        s.push('\t');
        s.push_str(label);
    }
    s.push('\n');
    for (i, &t) in storage.time.iter().enumerate() {
        push_number(&mut s, t);
        for column in &storage.columns {
            s.push('\t');
            push_number(&mut s, column[i]);
        }
        s.push('\n');
    }
    s
}

/// Writes `storage` to `path` in the format of [`storage_to_string`], atomically
/// ([`crate::write_atomic`]: an existing file is replaced only by the complete new one).
///
/// # Errors
/// [`ImportError::InvalidData`] naming the file, column, row and value if the storage breaks
/// its content invariants (a NaN or infinite value or time, times that do not strictly
/// increase, a bad or repeated label; nothing is written then); [`ImportError::Io`] if the
/// file cannot be written.
pub fn write_storage(storage: &Storage, path: &Path) -> Result<(), ImportError> {
    storage.check(Some(path))?;
    crate::write_atomic(path, storage_to_string(storage).as_bytes())
}

/// Where a parse error points, for tests: `(line, column)`.
#[cfg(test)]
fn location(e: &ImportError) -> (usize, Option<String>) {
    match e {
        ImportError::Motion { line, column, .. } => (*line, column.clone()),
        other => panic!("expected ImportError::Motion, got {other}"),
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;

    fn p() -> PathBuf {
        PathBuf::from("test.mot")
    }

    const GOOD: &str = "Coordinates\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\n\nUnits are S.I. units\n\
                        endheader\ntime\tknee_angle_r\tpelvis_tx\t\n0.5\t10\t0.1\t\n0.6\t20\t0.2\n 0.7 30 0.3\n";

    #[test]
    fn parses_header_labels_and_columns() {
        let s = parse_storage(GOOD, &p()).unwrap();
        assert_eq!(s.name(), "Coordinates");
        assert!(s.in_degrees());
        assert_eq!(s.header_value("nRows"), Some("3"));
        assert_eq!(s.description(), ["Units are S.I. units"]);
        assert_eq!(s.labels(), ["knee_angle_r", "pelvis_tx"]);
        assert_eq!(s.time(), [0.5, 0.6, 0.7]);
        assert_eq!(s.column("pelvis_tx").unwrap(), [0.1, 0.2, 0.3]);
        assert_eq!(s.nrows(), 3);
        assert_eq!(s.ncolumns(), 2);
        assert!(s.column("time").is_none());
    }

    #[test]
    fn a_span_keeps_its_rows_and_checks_the_others() {
        // Times from the first row (0.5 s): 0.1 s is the second row only.
        let (s, extent) = parse_storage_span(GOOD, &p(), Some((0.05, 0.15))).unwrap();
        assert_eq!(s.time(), [0.6]);
        assert_eq!(s.column("knee_angle_r").unwrap(), [20.0]);
        assert_eq!(extent, StorageExtent { start: 0.5, end: 0.7, rows: 3 });
        let (all, extent_all) = parse_storage_span(GOOD, &p(), None).unwrap();
        assert_eq!(all, parse_storage(GOOD, &p()).unwrap());
        assert_eq!(extent_all, extent);
        // Outside the span a row is checked for its time and its number of values, not parsed.
        let short = GOOD.replace(" 0.7 30 0.3", "0.7 30");
        let e = parse_storage_span(&short, &p(), Some((0.0, 0.05))).unwrap_err();
        assert_eq!(location(&e).0, 12, "{e}");
        let back = GOOD.replace(" 0.7 30 0.3", "0.55 30 0.3");
        let e = parse_storage_span(&back, &p(), Some((0.0, 0.05))).unwrap_err();
        assert!(e.to_string().contains("does not increase"), "{e}");
        let bad_time = GOOD.replace(" 0.7 30 0.3", "x 30 0.3");
        assert!(parse_storage_span(&bad_time, &p(), Some((0.0, 0.05))).is_err());
        let bad_cell = GOOD.replace(" 0.7 30 0.3", "0.7 thirty 0.3");
        assert_eq!(parse_storage_span(&bad_cell, &p(), Some((0.0, 0.05))).unwrap().0.time(), [0.5]);
        assert!(parse_storage_span(&bad_cell, &p(), None).is_err());
        // nRows counts the whole file; a span with no row is an error naming the span.
        assert!(parse_storage_span(&GOOD.replace("nRows=3", "nRows=1"), &p(), Some((0.0, 0.05))).is_err());
        let e = parse_storage_span(GOOD, &p(), Some((5.0, 6.0))).unwrap_err();
        assert!(e.to_string().contains("no row between 5 s and 6 s"), "{e}");
    }

    #[test]
    fn a_streamed_read_equals_a_parse_of_the_text() {
        let dir = std::env::temp_dir().join(format!("sinew-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.mot");
        let crlf = GOOD.replace('\n', "\r\n");
        let short = GOOD.replace(" 0.7 30 0.3", "0.7 30");
        for (text, span) in
            [(GOOD, None), (GOOD, Some((0.05, 0.15))), (crlf.as_str(), Some((0.0, 0.15))), (short.as_str(), None)]
        {
            std::fs::write(&path, text).unwrap();
            let streamed = read_storage_span(&path, span);
            let parsed = parse_storage_span(text, &path, span);
            match (streamed, parsed) {
                (Ok(a), Ok(b)) => assert_eq!(a, b),
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("streamed {a:?}, parsed {b:?}"),
            }
        }
        std::fs::write(&path, b"Coordinates\nendheader\ntime\tq\n0\t1\n0.1\t\xff\n").unwrap();
        assert!(matches!(read_storage_span(&path, None), Err(ImportError::Io { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn cells_are_counted_as_split_whitespace_counts_them() {
        for row in ["", " ", "1", "1 2", "\t1\t\t2 ", "1e-3  -2.5\t+7 \r", "a b c d"] {
            assert_eq!(count_cells(row), row.split_whitespace().count(), "{row:?}");
        }
    }

    #[test]
    fn converts_rotational_columns_to_si() {
        let s = parse_storage(GOOD, &p()).unwrap().to_si(&|l: &str| l.contains("angle"));
        assert!(!s.in_degrees());
        assert_eq!(s.header_value("inDegrees"), Some("no"));
        assert_eq!(s.column("knee_angle_r").unwrap()[1], 20f64.to_radians());
        assert_eq!(s.column("pelvis_tx").unwrap()[1], 0.2);
        // Already SI: unchanged.
        assert_eq!(s.to_si(&|_: &str| true), s);
    }

    #[test]
    fn round_trips_exactly() {
        let vals = [0.1, -1.0 / 3.0, 1e-71, 6.02e23, 0.0, -0.0, 123_456.789, std::f64::consts::PI];
        let time: Vec<f64> = (0..vals.len()).map(|i| f64::from(u32::try_from(i).unwrap()) * 0.1 + 1e-9).collect();
        let columns = vec![vals.to_vec(), vals.iter().map(|v| v * 7.0).collect()];
        let mut s = Storage::new("Inverse Dynamics", vec!["a_moment".into(), "b force".into()], time, columns, false);
        let text = storage_to_string(&s);
        assert!(text.starts_with("Inverse Dynamics\nversion=1\nnRows=8\nnColumns=3\ninDegrees=no\nendheader\n"));
        let back = parse_storage(&text, &p()).unwrap();
        assert_eq!(back.time(), s.time());
        assert_eq!(back.columns(), s.columns());
        assert_eq!(back.labels(), s.labels());
        assert_eq!(back.name(), s.name());
        // Through a file, and with a parsed header carried over.
        let dir = std::env::temp_dir().join(format!("sinew_storage_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("rt.sto");
        s.set_in_degrees(true);
        write_storage(&s, &file).unwrap();
        let back = read_storage(&file).unwrap();
        assert!(back.in_degrees());
        write_storage(&back, &file).unwrap();
        assert_eq!(read_storage(&file).unwrap(), back);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn bad(text: &str) -> (usize, Option<String>, String) {
        let e = parse_storage(text, &p()).unwrap_err();
        let (line, column) = location(&e);
        let msg = e.to_string();
        assert!(msg.contains("test.mot"), "{msg}");
        (line, column, msg)
    }

    #[test]
    fn reports_bad_input_with_line_and_column() {
        let h = "x\ninDegrees=no\nendheader\ntime\ta\tb\n";
        assert_eq!(bad("x\nversion=1\ntime\ta\n0 1\n").0, 4);
        let (line, col, msg) = bad(&format!("{h}0 1 2\n0.1 1\n"));
        assert_eq!((line, col), (6, None));
        assert!(msg.contains("2 values"), "{msg}");
        assert_eq!(bad(&format!("{h}0 1 x2\n")).0, 5);
        assert_eq!(bad(&format!("{h}0 1 x2\n")).1.as_deref(), Some("b"));
        assert_eq!(bad(&format!("{h}0 nan 2\n")).1.as_deref(), Some("a"));
        assert_eq!(bad(&format!("{h}0 1 inf\n")).1.as_deref(), Some("b"));
        let (line, col, msg) = bad(&format!("{h}0 1 2\n0 1 2\n"));
        assert_eq!((line, col.as_deref()), (6, Some("time")));
        assert!(msg.contains("strictly increasing"), "{msg}");
        assert_eq!(bad(&format!("{h}0.2 1 2\n0.1 1 2\n")).0, 6);
        assert_eq!(bad(h).0, 4);
        assert!(bad(h).2.contains("no data rows"));
        assert_eq!(bad("x\nendheader\nknee\tb\n0 1\n").1.as_deref(), Some("knee"));
        assert_eq!(bad("x\nendheader\n").0, 2);
        assert_eq!(bad("x\nendheader\ntime\ta\ta\n0 1 2\n").1.as_deref(), Some("a"));
        assert_eq!(bad("x\nnRows=2\nendheader\ntime\ta\n0 1\n").0, 2);
        assert_eq!(bad("x\nnColumns=3\nendheader\ntime\ta\n0 1\n").0, 2);
        assert_eq!(bad("x\ninDegrees=maybe\nendheader\ntime\ta\n0 1\n").0, 2);
        assert_eq!(bad("x\nDataType=Vec3\nendheader\ntime\ta\n0 1\n").0, 2);
    }

    #[test]
    fn try_new_rejects_unsorted_time() {
        let e = Storage::try_new("x", vec!["a".into()], vec![1.0, 0.0], vec![vec![0.0, 0.0]], false).unwrap_err();
        assert!(
            matches!(&e, ImportError::InvalidData { path: None, column: Some(c), row: Some(1), value: Some(v), .. }
                if c == "time" && *v == 0.0),
            "{e:?}"
        );
        assert!(e.to_string().contains("strictly increase"), "{e}");
    }
}
