//! Reader for Franka Panda logs (CSV, plain or gzip) and their resampling onto a
//! uniform 1 ms grid.
//!
//! Layout: one header line, then one row per logger sample. Columns are found by
//! name after trimming blanks (the logger writes most names with a leading
//! blank): `duration` (logger time stamp, integer ms), `q[i]` (rad), `dq[i]`
//! (rad/s) and `tau_ext_hat_filtered[i]` (N·m) for i = 0..n−1. Other columns
//! (`success rate`, `q_d`, `dq_d`, `tau_J`, …) are ignored. The number of joints n
//! is the number of consecutive `q[i]` columns from `q[0]`.

use super::EstimationError;
use super::spline::SplineKnots;
use flate2::read::MultiGzDecoder;
use nalgebra::DMatrix;
use std::io::Read;
use std::path::Path;

/// Sample spacing of a Franka log and of the resampled grid, s.
pub const FRANKA_DT: f64 = 1e-3;

/// How rows are placed on the 1 ms grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Resampling {
    /// Every channel is interpolated with a not-a-knot cubic spline through the
    /// recorded samples, onto every millisecond from the first kept time stamp to
    /// the last (what the authors did; fills the lost packets).
    #[default]
    Cubic,
    /// Rows are taken as consecutive 1 ms samples, ignoring lost packets (a naive
    /// reader; after each gap the signal is shifted early). For comparison only.
    None,
}

/// Options of [`read_log`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogOptions {
    /// Drop the first data row (default true): the first reading of a Franka log
    /// is sometimes faulty, and the authors dropped it.
    pub drop_first_row: bool,
    /// Placement on the 1 ms grid (default cubic resampling).
    pub resampling: Resampling,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            drop_first_row: true,
            resampling: Resampling::Cubic,
        }
    }
}

/// A Franka log on a uniform grid of [`FRANKA_DT`]: sample k is at
/// t = k·dt after the first kept row.
#[derive(Debug, Clone, PartialEq)]
pub struct FrankaLog {
    /// Sample spacing, s (always [`FRANKA_DT`]).
    pub dt: f64,
    /// Measured joint positions q, rad (samples × n).
    pub q: DMatrix<f64>,
    /// Measured joint velocities q̇, rad/s (samples × n).
    pub dq: DMatrix<f64>,
    /// Filtered external-torque estimate τ̂_ext, N·m (samples × n).
    pub tau_ext: DMatrix<f64>,
    /// Logger time stamp of sample 0, ms.
    pub start_ms: i64,
    /// Data rows read (after dropping the first, if enabled).
    pub rows: usize,
    /// Samples missing from the 1 ms grid between the first and last kept rows
    /// (lost packets; filled by interpolation with [`Resampling::Cubic`]).
    pub missing_samples: usize,
}

impl FrankaLog {
    /// Number of samples on the grid.
    pub fn len(&self) -> usize {
        self.q.nrows()
    }
    /// True if there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.q.ncols()
    }
    /// Duration covered, s ((samples − 1)·dt).
    pub fn duration(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.dt
    }
}

/// Minimum number of data rows (a not-a-knot cubic needs four knots).
const MIN_ROWS: usize = 4;

/// Largest gap between consecutive time stamps, ms. Franka's logger drops a
/// few samples at a time; a longer gap means a cut or concatenated log, and
/// resampling it would allocate one row per missing millisecond.
pub const MAX_GAP_MS: i64 = 1000;

/// Read a Franka log from a file, gzip-compressed or plain (detected from the
/// gzip magic bytes, not from the file name).
pub fn read_log(
    path: impl AsRef<Path>,
    options: &LogOptions,
) -> Result<FrankaLog, EstimationError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| EstimationError::Io {
        path: name.clone(),
        source,
    })?;
    parse_log_bytes(&bytes, &name, options)
}

/// Parse a log from its file content (gzip or plain CSV); `name` labels errors.
pub fn parse_log_bytes(
    bytes: &[u8],
    name: &str,
    options: &LogOptions,
) -> Result<FrankaLog, EstimationError> {
    if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut text = Vec::with_capacity(bytes.len() * 4);
        if let Err(e) = MultiGzDecoder::new(bytes).read_to_end(&mut text) {
            // read_to_end keeps what was decoded: the last complete line is the
            // last newline in it.
            let line = text.iter().filter(|&&b| b == b'\n').count();
            return Err(EstimationError::Truncated {
                path: name.to_string(),
                line,
                reason: e.to_string(),
            });
        }
        parse_log_text(&text, name, options)
    } else {
        parse_log_text(bytes, name, options)
    }
}

