//! Recorded motion: reading OpenSim `.mot`/`.sto` files, `.trc` marker files and CSV files with
//! a time column; mapping file columns to model variables (sign, scale, offset, units); and the
//! signal processing of tracking problems: resampling by cubic spline onto a uniform grid, a
//! zero-lag 2nd-order Butterworth low-pass (forward-backward) and derivatives of the filtered
//! signal.
//!
//! Every error names the recording and the line of the file it is about ([`MotionError`]).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// A bad recording: which file, which line (1-based; the header row for a missing column; 0
/// for the file as a whole, which is then displayed without a line) and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {message}", file.display(), if *line > 0 { format!(":{line}") } else { String::new() })]
pub struct MotionError {
    /// The recording.
    pub file: PathBuf,
    /// 1-based line of the file.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// The kind of file a recording came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// OpenSim `.mot` / `.sto`.
    OpenSim,
    /// `.trc` marker trajectories (columns `<marker>_X`, `_Y`, `_Z`).
    Trc,
    /// Comma-separated values with a header row.
    Csv,
}

/// A recording as read: a time column and named columns (NaN where a cell is empty or `NaN`).
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The file.
    pub file: PathBuf,
    /// What kind of file it is.
    pub format: Format,
    /// `inDegrees=yes` in an OpenSim header.
    pub in_degrees: bool,
    /// The `Units` of a `.trc` file (e.g. `mm`).
    pub units: Option<String>,
    /// Line of the column-name row.
    pub header_line: usize,
    /// Name of the time column.
    pub time_name: String,
    /// Time of every row.
    pub time: Vec<f64>,
    /// The other columns, in file order.
    pub columns: Vec<(String, Vec<f64>)>,
    /// The line of every row.
    pub lines: Vec<usize>,
}

impl Recording {
    /// A column by name (the time column too).
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        if name == self.time_name {
            return Some(&self.time);
        }
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// An error at a line of this recording.
    pub fn error(&self, line: usize, message: impl Into<String>) -> MotionError {
        MotionError {
            file: self.file.clone(),
            line,
            message: message.into(),
        }
    }
}

/// Most samples of the uniform grid a recording is resampled onto.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Largest recording read (bytes).
pub const MAX_FILE_SIZE: u64 = crate::io::MAX_TABLE_SIZE;

/// Reads a recording. The format comes from the extension: `.mot`/`.sto` (OpenSim: a header up
/// to `endheader` with `nRows`, `nColumns` and `inDegrees`, then a row of column names and
/// whitespace-separated rows), `.trc` (marker trajectories) or anything else as CSV (a header
/// row, comma-separated). `time` names the time column (default: `time`, any case; in a `.trc`
/// file `Time`). Rows must have strictly increasing times; headers that give a row or column
/// count must be right.
pub fn read(path: &Path, time: Option<&str>) -> Result<Recording, MotionError> {
    let at = |line: usize, m: String| MotionError {
        file: path.to_path_buf(),
        line,
        message: m,
    };
    let bytes = crate::io::read_limited(path, MAX_FILE_SIZE, "file").map_err(|m| at(0, m))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
        at(line, "the file is not valid UTF-8 text".into())
    })?;
    read_str(&text, path, time)
}

/// Parses the text of a recording; `path` names the file in messages and its extension picks
/// the format, as in [`read`].
pub fn read_str(text: &str, path: &Path, time: Option<&str>) -> Result<Recording, MotionError> {
    // a UTF-8 byte order mark (spreadsheet exports) is not part of the first line
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let lines: Vec<&str> = text.lines().collect();
    let rec = match ext.as_str() {
        "mot" | "sto" => read_opensim(path, &lines, time)?,
        "trc" => read_trc(path, &lines, time)?,
        _ => read_csv(path, &lines, time)?,
    };
    if let Some(k) = rec.time.iter().position(|t| !t.is_finite()) {
        return Err(rec.error(
            rec.lines[k],
            format!("the time `{}` is not a finite number", rec.time[k]),
        ));
    }
    // strictly increasing time
    for k in 1..rec.time.len() {
        if rec.time[k].partial_cmp(&rec.time[k - 1]) != Some(std::cmp::Ordering::Greater) {
            return Err(rec.error(
                rec.lines[k],
                format!(
                    "time is not increasing: {} follows {} (line {})",
                    rec.time[k],
                    rec.time[k - 1],
                    rec.lines[k - 1]
                ),
            ));
        }
    }
    if rec.time.len() < 2 {
        return Err(rec.error(
            rec.header_line,
            format!(
                "the recording has {} rows; at least 2 are needed",
                rec.time.len()
            ),
        ));
    }
    Ok(rec)
}

