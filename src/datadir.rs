//! One server per data folder: an exclusive lock on `backstep.lock` in the folder, taken
//! before the database is opened or any job recovered, and held until the process ends.
//! The file holds the holder's process id, so a second server can name it.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside the data folder.
pub const LOCK_FILE: &str = "backstep.lock";

/// Why the data folder could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "the data folder {folder} is in use by another backstep process ({holder}); \
         stop it first, or give this one another --data folder"
    )]
    Busy { folder: PathBuf, holder: String },
    #[error("the data folder {folder}: {source}")]
    Io {
        folder: PathBuf,
        source: std::io::Error,
    },
}

/// The data folder, held: dropping it (or ending the process) lets another server take it.
#[derive(Debug)]
pub struct DataLock {
    _file: File,
    folder: PathBuf,
}

impl DataLock {
    /// Creates `folder` if needed and takes it; fails if another process holds it for more
    /// than a second.
    pub fn take(folder: &Path) -> Result<DataLock, LockError> {
        let io = |source| LockError::Io {
            folder: folder.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(folder).map_err(io)?;
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(folder.join(LOCK_FILE))
            .map_err(io)?;
        // A lock held for a moment only is waited for (up to a second): a process that has
        // just stopped, or a copy of the descriptor in a child forked meanwhile by another
        // thread of this process, which holds the lock until the child's exec closes it.
        let mut tries = 0;
        let taken = loop {
            match file.try_lock() {
                Err(std::fs::TryLockError::WouldBlock) if tries < 20 => {
                    tries += 1;
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
                other => break other,
            }
        };
        match taken {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let holder = match text.trim().parse::<u32>() {
                    Ok(pid) => format!("pid {pid}"),
                    Err(_) => "a process that has not written its pid yet".to_string(),
                };
                return Err(LockError::Busy {
                    folder: folder.to_path_buf(),
                    holder,
                });
            }
            Err(std::fs::TryLockError::Error(source)) => return Err(io(source)),
        }
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        file.sync_all().map_err(io)?;
        Ok(DataLock {
            _file: file,
            folder: folder.to_path_buf(),
        })
    }

    pub fn folder(&self) -> &Path {
        &self.folder
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_folder_cannot_be_taken_again_until_it_is_let_go() {
        let folder = tempfile::tempdir().unwrap();
        let first = DataLock::take(folder.path()).unwrap();
        let message = DataLock::take(folder.path()).unwrap_err().to_string();
        assert!(
            message.contains(&format!("pid {}", std::process::id())),
            "{message}"
        );
        assert!(
            message.contains(&folder.path().display().to_string()),
            "{message}"
        );
        drop(first);
        DataLock::take(folder.path()).expect("free again");
    }
}
