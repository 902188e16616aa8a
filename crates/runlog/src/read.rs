//! Reading a log back: the header must be the schema's, and every row its row type; an
//! error names the file, the line and the column.

use std::path::Path;

use crate::{Row, RunlogError};

/// Reads the log at `path` as rows of `R`, checking its header against `R::LOG`. An empty
/// file, or one with only the header, gives no rows.
pub fn read<R: Row>(path: &Path) -> Result<Vec<R>, RunlogError> {
    let header = R::LOG.columns;
    let bytes = std::fs::read(path).map_err(|err| RunlogError::Io {
        path: path.to_path_buf(),
        err,
    })?;
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(Vec::new());
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let found = reader
        .headers()
        .map_err(|e| csv_error(path, header, e, None))?
        .clone();
    if found.iter().ne(header.iter().copied()) {
        return Err(RunlogError::Csv {
            path: path.to_path_buf(),
            line: found.position().map(|p| p.line()).unwrap_or(1),
            message: format!(
                "header is `{}`, expected `{}`",
                found.iter().collect::<Vec<_>>().join(","),
                R::LOG.header
            ),
        });
    }
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| csv_error(path, header, e, None))?;
        let row = record
            .deserialize(Some(&found))
            .map_err(|e| csv_error(path, header, e, Some(&record)))?;
        rows.push(row);
    }
    Ok(rows)
}

/// `record`: the raw row, to find the column of an error serde reports without one (an
/// unknown outcome).
fn csv_error(
    path: &Path,
    header: &[&str],
    err: csv::Error,
    record: Option<&csv::StringRecord>,
) -> RunlogError {
    let line = err
        .position()
        .or_else(|| record.and_then(|r| r.position()))
        .map(|p| p.line())
        .unwrap_or(0);
    let message = match err.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!(
            "{len} fields, expected {expected_len} ({})",
            header.join(",")
        ),
        csv::ErrorKind::Deserialize { err: de, .. } => match de.field() {
            Some(i) => {
                let name = header.get(i as usize).copied().unwrap_or("?");
                format!("column {} `{name}`: {}", i + 1, de.kind())
            }
            None => unnamed_column(header, record, de),
        },
        csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_string(),
        csv::ErrorKind::Io(e) => e.to_string(),
        _ => err.to_string(),
    };
    RunlogError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// The message of a field error serde gives without its column: an unknown outcome is
/// placed in the `outcome` column.
fn unnamed_column(
    header: &[&str],
    record: Option<&csv::StringRecord>,
    de: &csv::DeserializeError,
) -> String {
    let outcome = header.iter().position(|h| *h == "outcome");
    match (outcome, record) {
        (Some(i), Some(r))
            if r.get(i)
                .is_some_and(|v| !["ReachGoal", "Collision", "Timeout"].contains(&v)) =>
        {
            format!("column {} `outcome`: {}", i + 1, de.kind())
        }
        _ => de.kind().to_string(),
    }
}