fn parse_cell(s: &str) -> Option<f64> {
    let s = s.trim();
    if s.is_empty() {
        return Some(f64::NAN);
    }
    s.parse().ok()
}

/// Splits the data rows (1-based line numbers from `first`) into cells, checking their number.
fn parse_rows(
    path: &Path,
    lines: &[&str],
    first: usize,
    names: &[String],
    split: &dyn Fn(&str) -> Vec<String>,
    skip_leading: usize,
) -> Result<(Vec<Vec<f64>>, Vec<usize>), MotionError> {
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut rows = Vec::new();
    for (k, l) in lines.iter().enumerate().skip(first - 1) {
        let line = k + 1;
        if l.trim().is_empty() {
            continue;
        }
        let mut cells = split(l);
        // trailing empty cells (trailing tabs or commas) beyond the columns are ignored
        while cells.len() > names.len() + skip_leading
            && cells.last().is_some_and(|c| c.trim().is_empty())
        {
            cells.pop();
        }
        if cells.len() > names.len() + skip_leading {
            return Err(MotionError {
                file: path.to_path_buf(),
                line,
                message: format!(
                    "{} values but {} columns",
                    cells.len() - skip_leading,
                    names.len()
                ),
            });
        }
        // missing trailing cells (a .trc row whose last markers are missing) are gaps
        cells.resize(names.len() + skip_leading, String::new());
        for (j, c) in cells[skip_leading..].iter().enumerate() {
            let v = parse_cell(c).ok_or_else(|| MotionError {
                file: path.to_path_buf(),
                line,
                message: format!("'{}' in column '{}' is not a number", c.trim(), names[j]),
            })?;
            cols[j].push(v);
        }
        rows.push(line);
    }
    Ok((cols, rows))
}

fn split_ws(l: &str) -> Vec<String> {
    l.split_whitespace().map(str::to_string).collect()
}

fn split_tab_or_ws(l: &str) -> Vec<String> {
    if l.contains('\t') {
        l.split('\t').map(|s| s.trim().to_string()).collect()
    } else {
        split_ws(l)
    }
}

fn split_csv(l: &str) -> Vec<String> {
    l.split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect()
}

/// Takes the time column out of `names`/`cols`.
fn split_time(
    path: &Path,
    header_line: usize,
    names: Vec<String>,
    cols: Vec<Vec<f64>>,
    time: Option<&str>,
    default_first: bool,
) -> Result<(String, Vec<f64>, Vec<(String, Vec<f64>)>), MotionError> {
    let k = match time {
        Some(t) => names.iter().position(|n| n == t),
        None => names
            .iter()
            .position(|n| n.eq_ignore_ascii_case("time"))
            .or((default_first && !names.is_empty()).then_some(0)),
    };
    let Some(k) = k else {
        return Err(MotionError {
            file: path.to_path_buf(),
            line: header_line,
            message: format!(
                "no time column `{}` among the columns {}",
                time.unwrap_or("time"),
                list(&names)
            ),
        });
    };
    let mut named: Vec<(String, Vec<f64>)> = names.into_iter().zip(cols).collect();
    let (tname, t) = named.remove(k);
    Ok((tname, t, named))
}

