//! Spawning: the service binaries, their processes, waitpid, kill and reap.
//!
//! [`Children`] holds one process per stage and kills whatever is still running when dropped,
//! so no service outlives its supervisor's run, whichever way it ends.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use octo_runtime::realtime;
use shared_types::messages::Stage;
use shared_types::metrics::Scheduling;

use crate::error::SupervisorError;
use crate::policy::Exit;

/// The binary of `stage` in `bin_dir`, which must exist.
pub(crate) fn binary_path(bin_dir: &Path, stage: Stage) -> Result<PathBuf, SupervisorError> {
    let p = bin_dir.join(stage.binary());
    if p.is_file() {
        Ok(p)
    } else {
        Err(SupervisorError::MissingBinary {
            path: p.display().to_string(),
        })
    }
}

/// One service binary and its current process (none while dead).
struct Service {
    stage: Stage,
    path: PathBuf,
    child: Option<Child>,
}

/// The spawned services; kills whatever is still running when dropped.
pub(crate) struct Children {
    procs: Vec<Service>,
    run_dir: PathBuf,
    /// `OCTO_STDERR_LOG` for every process spawned, when set.
    stderr_filter: Option<String>,
}

impl Children {
    /// Spawns process `incarnation` of `stage` (0 the first, n its n-th restart).
    fn spawn(
        path: &Path,
        run_dir: &Path,
        stage: Stage,
        incarnation: u32,
        stderr_filter: Option<&str>,
    ) -> Result<Child, SupervisorError> {
        let mut command = Command::new(path);
        if let Some(f) = stderr_filter {
            command.env(octo_runtime::logging::STDERR_FILTER_VAR, f);
        }
        command
            .arg("--run")
            .arg(run_dir)
            .arg("--incarnation")
            .arg(incarnation.to_string())
            .stdin(Stdio::null())
            .spawn()
            .map_err(|source| SupervisorError::Spawn {
                service: stage.binary(),
                source,
            })
    }

    /// Spawns every binary, in order, for the run in `run_dir`.
    pub(crate) fn start_all(
        binaries: &[(Stage, PathBuf)],
        run_dir: &Path,
        stderr_filter: Option<&str>,
    ) -> Result<Self, SupervisorError> {
        let mut children = Children {
            procs: Vec::new(),
            run_dir: run_dir.to_path_buf(),
            stderr_filter: stderr_filter.map(str::to_string),
        };
        for (stage, path) in binaries {
            let child = Self::spawn(path, run_dir, *stage, 0, stderr_filter)?;
            children.procs.push(Service {
                stage: *stage,
                path: path.clone(),
                child: Some(child),
            });
        }
        Ok(children)
    }

    fn service(&mut self, stage: Stage) -> Option<&mut Service> {
        self.procs.iter_mut().find(|s| s.stage == stage)
    }

    /// The process id of `stage`'s current process (0 when none).
    pub(crate) fn pid(&self, stage: Stage) -> u32 {
        self.procs
            .iter()
            .find(|s| s.stage == stage)
            .and_then(|s| s.child.as_ref())
            .map_or(0, Child::id)
    }

    /// What the current processes are scheduled with, read from the kernel;
    /// `requested_fifo_priority` is the plant's priority the run asked for.
    pub(crate) fn scheduling(&self, requested_fifo_priority: Option<i32>) -> Scheduling {
        Scheduling {
            requested_fifo_priority,
            stages: Stage::ALL
                .into_iter()
                .map(|s| (s.name().to_string(), realtime::observe(self.pid(s))))
                .collect(),
        }
    }

    /// The first child that has exited, with its status. The child stays until
    /// [`Children::take`] (waitpid's status is kept, so asking again gives the same answer).
    pub(crate) fn exited(&mut self) -> Option<Exit> {
        self.procs.iter_mut().find_map(|s| {
            let child = s.child.as_mut()?;
            match child.try_wait() {
                Ok(Some(status)) => Some(Exit {
                    stage: s.stage,
                    pid: child.id(),
                    status,
                }),
                Ok(None) | Err(_) => None,
            }
        })
    }

    /// Lets go of `stage`'s exited process.
    pub(crate) fn take(&mut self, stage: Stage) {
        if let Some(s) = self.service(stage) {
            s.child = None;
        }
    }

    /// Spawns `stage` again as its `restarts`-th restart; returns the new process id.
    pub(crate) fn respawn(&mut self, stage: Stage, restarts: u32) -> Result<u32, SupervisorError> {
        let run_dir = self.run_dir.clone();
        let filter = self.stderr_filter.clone();
        let Some(s) = self.service(stage) else {
            return Ok(0);
        };
        let child = Self::spawn(&s.path, &run_dir, stage, restarts, filter.as_deref())?;
        let pid = child.id();
        s.child = Some(child);
        Ok(pid)
    }

    /// Sends SIGKILL to `stage`'s process (its exit is seen by [`Children::exited`]).
    pub(crate) fn kill(&mut self, stage: Stage) {
        if let Some(child) = self.service(stage).and_then(|s| s.child.as_mut()) {
            let _ = child.kill();
        }
    }

    /// Waits up to `timeout` for all to exit, then kills the rest.
    pub(crate) fn reap(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        for s in &mut self.procs {
            let Some(child) = s.child.as_mut() else {
                continue;
            };
            loop {
                match child.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) if Instant::now() >= deadline => {
                        let _ = child.kill();
                        let _ = child.wait();
                        break;
                    }
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                }
            }
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for s in &mut self.procs {
            if let Some(child) = s.child.as_mut() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}
