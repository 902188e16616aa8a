//! `Lease`: at most one trainer per run folder, across processes and hosts.
//!
//! A trainer holds an exclusive advisory lock (`flock`, [`std::fs::File::try_lock`]) on
//! `DIR/checkpoint/lock` for as long as it runs, and writes who it is into the file. A second
//! trainer of the same folder (another `herd train --resume`, a Ray trial restarted while the
//! old worker still runs) is refused with the holder's host and pid. The kernel drops the lock
//! when the holder's process dies, however it dies, so a killed run can be resumed at once:
//! there is no stale lock to clean up. On shared storage the lock works where the file system
//! supports `flock` across clients (NFSv4, Lustre, CephFS, GPFS do). The file stays (it
//! lives in `checkpoint/`, which results folders leave out): deleting a lock file that others
//! may have open would let two holders lock two different files.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::LearnError;

/// The lock of one run folder, held until dropped.
#[derive(Debug)]
pub struct Lease {
    _file: File,
    path: PathBuf,
}

/// This machine's name (for the message a refused trainer gets).
fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown host".into())
}

impl Lease {
    /// Takes the lease of run folder `dir` (creating `dir/checkpoint`), or fails naming the
    /// trainer that holds it.
    pub fn acquire(dir: &Path) -> Result<Lease, LearnError> {
        let ck = dir.join("checkpoint");
        std::fs::create_dir_all(&ck).map_err(|e| LearnError::io(&ck, e))?;
        let path = ck.join("lock");
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| LearnError::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(LearnError::run(
                    dir,
                    format!(
                        "is being trained by another process ({}); wait for it to stop, or \
                         train into another --out folder",
                        if holder.is_empty() { "unknown" } else { holder }
                    ),
                ));
            }
            Err(TryLockError::Error(e)) => return Err(LearnError::io(&path, e)),
        }
        let me = format!(
            "pid {} on {}, since {} s after the Unix epoch",
            std::process::id(),
            host(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0)
        );
        let written = file
            .set_len(0)
            .and_then(|_| file.rewind())
            .and_then(|_| file.write_all(me.as_bytes()))
            .and_then(|_| file.flush());
        written.map_err(|e| LearnError::io(&path, e))?;
        Ok(Lease { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