fn list(names: &[String]) -> String {
    let shown: Vec<String> = names.iter().take(12).map(|n| format!("`{n}`")).collect();
    let more = names.len().saturating_sub(12);
    if more > 0 {
        format!("{} and {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

fn read_opensim(path: &Path, lines: &[&str], time: Option<&str>) -> Result<Recording, MotionError> {
    let at = |line: usize, m: String| MotionError {
        file: path.to_path_buf(),
        line,
        message: m,
    };
    let Some(end) = lines.iter().position(|l| l.trim() == "endheader") else {
        return Err(at(
            1,
            "no `endheader` line: not an OpenSim .mot/.sto file".into(),
        ));
    };
    let mut n_rows: Option<(usize, usize)> = None;
    let mut n_cols: Option<(usize, usize)> = None;
    let mut in_degrees = false;
    for (k, l) in lines[..end].iter().enumerate() {
        let Some((key, value)) = l.split_once('=') else {
            continue;
        };
        let (key, value) = (key.trim(), value.trim());
        let count = |v: &str| {
            v.parse::<usize>()
                .map_err(|_| at(k + 1, format!("`{key}={v}` is not a count")))
        };
        match key {
            "nRows" | "datarows" => n_rows = Some((count(value)?, k + 1)),
            "nColumns" | "datacolumns" => n_cols = Some((count(value)?, k + 1)),
            "inDegrees" => {
                in_degrees = match value {
                    "yes" => true,
                    "no" => false,
                    other => {
                        return Err(at(
                            k + 1,
                            format!("`inDegrees={other}`: expected `yes` or `no`"),
                        ))
                    }
                }
            }
            _ => {}
        }
    }
    let Some(h) = (end + 1..lines.len()).find(|&k| !lines[k].trim().is_empty()) else {
        return Err(at(
            end + 1,
            "no row of column names after `endheader`".into(),
        ));
    };
    let header_line = h + 1;
    let names = split_tab_or_ws(lines[h]);
    let (cols, rows) = parse_rows(path, lines, header_line + 1, &names, &split_ws, 0)?;
    if let Some((n, line)) = n_cols {
        if n != names.len() {
            return Err(at(
                line,
                format!(
                    "the header says nColumns={n} but the column-name row (line {header_line}) has {} columns",
                    names.len()
                ),
            ));
        }
    }
    if let Some((n, line)) = n_rows {
        if n != rows.len() {
            return Err(at(
                line,
                format!(
                    "the header says nRows={n} but the file has {} data rows",
                    rows.len()
                ),
            ));
        }
    }
    let (time_name, t, columns) = split_time(path, header_line, names, cols, time, true)?;
    Ok(Recording {
        file: path.to_path_buf(),
        format: Format::OpenSim,
        in_degrees,
        units: None,
        header_line,
        time_name,
        time: t,
        columns,
        lines: rows,
    })
}

fn read_trc(path: &Path, lines: &[&str], time: Option<&str>) -> Result<Recording, MotionError> {
    let at = |line: usize, m: String| MotionError {
        file: path.to_path_buf(),
        line,
        message: m,
    };
    if lines.len() < 5 || !lines[0].starts_with("PathFileType") {
        return Err(at(
            1,
            "not a .trc file: expected `PathFileType` on line 1 and 5 header lines".into(),
        ));
    }
    let keys = split_tab_or_ws(lines[1]);
    let values = split_tab_or_ws(lines[2]);
    let get = |k: &str| {
        keys.iter()
            .position(|x| x == k)
            .and_then(|i| values.get(i))
            .cloned()
    };
    let units = get("Units");
    let num_frames = match get("NumFrames") {
        Some(v) => Some(
            v.parse::<usize>()
                .map_err(|_| at(3, format!("NumFrames `{v}` is not a count")))?,
        ),
        None => None,
    };
    // line 4: Frame#, Time, then marker names every third column; line 5: X1 Y1 Z1 ...
    let head: Vec<String> = lines[3].split('\t').map(|s| s.trim().to_string()).collect();
    if head.len() < 2 {
        return Err(at(4, "expected `Frame#`, `Time` and marker names".into()));
    }
    let mut names = vec![head[1].clone()];
    for (k, m) in head.iter().enumerate().skip(2) {
        if m.is_empty() {
            continue;
        }
        if (k - 2) % 3 != 0 {
            return Err(at(
                4,
                format!("marker `{m}` is not in a column 3k+3 (X, Y, Z per marker)"),
            ));
        }
        for c in ["X", "Y", "Z"] {
            names.push(format!("{m}_{c}"));
        }
    }
    let first = (5..lines.len())
        .find(|&k| !lines[k].trim().is_empty())
        .map(|k| k + 1)
        .unwrap_or(lines.len() + 1);
    let (cols, rows) = parse_rows(
        path,
        lines,
        first,
        &names,
        &|l| l.split('\t').map(str::to_string).collect(),
        1,
    )?;
    if let Some(n) = num_frames {
        if n != rows.len() {
            return Err(at(
                3,
                format!(
                    "the header says NumFrames={n} but the file has {} data rows",
                    rows.len()
                ),
            ));
        }
    }
    let header_line = 4;
    let (time_name, t, columns) =
        split_time(path, header_line, names, cols, time.or(Some("Time")), true)?;
    Ok(Recording {
        file: path.to_path_buf(),
        format: Format::Trc,
        in_degrees: false,
        units,
        header_line,
        time_name,
        time: t,
        columns,
        lines: rows,
    })
}

fn read_csv(path: &Path, lines: &[&str], time: Option<&str>) -> Result<Recording, MotionError> {
    let Some(h) = lines.iter().position(|l| !l.trim().is_empty()) else {
        return Err(MotionError {
            file: path.to_path_buf(),
            line: 1,
            message: "the file is empty".into(),
        });
    };
    let header_line = h + 1;
    let names = split_csv(lines[h]);
    let (cols, rows) = parse_rows(path, lines, header_line + 1, &names, &split_csv, 0)?;
    let (time_name, t, columns) = split_time(path, header_line, names, cols, time, false)?;
    Ok(Recording {
        file: path.to_path_buf(),
        format: Format::Csv,
        in_degrees: false,
        units: None,
        header_line,
        time_name,
        time: t,
        columns,
        lines: rows,
    })
}

/// How one file column becomes a model variable: `value = sign · scale · unit(x) + offset`,
/// where `unit` converts the file's unit to the model's (degrees to radians, mm or cm to m).
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnMap {
    /// The model-side name (the signal).
    pub signal: String,
    /// The file column.
    pub column: String,
    /// +1 or −1.
    pub sign: f64,
    /// Multiplies the converted value.
    pub scale: f64,
    /// Added last, in model units.
    pub offset: f64,
    /// The file unit: `deg`, `rad`, `mm`, `cm`, `m` or none; `None` is the file's own (degrees
    /// when an OpenSim header says `inDegrees=yes`, a `.trc` file's `Units`, else as is).
    pub unit: Option<String>,
}

/// Factor from a unit to the model's (rad, m).
pub fn unit_factor(unit: &str) -> Option<f64> {
    Some(match unit {
        "deg" | "degree" | "degrees" => PI / 180.0,
        "rad" | "m" | "none" | "" | "-" => 1.0,
        "mm" => 1e-3,
        "cm" => 1e-2,
        _ => return None,
    })
}

/// Signal processing of a tracked recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Processing {
    /// Low-pass cut-off (Hz); `None`: no filtering.
    pub cutoff: Option<f64>,
    /// Rate of the uniform grid the recording is resampled onto (Hz); `None`: the recording's
    /// mean rate.
    pub rate: Option<f64>,
    /// The part of the recording to use, in recording time; `None`: all of it.
    pub window: Option<(f64, f64)>,
}

/// Processed signals on a uniform grid covering the window.
#[derive(Debug, Clone, PartialEq)]
pub struct Signals {
    /// Grid times (recording time) covering the window, with up to two samples beyond each
    /// end where the recording has them.
    pub time: Vec<f64>,
    /// The window (recording time).
    pub window: (f64, f64),
    /// Per signal: (name, filtered values, their time derivative).
    pub signals: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// Per signal: the mapped recording before resampling and filtering, inside the window:
    /// (times, values).
    pub measured: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Signals {
    /// The filtered values and derivative of a signal.
    pub fn signal(&self, name: &str) -> Option<(&[f64], &[f64])> {
        self.signals
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, v, d)| (v.as_slice(), d.as_slice()))
    }
}

/// Maps, resamples, filters and windows the columns of a recording. Errors name the file and
/// the line: a missing column (the header row), a gap (the first row with a NaN in a mapped
/// column), a window outside the recording (the first or last row).
pub fn process(
    rec: &Recording,
    maps: &[ColumnMap],
    p: &Processing,
) -> Result<Signals, MotionError> {
    let n = rec.time.len();
    let (t_first, t_last) = (rec.time[0], rec.time[n - 1]);
    let (w0, w1) = p.window.unwrap_or((t_first, t_last));
    if !(w0.is_finite() && w1.is_finite() && w0 < w1) {
        return Err(rec.error(
            rec.header_line,
            format!("the window [{w0}, {w1}] is empty or not finite"),
        ));
    }
    let tol = 1e-9 * (1.0 + t_last.abs().max(t_first.abs()));
    if w0 < t_first - tol {
        return Err(rec.error(
            rec.lines[0],
            format!("the recording starts at t = {t_first} s, after the window start {w0} s"),
        ));
    }
    if w1 > t_last + tol {
        return Err(rec.error(
            rec.lines[n - 1],
            format!(
                "the recording ends at t = {t_last} s (its last row), before the window end {w1} s"
            ),
        ));
    }
    // map
    let mut mapped: Vec<Vec<f64>> = Vec::new();
    for m in maps {
        let Some(col) = rec.column(&m.column) else {
            let names: Vec<String> = rec.columns.iter().map(|(n, _)| n.clone()).collect();
            let hint = crate::spec::nearest(&m.column, names.iter().map(String::as_str))
                .map(|s| format!("; did you mean `{s}`?"))
                .unwrap_or_default();
            return Err(rec.error(
                rec.header_line,
                format!(
                    "no column `{}` (mapped to `{}`){hint}; the columns are {}",
                    m.column,
                    m.signal,
                    list(&names)
                ),
            ));
        };
        if let Some(i) = col.iter().position(|v| !v.is_finite()) {
            let j = (i..n).find(|&j| col[j].is_finite()).unwrap_or(n);
            return Err(rec.error(
                rec.lines[i],
                format!(
                    "column `{}` has a gap: no finite value from t = {} s (line {}) to {} (fill or interpolate the gap, or choose a window without it)",
                    m.column,
                    rec.time[i],
                    rec.lines[i],
                    if j < n {
                        format!("t = {} s (line {})", rec.time[j], rec.lines[j])
                    } else {
                        "the end of the file".into()
                    }
                ),
            ));
        }
        let unit = match &m.unit {
            Some(u) => u.clone(),
            None => match (rec.format, rec.in_degrees, &rec.units) {
                (Format::OpenSim, true, _) => "deg".into(),
                (Format::Trc, _, Some(u)) => u.clone(),
                _ => "rad".into(),
            },
        };
        let Some(f) = unit_factor(&unit) else {
            return Err(rec.error(
                rec.header_line,
                format!(
                    "unknown unit `{unit}` of column `{}` (known: deg, rad, mm, cm, m)",
                    m.column
                ),
            ));
        };
        mapped.push(
            col.iter()
                .map(|&v| m.sign * m.scale * f * v + m.offset)
                .collect(),
        );
    }
    // resample onto a uniform grid over the whole recording
    let rate = match p.rate {
        Some(r) => r,
        None => (n - 1) as f64 / (t_last - t_first),
    };
    if !(rate.is_finite() && rate > 0.0) {
        return Err(rec.error(rec.header_line, format!("bad resampling rate {rate} Hz")));
    }
    let steps = ((t_last - t_first) * rate + 1e-6).floor();
    if steps > MAX_SAMPLES as f64 {
        return Err(rec.error(
            rec.header_line,
            format!(
                "resampling {} s at {rate} Hz gives {steps} samples; at most {MAX_SAMPLES} are \
                 allowed (lower `rate`)",
                t_last - t_first
            ),
        ));
    }
    let steps = steps as usize;
    let grid: Vec<f64> = (0..=steps).map(|k| t_first + k as f64 / rate).collect();
    if grid.len() < 4 {
        return Err(rec.error(
            rec.header_line,
            format!(
                "only {} samples at {rate} Hz; at least 4 are needed",
                grid.len()
            ),
        ));
    }
    if let Some(fc) = p.cutoff {
        if !(fc > 0.0 && fc < 0.5 * rate) {
            return Err(rec.error(
                rec.header_line,
                format!(
                    "the cut-off {fc} Hz must lie between 0 and half the sampling rate ({} Hz)",
                    0.5 * rate
                ),
            ));
        }
    }
    // the window, with two samples beyond each end where there are any
    let k0 = grid.partition_point(|&t| t < w0 - tol).saturating_sub(2);
    let k1 = (grid.partition_point(|&t| t <= w1 + tol) + 2).min(grid.len());
    let mut signals = Vec::new();
    let mut measured = Vec::new();
    for (m, y) in maps.iter().zip(&mapped) {
        let sp = CubicSpline::new(&rec.time, y);
        let resampled: Vec<f64> = grid.iter().map(|&t| sp.eval(t)).collect();
        let filtered = match p.cutoff {
            Some(fc) => filtfilt(&resampled, rate, fc),
            None => resampled,
        };
        let ds = CubicSpline::new(&grid, &filtered);
        let deriv: Vec<f64> = grid.iter().map(|&t| ds.derivative(t)).collect();
        signals.push((
            m.signal.clone(),
            filtered[k0..k1].to_vec(),
            deriv[k0..k1].to_vec(),
        ));
        let inside: Vec<usize> = (0..n)
            .filter(|&i| rec.time[i] >= w0 - tol && rec.time[i] <= w1 + tol)
            .collect();
        measured.push((
            inside.iter().map(|&i| rec.time[i]).collect(),
            inside.iter().map(|&i| y[i]).collect(),
        ));
    }
    Ok(Signals {
        time: grid[k0..k1].to_vec(),
        window: (w0, w1),
        signals,
        measured,
    })
}

/// Coefficients `(b, a)` of the 2nd-order Butterworth low-pass with cut-off `fc` at sampling
/// rate `fs` (bilinear transform with pre-warping, so the gain at `fc` is exactly 1/√2);
/// `a[0] = 1`.
pub fn butterworth2(fs: f64, fc: f64) -> ([f64; 3], [f64; 3]) {
    let k = (PI * fc / fs).tan();
    let s2 = std::f64::consts::SQRT_2;
    let norm = 1.0 / (1.0 + s2 * k + k * k);
    let b0 = k * k * norm;
    (
        [b0, 2.0 * b0, b0],
        [
            1.0,
            2.0 * (k * k - 1.0) * norm,
            (1.0 - s2 * k + k * k) * norm,
        ],
    )
}

/// The gain of the zero-lag (forward-backward) 2nd-order Butterworth at frequency `f`:
/// |H(e^{iω})|² = 1 / (1 + (tan(π f / fs) / tan(π fc / fs))⁴); 1/2 at the cut-off.
pub fn filtfilt_gain(fs: f64, fc: f64, f: f64) -> f64 {
    let r = (PI * f / fs).tan() / (PI * fc / fs).tan();
    1.0 / (1.0 + r.powi(4))
}

/// One pass of a biquad (direct form II transposed) starting in the steady state of `x[0]`.
fn biquad(b: &[f64; 3], a: &[f64; 3], x: &[f64]) -> Vec<f64> {
    let x0 = x[0];
    // steady state for a constant input x0 (the DC gain is 1)
    let mut z1 = (1.0 - b[0]) * x0;
    let mut z2 = (b[2] - a[2]) * x0;
    x.iter()
        .map(|&xi| {
            let y = b[0] * xi + z1;
            z1 = b[1] * xi - a[1] * y + z2;
            z2 = b[2] * xi - a[2] * y;
            y
        })
        .collect()
}

/// The zero-lag 2nd-order Butterworth low-pass: the filter run forward and backward (gain
/// [`filtfilt_gain`], no phase shift). The ends are padded by odd reflection (as in SciPy's
/// `filtfilt`) and each pass starts in the steady state of its first sample, so a constant or
/// a straight line passes unchanged.
pub fn filtfilt(x: &[f64], fs: f64, fc: f64) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return x.to_vec();
    }
    let (b, a) = butterworth2(fs, fc);
    // pad with six periods of the cut-off (at least SciPy's 3 · 3), bounded by the signal:
    // the start-up transients of the passes (e^(−2π fc t / √2)) decay within it
    let pad = ((6.0 * fs / fc).ceil() as usize).max(9).min(n - 1);
    let mut ext = Vec::with_capacity(n + 2 * pad);
    for k in (1..=pad).rev() {
        ext.push(2.0 * x[0] - x[k]);
    }
    ext.extend_from_slice(x);
    for k in 1..=pad {
        ext.push(2.0 * x[n - 1] - x[n - 1 - k]);
    }
    let fwd = biquad(&b, &a, &ext);
    let rev: Vec<f64> = fwd.into_iter().rev().collect();
    let back = biquad(&b, &a, &rev);
    back.into_iter().rev().skip(pad).take(n).collect()
}

