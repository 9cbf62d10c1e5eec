//! Dataset files: the CSV that `tire dataset` writes and `tire train` reads, and its summary.

use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use tire_dsp::FeatureVector;
use tire_nn::calibration::REFERENCED;

use super::DatasetRow;
use crate::CliError;

/// CSV header of a dataset file, in column order.
///
/// Rows from a recording (`condition` = `recorded`) have no truth: `nominal_kmh` and the
/// `true_*` columns are `NaN`, and `entry_s`/`exit_s` are sensor time (docs/field-data.md).
pub const CSV_HEADER: &str = "run,run_seed,condition,nominal_kmh,surface,entry_s,exit_s,V_mps,eps_peak_ue,W_m,A_pp_mps2,sigma_mps2,mu,true_speed_mps,true_contact_length_m,true_entry_s,true_exit_s,wheel,group";

/// Columns [`read_csv`] does not require: files written before they existed read with an
/// empty `wheel` and the group `run{run}`.
const OPTIONAL_COLUMNS: [&str; 2] = ["wheel", "group"];

/// Optional columns after [`CSV_HEADER`]: the row's calibration reference (empty cells when
/// the row has none). A file without them reads as absolute rows.
pub const CSV_REFERENCE_COLUMNS: [&str; REFERENCED] = [
    "ref_eps_peak_ue",
    "ref_W_m",
    "ref_A_pp_mps2",
    "ref_sigma_mps2",
];

/// Writes rows as CSV with [`CSV_HEADER`]. Floats use the shortest text that reads back to
/// the same bits.
pub fn write_csv(path: &Path, rows: &[DatasetRow]) -> Result<(), CliError> {
    let io = |source| CliError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let mut text = String::with_capacity(rows.len() * 160);
    text.push_str(CSV_HEADER);
    for c in CSV_REFERENCE_COLUMNS {
        text.push(',');
        text.push_str(c);
    }
    text.push('\n');
    for r in rows {
        let f = r.features;
        let _ = writeln!(
            text,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.run,
            r.run_seed,
            r.condition,
            r.nominal_kmh,
            r.surface,
            r.entry_s,
            r.exit_s,
            f.speed_mps,
            f.strain_peak_ue,
            f.contact_length_m,
            f.accel_pp_mps2,
            f.sigma_mps2,
            r.mu,
            r.true_speed_mps,
            r.true_contact_length_m,
            r.true_entry_s,
            r.true_exit_s,
            r.wheel,
            r.group,
            r.reference.map_or_else(
                || ",,,".to_owned(),
                |x| format!("{},{},{},{}", x[0], x[1], x[2], x[3])
            )
        );
    }
    let mut file = std::fs::File::create(path).map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)
}

/// Reads a dataset CSV written by [`write_csv`]. Columns are found by header name; an error
/// names the file, line and column.
pub fn read_csv(path: &Path) -> Result<Vec<DatasetRow>, CliError> {
    let file = std::fs::File::open(path).map_err(|source| CliError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut lines = std::io::BufReader::new(file).lines();
    let bad = |line: usize, message: String| csv_error(path, line, message);
    let header = match lines.next() {
        Some(Ok(h)) => h,
        Some(Err(source)) => {
            return Err(CliError::Io {
                path: path.to_path_buf(),
                source,
            });
        }
        None => return Err(bad(1, "empty file, expected a header".into())),
    };
    let names: Vec<&str> = header.trim().split(',').collect();
    let col = |name: &str| {
        names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| bad(1, format!("missing column `{name}`")))
    };
    let idx: Vec<usize> = CSV_HEADER
        .split(',')
        .filter(|n| !OPTIONAL_COLUMNS.contains(n))
        .map(col)
        .collect::<Result<_, _>>()?;
    let optional = OPTIONAL_COLUMNS.map(|n| names.iter().position(|h| *h == n));
    let reference_columns: Vec<Option<usize>> = CSV_REFERENCE_COLUMNS
        .iter()
        .map(|c| names.iter().position(|n| n == c))
        .collect();
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let lineno = k + 2;
        let line = line.map_err(|source| CliError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.trim().split(',').collect();
        let get = |c: usize| -> Result<&str, CliError> {
            cells.get(idx[c]).copied().ok_or_else(|| {
                bad(
                    lineno,
                    format!(
                        "missing value for `{}`",
                        CSV_HEADER.split(',').nth(c).unwrap_or("?")
                    ),
                )
            })
        };
        fn num<T: std::str::FromStr>(
            s: &str,
            name: &str,
            lineno: usize,
            bad: &dyn Fn(usize, String) -> CliError,
        ) -> Result<T, CliError> {
            s.trim()
                .parse()
                .map_err(|_| bad(lineno, format!("column `{name}`: {s:?} is not a number")))
        }
        let name = |c: usize| CSV_HEADER.split(',').nth(c).unwrap_or("?");
        let f32c = |c: usize| -> Result<f32, CliError> { num(get(c)?, name(c), lineno, &bad) };
        let f64c = |c: usize| -> Result<f64, CliError> { num(get(c)?, name(c), lineno, &bad) };
        let run = num(get(0)?, name(0), lineno, &bad)?;
        let text = |k: usize| {
            optional[k]
                .and_then(|c| cells.get(c))
                .map(|s| s.trim().to_owned())
        };
        let cell = |k: usize| {
            reference_columns[k]
                .and_then(|i| cells.get(i))
                .map(|c| c.trim())
        };
        let mut reference = [0.0f32; REFERENCED];
        let mut present = 0;
        for (k, slot) in reference.iter_mut().enumerate() {
            if let Some(text) = cell(k).filter(|c| !c.is_empty()) {
                *slot = num(text, CSV_REFERENCE_COLUMNS[k], lineno, &bad)?;
                present += 1;
            }
        }
        if present != 0 && present != REFERENCED {
            return Err(bad(
                lineno,
                "the ref_* columns must be all filled or all empty".into(),
            ));
        }
        rows.push(DatasetRow {
            run,
            run_seed: num(get(1)?, name(1), lineno, &bad)?,
            condition: get(2)?.to_owned(),
            nominal_kmh: f64c(3)?,
            surface: get(4)?.to_owned(),
            entry_s: f64c(5)?,
            exit_s: f64c(6)?,
            features: FeatureVector::from_array([
                f32c(7)?,
                f32c(8)?,
                f32c(9)?,
                f32c(10)?,
                f32c(11)?,
            ]),
            mu: f32c(12)?,
            true_speed_mps: f32c(13)?,
            true_contact_length_m: f32c(14)?,
            true_entry_s: f64c(15)?,
            true_exit_s: f64c(16)?,
            wheel: text(0).unwrap_or_default(),
            group: text(1)
                .filter(|g| !g.is_empty())
                .unwrap_or_else(|| format!("run{run}")),
            reference: (present == REFERENCED).then_some(reference),
        });
    }
    Ok(rows)
}

