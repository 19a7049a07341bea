//! The run folder: every file a run writes, named in one place, and the plant's record that
//! the plant process hands to the supervisor.
//!
//! ```text
//! <run folder>/
//!   run.json              the run spec the services join (multi-process runs)
//!   plant-record.json     the plant's summary (without timing) and FDD decisions; the
//!                         supervisor completes it into summary.json
//!   summary.json          the summary (metrics, digest; timing for multi-process runs)
//!   failure.json          instead of the summary when a multi-process run failed: the error
//!                         and the incidents
//!   timeseries.csv        the time series
//!   deadline-misses.csv   frame,stage of every deadline miss (real-time runs)
//!   figure.svg            the run's figure (`octo sim`, `octo run`, `octo compare`, `octo plot`)
//!   logs/<binary>.jsonl   each process's structured log
//!   fired/<stage>-<n>     markers of the faults a stage injected (multi-process runs)
//! ```
//!
//! A run never writes into a folder that holds files already unless told to replace them
//! ([`RunFolder::prepare_new`]): two runs' files are never mixed.
//!
//! Writing never fails silently: every error names the file and keeps its source.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::flight::Flight;
use crate::messages::Stage;
use crate::metrics::{Detection, Summary};

/// Why a run-folder file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    /// Creating, writing or reading a file failed.
    #[error("cannot {action} {path}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A JSON file could not be produced or parsed.
    #[error("{path} is not valid JSON of its kind")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// The folder already holds files and replacing them was not asked for (`--force`).
    #[error(
        "{path} already exists and is not empty (it holds {held}); nothing is overwritten: give a new or empty folder, or --force to replace the run's files in it"
    )]
    Occupied { path: PathBuf, held: String },
    /// The path exists and is not a folder.
    #[error("{path} exists and is not a folder")]
    NotAFolder { path: PathBuf },
    /// Writing the time series failed.
    #[error("cannot write {path}")]
    Timeseries {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// What the plant process leaves in the run folder when the run is over.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantRecord {
    /// The summary, without the `timing` section.
    pub summary: Summary,
    /// The FDD's decisions.
    pub detections: Vec<Detection>,
    /// Wall time of the flight, s.
    pub wall_s: f64,
}

/// What a failed multi-process run leaves instead of a summary (`failure.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureReport {
    /// Why the run failed.
    pub error: String,
    /// The service failures up to then.
    pub incidents: Vec<crate::metrics::Incident>,
}

/// A run folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunFolder {
    dir: PathBuf,
}

impl RunFolder {
    /// The run spec the services join.
    pub const RUN_SPEC: &'static str = "run.json";
    /// The flight the plant flies (world, faults, seed): read by the plant only.
    pub const FLIGHT: &'static str = "flight.json";
    /// The plant's record.
    pub const PLANT_RECORD: &'static str = "plant-record.json";
    /// The summary.
    pub const SUMMARY: &'static str = "summary.json";
    /// What a failed multi-process run leaves instead of a summary.
    pub const FAILURE: &'static str = "failure.json";
    /// The time series.
    pub const TIMESERIES: &'static str = "timeseries.csv";
    /// The flight log: every frame of every stream, MCAP (`octo-flightlog`).
    pub const FLIGHT_LOG: &'static str = "flight.mcap";
    /// The deadline-miss ledger.
    pub const DEADLINE_MISSES: &'static str = "deadline-misses.csv";
    /// The run's figure.
    pub const FIGURE: &'static str = "figure.svg";
    /// The folder of the processes' logs.
    pub const LOGS: &'static str = "logs";
    /// The folder of the fired-fault markers.
    pub const FIRED: &'static str = "fired";
    /// Every file and folder a run writes: what [`RunFolder::prepare_new`] replaces.
    pub const RUN_FILES: [&'static str; 11] = [
        Self::RUN_SPEC,
        Self::FLIGHT,
        Self::PLANT_RECORD,
        Self::SUMMARY,
        Self::FAILURE,
        Self::TIMESERIES,
        Self::FLIGHT_LOG,
        Self::DEADLINE_MISSES,
        Self::FIGURE,
        Self::LOGS,
        Self::FIRED,
    ];

