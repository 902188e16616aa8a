//! A run folder's logs as the viewer plots them: every column of every log the run's learner
//! writes (`herd_runlog`'s schema: `train.csv` and `val.csv` of a value run, `updates.csv`
//! and `val.csv` of a PPO run), as written, so a column added to the schema appears on the
//! page without a change here.
//!
//! A run still training has logs that grow while they are read: a last line without its end
//! of line is one being written, and is left out.

use std::path::Path;

use serde::Serialize;

use crate::ViewError;

/// One column of a log.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Column {
    /// Numbers; `None` where the log has an empty field (no validation time, say).
    Numbers {
        name: String,
        values: Vec<Option<f64>>,
    },
    /// Words (`train.csv`'s `outcome`): each row's index into `levels`.
    Words {
        name: String,
        levels: Vec<String>,
        codes: Vec<u32>,
    },
}

/// One log file: its name and its columns, all of the same length.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogTable {
    pub file: String,
    pub rows: usize,
    pub columns: Vec<Column>,
}

/// The logs of one run folder.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunCurves {
    /// The run's label on the page (its folder's name, unless two runs share it).
    pub label: String,
    pub path: String,
    /// `"value"` or `"ppo"`: which learner's logs these are.
    pub algorithm: &'static str,
    pub logs: Vec<LogTable>,
}

impl RunCurves {
    /// The logs of the run folder `dir` that exist now (a run just started may have none).
    pub fn read(dir: &Path, label: String) -> Result<RunCurves, ViewError> {
        let algorithm = if dir.join(herd_runlog::ppo::UPDATES.file).exists() {
            "ppo"
        } else {
            "value"
        };
        let files: &[herd_runlog::Log] = match algorithm {
            "ppo" => &[herd_runlog::ppo::UPDATES, herd_runlog::ppo::VAL],
            _ => &[herd_runlog::value::TRAIN, herd_runlog::value::VAL],
        };
        let mut logs = Vec::new();
        for log in files {
            let path = dir.join(log.file);
            if path.exists() {
                logs.push(read_log(&path)?);
            }
        }
        Ok(RunCurves {
            label,
            path: dir.display().to_string(),
            algorithm,
            logs,
        })
    }
}

/// Reads one CSV log: its header names the columns; a column whose every field is a number
/// or empty is numbers, any other words.
pub fn read_log(path: &Path) -> Result<LogTable, ViewError> {
    let bytes = std::fs::read(path).map_err(|err| ViewError::Io {
        path: path.to_path_buf(),
        err,
    })?;
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(end) => &bytes[..=end],
        None => &[][..],
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(complete);
    let bad = |message: String| ViewError::Path {
        path: path.to_path_buf(),
        message,
    };
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| bad(format!("not a CSV log: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut fields: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for (k, row) in reader.records().enumerate() {
        let row = row.map_err(|e| bad(format!("line {}: {e}", k + 2)))?;
        for (col, value) in fields.iter_mut().zip(row.iter()) {
            col.push(value.to_string());
        }
    }
    let rows = fields.first().map_or(0, Vec::len);
    let columns = header
        .into_iter()
        .zip(fields)
        .map(|(name, values)| column(name, values))
        .collect();
    Ok(LogTable {
        file: path
            .file_name()
            .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
        rows,
        columns,
    })
}

fn column(name: String, values: Vec<String>) -> Column {
    let numbers: Option<Vec<Option<f64>>> = values
        .iter()
        .map(|v| match v.as_str() {
            "" => Some(None),
            v => v.parse::<f64>().ok().filter(|x| x.is_finite()).map(Some),
        })
        .collect();
    if let Some(values) = numbers {
        return Column::Numbers { name, values };
    }
    let mut levels: Vec<String> = Vec::new();
    let codes = values
        .into_iter()
        .map(|v| match levels.iter().position(|l| *l == v) {
            Some(k) => k as u32,
            None => {
                levels.push(v);
                (levels.len() - 1) as u32
            }
        })
        .collect();
    Column::Words {
        name,
        levels,
        codes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_partly_written_last_line_is_left_out() {
        let dir = std::env::temp_dir().join(format!("herd-view-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("train.csv");
        std::fs::write(
            &path,
            "episode,outcome,loss\n0,Success,0.5\n1,Timeout,\n2,Coll",
        )
        .unwrap();
        let log = read_log(&path).unwrap();
        assert_eq!(log.rows, 2);
        assert_eq!(
            log.columns[0],
            Column::Numbers {
                name: "episode".into(),
                values: vec![Some(0.0), Some(1.0)]
            }
        );
        assert_eq!(
            log.columns[1],
            Column::Words {
                name: "outcome".into(),
                levels: vec!["Success".into(), "Timeout".into()],
                codes: vec![0, 1]
            }
        );
        assert_eq!(
            log.columns[2],
            Column::Numbers {
                name: "loss".into(),
                values: vec![Some(0.5), None]
            }
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