/// Summary of a dataset: counts per surface and condition (simulated rows) or per surface
/// and wheel (recorded rows), and the number of runs or recordings behind them.
pub fn describe(rows: &[DatasetRow]) -> String {
    use std::collections::{BTreeMap, BTreeSet};
    let mut counts = BTreeMap::<(String, String, String), usize>::new();
    let recorded = |r: &DatasetRow| r.condition == crate::field::RECORDED_CONDITION;
    for r in rows {
        let key = if recorded(r) {
            (r.surface.clone(), r.condition.clone(), r.wheel.clone())
        } else {
            (
                r.surface.clone(),
                r.condition.clone(),
                format!("{:>2} km/h", r.nominal_kmh),
            )
        };
        *counts.entry(key).or_default() += 1;
    }
    let runs = rows
        .iter()
        .filter(|r| !recorded(r))
        .map(|r| r.run_seed)
        .collect::<BTreeSet<_>>()
        .len();
    let recordings = rows
        .iter()
        .filter(|r| recorded(r))
        .map(|r| r.group.as_str())
        .collect::<BTreeSet<_>>()
        .len();
    let mut s = match (runs, recordings) {
        (_, 0) => format!("{} vectors from {} simulated runs\n", rows.len(), runs),
        (0, _) => format!("{} vectors from {} recordings\n", rows.len(), recordings),
        _ => format!(
            "{} vectors from {} simulated runs and {} recordings\n",
            rows.len(),
            runs,
            recordings
        ),
    };
    for ((surface, cond, v), n) in counts {
        let _ = writeln!(s, "  {surface:<10} {cond:<8} {v}: {n}");
    }
    s
}

/// The default dataset path, relative to the repository root.
pub fn default_path() -> PathBuf {
    PathBuf::from("data/dataset.csv")
}

/// Reads feature vectors from any CSV whose header has the columns `V_mps`, `eps_peak_ue`,
/// `W_m`, `A_pp_mps2` and `sigma_mps2` (a dataset file qualifies); other columns are ignored.
pub fn read_feature_csv(path: &Path) -> Result<Vec<FeatureVector>, CliError> {
    let text = read_text(path)?;
    let bad = |line: usize, message: String| csv_error(path, line, message);
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| bad(1, "empty file, expected a header".into()))?
        .trim()
        .split(',')
        .collect();
    const COLUMNS: [&str; 5] = ["V_mps", "eps_peak_ue", "W_m", "A_pp_mps2", "sigma_mps2"];
    let mut idx = [0usize; 5];
    for (i, name) in COLUMNS.iter().enumerate() {
        idx[i] = header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(1, format!("missing column `{name}`")))?;
    }
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.trim().split(',').collect();
        let mut a = [0.0f32; 5];
        for i in 0..5 {
            let cell = cells
                .get(idx[i])
                .ok_or_else(|| bad(k + 2, format!("missing value for `{}`", COLUMNS[i])))?;
            a[i] = cell.trim().parse().map_err(|_| {
                bad(
                    k + 2,
                    format!("column `{}`: {cell:?} is not a number", COLUMNS[i]),
                )
            })?;
        }
        out.push(FeatureVector::from_array(a));
    }
    Ok(out)
}

/// The whole text of the file at `path`; the error names the file.
pub(crate) fn read_text(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|source| CliError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The error for `line` (1-based) of the CSV file at `path`.
pub(crate) fn csv_error(path: &Path, line: usize, message: String) -> CliError {
    CliError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    }
}