    /// The run folder at `dir` (nothing is touched).
    pub fn at(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// Creates the folder (and its parents) if needed.
    pub fn create(dir: impl Into<PathBuf>) -> Result<Self, RunFolderError> {
        let folder = Self::at(dir);
        std::fs::create_dir_all(&folder.dir).map_err(|source| RunFolderError::Io {
            action: "create the run folder",
            path: folder.dir.clone(),
            source,
        })?;
        Ok(folder)
    }

    /// Checks that `dir` can take a new run before anything is flown: absent or empty is
    /// fine; a folder that holds files is refused ([`RunFolderError::Occupied`], naming up to
    /// five of them) unless `replace`, which removes the files and folders of
    /// [`RunFolder::RUN_FILES`] from it and leaves anything else (a user's own notes) alone.
    /// Nothing is created.
    pub fn prepare_new(dir: impl Into<PathBuf>, replace: bool) -> Result<Self, RunFolderError> {
        let folder = Self::at(dir);
        let io = |action, source| RunFolderError::Io {
            action,
            path: folder.dir.clone(),
            source,
        };
        let mut names: Vec<String> = match std::fs::read_dir(&folder.dir) {
            Ok(entries) => entries
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(folder),
            Err(_) if folder.dir.exists() && !folder.dir.is_dir() => {
                return Err(RunFolderError::NotAFolder {
                    path: folder.dir.clone(),
                });
            }
            Err(e) => return Err(io("read the run folder", e)),
        };
        if names.is_empty() {
            return Ok(folder);
        }
        if !replace {
            names.sort();
            let more = names.len().saturating_sub(5);
            let mut held = names.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
            if more > 0 {
                held.push_str(&format!(" and {more} more"));
            }
            return Err(RunFolderError::Occupied {
                path: folder.dir.clone(),
                held,
            });
        }
        for name in Self::RUN_FILES {
            let path = folder.file(name);
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            match removed {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(RunFolderError::Io {
                        action: "remove the earlier run's",
                        path,
                        source: e,
                    });
                }
                _ => {}
            }
        }
        Ok(folder)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of one of its files (one of the constants above).
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// The log file of process `binary`.
    pub fn log_file(&self, binary: &str) -> PathBuf {
        self.dir.join(Self::LOGS).join(format!("{binary}.jsonl"))
    }

    fn write_bytes(&self, name: &str, bytes: &[u8]) -> Result<(), RunFolderError> {
        let path = self.file(name);
        std::fs::write(&path, bytes).map_err(|source| RunFolderError::Io {
            action: "write",
            path,
            source,
        })
    }

    fn write_json<T: Serialize>(&self, name: &str, value: &T) -> Result<(), RunFolderError> {
        let text = serde_json::to_string_pretty(value).map_err(|source| RunFolderError::Json {
            path: self.file(name),
            source,
        })?;
        self.write_bytes(name, (text + "\n").as_bytes())
    }

    fn read_json<T: for<'de> Deserialize<'de>>(&self, name: &str) -> Result<T, RunFolderError> {
        let path = self.file(name);
        let text = std::fs::read_to_string(&path).map_err(|source| RunFolderError::Io {
            action: "read",
            path: path.clone(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| RunFolderError::Json { path, source })
    }

    /// Writes `summary.json`.
    pub fn write_summary(&self, summary: &Summary) -> Result<(), RunFolderError> {
        self.write_json(Self::SUMMARY, summary)
    }

    /// Reads `summary.json`.
    pub fn read_summary(&self) -> Result<Summary, RunFolderError> {
        self.read_json(Self::SUMMARY)
    }

    /// Writes `failure.json`.
    pub fn write_failure(&self, report: &FailureReport) -> Result<(), RunFolderError> {
        self.write_json(Self::FAILURE, report)
    }

    /// Writes `flight.json`.
    pub fn write_flight(&self, flight: &Flight) -> Result<(), RunFolderError> {
        self.write_json(Self::FLIGHT, flight)
    }

    /// Reads `flight.json`.
    pub fn read_flight(&self) -> Result<Flight, RunFolderError> {
        self.read_json(Self::FLIGHT)
    }

    /// Writes `plant-record.json`.
    pub fn write_plant_record(&self, record: &PlantRecord) -> Result<(), RunFolderError> {
        self.write_json(Self::PLANT_RECORD, record)
    }

    /// Reads `plant-record.json`.
    pub fn read_plant_record(&self) -> Result<PlantRecord, RunFolderError> {
        self.read_json(Self::PLANT_RECORD)
    }

    /// Writes `timeseries.csv` through `write` (the time series' own CSV writer), buffered.
    pub fn write_timeseries<E>(
        &self,
        write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), E>,
    ) -> Result<(), RunFolderError>
    where
        E: std::error::Error + Send + Sync + 'static,
    {
        let path = self.file(Self::TIMESERIES);
        let file = std::fs::File::create(&path).map_err(|source| RunFolderError::Io {
            action: "create",
            path: path.clone(),
            source,
        })?;
        let mut out = std::io::BufWriter::new(file);
        write(&mut out).map_err(|e| RunFolderError::Timeseries {
            path: path.clone(),
            source: Box::new(e),
        })?;
        out.flush().map_err(|source| RunFolderError::Io {
            action: "write",
            path,
            source,
        })
    }

    /// Writes `deadline-misses.csv`: one `frame,stage` row per miss.
    pub fn write_deadline_misses(
        &self,
        misses: impl IntoIterator<Item = (u64, Stage)>,
    ) -> Result<(), RunFolderError> {
        let mut text = String::from("frame,stage\n");
        for (frame, stage) in misses {
            text.push_str(&format!("{frame},{}\n", stage.name()));
        }
        self.write_bytes(Self::DEADLINE_MISSES, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("octo-run-folder-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn files_written_are_read_back_and_a_missing_one_is_named() {
        let dir = scratch("round-trip");
        let folder = RunFolder::create(dir.join("nested")).unwrap();
        folder
            .write_deadline_misses([(12, Stage::Fdd), (13, Stage::Plant)])
            .unwrap();
        let text = std::fs::read_to_string(folder.file(RunFolder::DEADLINE_MISSES)).unwrap();
        assert_eq!(text, "frame,stage\n12,fdd\n13,plant\n");
        let err = folder.read_plant_record().unwrap_err();
        assert!(err.to_string().contains("plant-record.json"), "{err}");
        std::fs::write(folder.file(RunFolder::SUMMARY), "{}").unwrap();
        assert!(matches!(
            folder.read_summary(),
            Err(RunFolderError::Json { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_folder_that_cannot_be_written_is_an_error_not_an_empty_file() {
        let dir = scratch("unwritable");
        std::fs::write(&dir, "a file, not a folder").unwrap();
        assert!(RunFolder::create(&dir).is_err());
        let folder = RunFolder::at(dir.join("inside-a-file"));
        assert!(matches!(
            folder.write_deadline_misses([]),
            Err(RunFolderError::Io { .. })
        ));
        let _ = std::fs::remove_file(&dir);
    }

    /// Proves that an absent or empty folder is taken, a folder with files is refused naming
    /// them (and left as it was), and `replace` removes only the run's own files.
    #[test]
    fn a_folder_with_files_is_refused_unless_replaced_and_then_only_run_files_go() {
        let dir = scratch("prepare-new");
        assert!(RunFolder::prepare_new(&dir, false).is_ok(), "absent");
        assert!(!dir.exists(), "nothing is created");
        std::fs::create_dir_all(dir.join(RunFolder::LOGS)).unwrap();
        std::fs::remove_dir(dir.join(RunFolder::LOGS)).unwrap();
        assert!(RunFolder::prepare_new(&dir, false).is_ok(), "empty");
        std::fs::write(dir.join(RunFolder::SUMMARY), "{}").unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        std::fs::create_dir_all(dir.join(RunFolder::FIRED)).unwrap();
        std::fs::write(dir.join(RunFolder::FIRED).join("plant-0"), "").unwrap();
        let err = RunFolder::prepare_new(&dir, false).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, RunFolderError::Occupied { .. }), "{text}");
        assert!(
            text.contains("fired, notes.txt, summary.json") && text.contains("--force"),
            "{text}"
        );
        assert!(
            dir.join(RunFolder::SUMMARY).exists(),
            "a refusal loses nothing"
        );
        RunFolder::prepare_new(&dir, true).unwrap();
        assert!(!dir.join(RunFolder::SUMMARY).exists());
        assert!(!dir.join(RunFolder::FIRED).exists());
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
            "mine"
        );
        let file = scratch("prepare-new-file");
        std::fs::write(&file, "x").unwrap();
        assert!(matches!(
            RunFolder::prepare_new(&file, true),
            Err(RunFolderError::NotAFolder { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_file(&file);
    }
}

/// How much a run writes (`--log`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum LogLevel {
    /// Only the summary (`summary.json`, and `failure.json` for a crash).
    None,
    /// The summary and the 10 ms time series (`timeseries.csv`).
    Summary,
    /// Everything, and `flight.mcap`: every frame of every stream.
    #[default]
    Full,
}

impl LogLevel {
    /// True when the run writes `flight.mcap`.
    pub fn writes_mcap(self) -> bool {
        self == LogLevel::Full
    }

    /// True when the run writes its time series.
    pub fn writes_timeseries(self) -> bool {
        self != LogLevel::None
    }
}