/// A not-a-knot cubic spline (the one `interp1` uses; a parabola for 3 points, linear for 2),
/// with derivatives; linear extrapolation outside the knots.
#[derive(Debug, Clone)]
pub struct CubicSpline {
    inner: crate::expr::spline::Spline,
}

impl CubicSpline {
    /// Through `(xs, ys)`; `xs` strictly increasing, at least 2 points.
    pub fn new(xs: &[f64], ys: &[f64]) -> CubicSpline {
        CubicSpline {
            inner: crate::expr::spline::Spline::new(xs.to_vec(), ys.to_vec())
                .expect("a spline needs 2 or more strictly increasing knots"),
        }
    }

    /// Value at `x`.
    pub fn eval(&self, x: f64) -> f64 {
        self.inner.eval(x)
    }

    /// First derivative at `x` (the end slopes outside the knots), by a dual number.
    pub fn derivative(&self, x: f64) -> f64 {
        self.inner
            .eval(num_dual::Dual64::from_re(x).derivative())
            .eps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_cubics_and_their_slopes() {
        let xs: Vec<f64> = vec![0.0, 0.3, 0.5, 1.1, 1.2, 2.0];
        let f = |x: f64| 1.0 - 2.0 * x + 0.5 * x * x - 0.3 * x * x * x;
        let df = |x: f64| -2.0 + x - 0.9 * x * x;
        let ys: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
        let sp = CubicSpline::new(&xs, &ys);
        for x in [0.0, 0.1, 0.45, 0.77, 1.15, 1.9, 2.0] {
            assert!((sp.eval(x) - f(x)).abs() < 1e-12, "{x}");
            assert!((sp.derivative(x) - df(x)).abs() < 1e-11, "{x}");
        }
    }

    #[test]
    fn constants_and_lines_pass_the_filter_unchanged() {
        let x: Vec<f64> = (0..200).map(|k| 0.3 + 0.01 * k as f64).collect();
        let y = filtfilt(&x, 100.0, 10.0);
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
    }
}