/// The raw columns of a log as recorded (before resampling).
struct RawLog {
    /// Time stamps relative to the first kept row, ms.
    time_ms: Vec<f64>,
    start_ms: i64,
    /// Channels (q[0..n], dq[0..n], tau[0..n]) as columns, one value per row.
    channels: DMatrix<f64>,
}

/// Parse decompressed CSV text.
pub fn parse_log_text(
    text: &[u8],
    name: &str,
    options: &LogOptions,
) -> Result<FrankaLog, EstimationError> {
    let raw = parse_raw(text, name, options.drop_first_row)?;
    let n = raw.channels.ncols() / 3;
    let rows = raw.time_ms.len();
    let last = *raw.time_ms.last().unwrap_or(&0.0) as usize;
    let missing = last + 1 - rows;
    let channels = match options.resampling {
        Resampling::None => raw.channels,
        Resampling::Cubic if missing == 0 => raw.channels,
        Resampling::Cubic => resample_cubic(&raw.time_ms, &raw.channels, last + 1),
    };
    Ok(FrankaLog {
        dt: FRANKA_DT,
        q: channels.columns(0, n).into_owned(),
        dq: channels.columns(n, n).into_owned(),
        tau_ext: channels.columns(2 * n, n).into_owned(),
        start_ms: raw.start_ms,
        rows,
        missing_samples: missing,
    })
}

/// Interpolate every column of `channels` (values at `time_ms`) onto 0..samples ms.
fn resample_cubic(time_ms: &[f64], channels: &DMatrix<f64>, samples: usize) -> DMatrix<f64> {
    let knots = SplineKnots::new(time_ms);
    let mut out = DMatrix::zeros(samples, channels.ncols());
    let (mut slope, mut s) = (vec![0.0; time_ms.len() - 1], vec![0.0; time_ms.len()]);
    for c in 0..channels.ncols() {
        let mut col = out.column_mut(c);
        knots.fill_unit_grid(
            channels.column(c).as_slice(),
            col.as_mut_slice(),
            &mut slope,
            &mut s,
        );
    }
    out
}

/// Trimmed header names and the positions of the needed columns.
struct Columns {
    names: Vec<String>,
    duration: usize,
    /// Positions of q[0..n], dq[0..n], tau[0..n], in that order.
    channels: Vec<usize>,
}

fn find_columns(header: &csv::StringRecord, name: &str) -> Result<Columns, EstimationError> {
    let names: Vec<String> = header.iter().map(str::to_string).collect();
    for (i, a) in names.iter().enumerate() {
        if !a.is_empty() && names[..i].contains(a) {
            return Err(EstimationError::DuplicateColumn {
                path: name.to_string(),
                column: a.clone(),
            });
        }
    }
    let find = |col: &str| {
        names
            .iter()
            .position(|s| s == col)
            .ok_or_else(|| EstimationError::MissingColumn {
                path: name.to_string(),
                column: col.to_string(),
                found: names.join(","),
            })
    };
    let duration = find("duration")?;
    let n = (0..)
        .take_while(|i| names.iter().any(|s| *s == format!("q[{i}]")))
        .count();
    if n == 0 {
        find("q[0]")?;
    }
    let mut channels = Vec::with_capacity(3 * n);
    for prefix in ["q", "dq", "tau_ext_hat_filtered"] {
        for i in 0..n {
            channels.push(find(&format!("{prefix}[{i}]"))?);
        }
    }
    Ok(Columns {
        names,
        duration,
        channels,
    })
}

/// Read the next non-blank record into `record`; false at the end of the text.
/// The reader already skips empty lines; a line of blanks is one blank cell.
fn next_record(
    reader: &mut csv::Reader<&[u8]>,
    record: &mut csv::ByteRecord,
    name: &str,
) -> Result<bool, EstimationError> {
    loop {
        match reader.read_byte_record(record) {
            Ok(false) => return Ok(false),
            Ok(true) if record.len() == 1 && record[0].trim_ascii().is_empty() => continue,
            Ok(true) => return Ok(true),
            // A reader over memory has no I/O to fail; keep its words if it does.
            Err(e) => {
                return Err(EstimationError::Io {
                    path: name.to_string(),
                    source: e.into(),
                });
            }
        }
    }
}

