//! The set's runtime directory: one per user and robot, readable by that user only. It holds
//! what must outlive a process of the set, and what no other user or set may touch: today the
//! protective stop ([`RunDir::stop`]), which a restarted process reads before it may command.
//!
//! Where: `$TELLEGEN_RUNTIME_DIR/<robot>` if that variable is set (a test host of the multi-host
//! harness has its own), else `$XDG_RUNTIME_DIR/tellegen/<robot>` (a tmpfs of the user's, gone
//! at logout or reboot), else `<temp dir>/tellegen-<uid>/<robot>`. Every directory made is mode
//! 0700; one that exists must belong to this user and give nobody else access (a directory in
//! the shared temp dir that another user made first is refused, not used).

use std::io::Write as _;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::{Error, Result, RobotId};

/// The variable that overrides the base of the runtime directories.
pub const RUNTIME_DIR_ENV: &str = "TELLEGEN_RUNTIME_DIR";

/// The runtime directory of one robot's set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    path: PathBuf,
}

/// The file that holds an engaged protective stop: its reason, one line.
const STOP_FILE: &str = "stop";

impl RunDir {
    /// The runtime directory of `robot`'s set, made if missing.
    pub fn of(robot: &RobotId) -> Result<RunDir> {
        let base = match std::env::var_os(RUNTIME_DIR_ENV) {
            Some(dir) => PathBuf::from(dir),
            None => match std::env::var_os("XDG_RUNTIME_DIR") {
                Some(dir) if Path::new(&dir).is_dir() => PathBuf::from(dir).join("tellegen"),
                _ => std::env::temp_dir().join(format!("tellegen-{}", nix::unistd::geteuid())),
            },
        };
        private_dir(&base)?;
        let path = base.join(robot.as_str());
        private_dir(&path)?;
        Ok(RunDir { path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The engaged protective stop's reason; `None` when released.
    pub fn stop(&self) -> Result<Option<String>> {
        let file = self.path.join(STOP_FILE);
        match std::fs::read_to_string(&file) {
            Ok(reason) => Ok(Some(reason.trim_end().to_owned())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(fail(&file, format!("cannot read: {e}"))),
        }
    }

    /// Record the stop as engaged for `reason` (`Some`) or released (`None`). Atomic: a reader
    /// sees the old state or the new one, and a crash leaves one of them.
    pub fn set_stop(&self, reason: Option<&str>) -> Result<()> {
        let file = self.path.join(STOP_FILE);
        match reason {
            None => match std::fs::remove_file(&file) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    Err(fail(&file, format!("cannot remove: {e}")))
                }
                _ => Ok(()),
            },
            Some(reason) => {
                let tmp = self
                    .path
                    .join(format!(".{STOP_FILE}.{}", std::process::id()));
                let written = std::fs::File::create(&tmp)
                    .and_then(|mut f| {
                        writeln!(f, "{}", reason.replace('\n', " "))?;
                        f.sync_all()
                    })
                    .and_then(|()| std::fs::rename(&tmp, &file));
                written.map_err(|e| fail(&file, format!("cannot write: {e}")))
            }
        }
    }
}

fn fail(path: &Path, message: String) -> Error {
    Error::RunDir {
        path: path.to_owned(),
        message,
    }
}

/// Make `dir` (mode 0700) if missing; refuse it unless it is a directory of this user that
/// nobody else may enter.
fn private_dir(dir: &Path) -> Result<()> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(fail(dir, format!("cannot create: {e}"))),
    }
    let meta = std::fs::symlink_metadata(dir).map_err(|e| fail(dir, e.to_string()))?;
    let me = nix::unistd::geteuid().as_raw();
    if !meta.is_dir() {
        return Err(fail(dir, "is not a directory (a symbolic link?)".into()));
    }
    if meta.uid() != me {
        return Err(fail(
            dir,
            format!("belongs to uid {}, not to this user (uid {me})", meta.uid()),
        ));
    }
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(fail(
            dir,
            format!("has mode {mode:o}: others may enter it (it must be 700)"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stop_is_kept_released_and_the_directory_is_private() {
        let base = std::env::temp_dir().join(format!("tellegen-rundir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        private_dir(&base).unwrap();
        let dir = RunDir {
            path: base.join("arm1"),
        };
        private_dir(dir.path()).unwrap();
        let mode = std::fs::metadata(dir.path()).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        assert_eq!(dir.stop().unwrap(), None);
        dir.set_stop(Some("operator\nsecond line")).unwrap();
        assert_eq!(dir.stop().unwrap().as_deref(), Some("operator second line"));
        dir.set_stop(None).unwrap();
        dir.set_stop(None).unwrap();
        assert_eq!(dir.stop().unwrap(), None);
        // a directory others may enter is refused, naming it and its mode
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
        let e = private_dir(dir.path()).unwrap_err().to_string();
        assert!(e.contains("arm1") && e.contains("mode 755"), "{e}");
        // so is a symbolic link standing in for it
        let link = base.join("link");
        std::os::unix::fs::symlink(dir.path(), &link).unwrap();
        let e = private_dir(&link).unwrap_err().to_string();
        assert!(e.contains("not a directory"), "{e}");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