/// The header record as trimmed text.
fn header_names(
    record: &csv::ByteRecord,
    name: &str,
) -> Result<csv::StringRecord, EstimationError> {
    let line = record.position().map_or(1, |p| p.line() as usize);
    let mut header = csv::StringRecord::from_byte_record(record.clone()).map_err(|e| {
        let field = e.utf8_error().field();
        EstimationError::BadCell {
            path: name.to_string(),
            line,
            column: format!("#{}", field + 1),
            cell: shorten(&record[field]),
            expected: "a UTF-8 column name",
        }
    })?;
    // The logger writes most names with a leading blank.
    header.trim();
    Ok(header)
}

fn parse_raw(text: &[u8], name: &str, drop_first: bool) -> Result<RawLog, EstimationError> {
    // Rows of any length are returned so that a cut-off row is reported with its
    // line and cell count rather than as the reader's generic error. The header is
    // read as a record too, so that blank lines before it are skipped.
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text);
    // One byte record, reused for every row: no allocation per row or cell, and
    // only the cells used are checked as text (by the number parser).
    let mut record = csv::ByteRecord::new();
    if !next_record(&mut reader, &mut record, name)? {
        return Err(EstimationError::Empty {
            path: name.to_string(),
        });
    }
    let cols = find_columns(&header_names(&record, name)?, name)?;
    let width = cols.names.len();
    let nch = cols.channels.len();
    // Row-major staging: one pass over the text, transposed at the end.
    let mut values: Vec<f64> = Vec::with_capacity(nch * (text.len() / 200 + 1));
    let mut stamps: Vec<i64> = Vec::with_capacity(text.len() / 200 + 1);
    let mut row = vec![0.0; nch];
    let mut skipped_first = !drop_first;
    let mut prev: Option<i64> = None;
    while next_record(&mut reader, &mut record, name)? {
        let line = record.position().map_or(0, |p| p.line() as usize);
        if record.len() != width {
            return Err(EstimationError::WrongCellCount {
                path: name.to_string(),
                line,
                expected: width,
                got: record.len(),
            });
        }
        let bad = |pos: usize, cell: &[u8], expected| EstimationError::BadCell {
            path: name.to_string(),
            line,
            column: cols.names[pos].clone(),
            cell: shorten(cell),
            expected,
        };
        let cell = record[cols.duration].trim_ascii();
        let stamp: i64 =
            parse(cell).ok_or_else(|| bad(cols.duration, cell, "an integer time stamp in ms"))?;
        for (k, &pos) in cols.channels.iter().enumerate() {
            let cell = record[pos].trim_ascii();
            // str::parse is exactly rounded.
            let v: f64 = parse(cell).ok_or_else(|| bad(pos, cell, "a number"))?;
            if !v.is_finite() {
                return Err(bad(pos, cell, "a finite number"));
            }
            row[k] = v;
        }
        if !skipped_first {
            skipped_first = true;
            continue;
        }
        if let Some(p) = prev
            && stamp <= p
        {
            return Err(EstimationError::NonMonotonicTime {
                path: name.to_string(),
                line,
                previous: p,
                current: stamp,
            });
        }
        if let Some(p) = prev
            && stamp.checked_sub(p).is_none_or(|gap| gap > MAX_GAP_MS)
        {
            return Err(EstimationError::TimeGap {
                path: name.to_string(),
                line,
                previous: p,
                current: stamp,
                limit: MAX_GAP_MS,
            });
        }
        prev = Some(stamp);
        stamps.push(stamp);
        values.extend_from_slice(&row);
    }
    let rows = stamps.len();
    if rows < MIN_ROWS {
        return Err(EstimationError::TooFewRows {
            path: name.to_string(),
            rows,
            needed: MIN_ROWS,
        });
    }
    let start_ms = stamps[0];
    let time_ms = stamps.iter().map(|&s| (s - start_ms) as f64).collect();
    let channels = DMatrix::from_row_slice(rows, nch, &values);
    Ok(RawLog {
        time_ms,
        start_ms,
        channels,
    })
}

/// A cell as a number via `str::parse` (`None` if it is not text or not a number).
fn parse<T: std::str::FromStr>(cell: &[u8]) -> Option<T> {
    std::str::from_utf8(cell).ok()?.parse().ok()
}

/// A cell's text for an error message, cut to a readable length.
fn shorten(cell: &[u8]) -> String {
    let c = String::from_utf8_lossy(cell.trim_ascii());
    if c.chars().count() > 40 {
        format!("{}…", c.chars().take(40).collect::<String>())
    } else {
        c.to_string()
    }
}
