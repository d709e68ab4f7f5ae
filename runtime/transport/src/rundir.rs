//! The set's runtime directory: one per user and robot, readable by that user only. It holds
//! what must outlive a process of the set, and what no other user or set may touch: the
//! protective stop ([`RunDir::stop`]), which a restarted process reads before it may command,
//! and each role's claim on the robot ([`RunDir::claim`]): one bridge, one torque process, one
//! planner per robot on a host.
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
    robot: String,
}

/// A role's claim on its robot on this host, held while it lives: an advisory lock on
/// `<dir>/<role>.lock` that the kernel releases when the process ends, even by SIGKILL. The file
/// names the holder (`pid N`).
#[derive(Debug)]
pub struct Claim {
    _file: std::fs::File,
}

/// The file that holds an engaged protective stop: its reason, one line.
const STOP_FILE: &str = "stop";

/// The file that holds the running set's endpoint (its launcher's), for clients on this host.
const ENDPOINT_FILE: &str = "endpoint";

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
        Ok(RunDir {
            path,
            robot: robot.as_str().to_owned(),
        })
    }

    /// Claim the robot for `role` (`bridge`, `torque`, `planner`) on this host; refused, naming
    /// the holder, while another process holds it.
    pub fn claim(&self, role: &str) -> Result<Claim> {
        let path = self.path.join(format!("{role}.lock"));
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| fail(&path, format!("cannot open: {e}")))?;
        match file.try_lock() {
            Ok(()) => {
                let mine = file
                    .set_len(0)
                    .and_then(|()| writeln!(file, "pid {}", std::process::id()));
                mine.map_err(|e| fail(&path, format!("cannot write: {e}")))?;
                Ok(Claim { _file: file })
            }
            Err(std::fs::TryLockError::WouldBlock) => {
                // the holder writes its pid just after it took the lock: wait a moment for it
                let mut holder = String::new();
                for _ in 0..50 {
                    holder = std::fs::read_to_string(&path).unwrap_or_default();
                    if !holder.trim().is_empty() {
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                let holder = match holder.trim() {
                    "" => "a process that has not said its pid".to_owned(),
                    h => h.to_owned(),
                };
                Err(Error::Claimed {
                    role: role.to_owned(),
                    robot: self.robot.clone(),
                    holder,
                })
            }
            Err(std::fs::TryLockError::Error(e)) => Err(fail(&path, format!("cannot lock: {e}"))),
        }
    }

    /// Whether `role` is claimed on this host now, by whom (`pid N`); `None` when free.
    pub fn claimed(&self, role: &str) -> Result<Option<String>> {
        match self.claim(role) {
            Ok(_released) => Ok(None),
            Err(Error::Claimed { holder, .. }) => Ok(Some(holder)),
            Err(e) => Err(e),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The engaged protective stop's reason; `None` when released.
    pub fn stop(&self) -> Result<Option<String>> {
        self.read(STOP_FILE)
    }

    /// The stop a process starts under: `dir`'s engaged stop, none without a directory.
    pub fn engaged_stop(dir: Option<&RunDir>) -> Result<Option<String>> {
        dir.map(RunDir::stop).transpose().map(Option::flatten)
    }

    /// Record the stop as engaged for `reason` (`Some`) or released (`None`).
    pub fn set_stop(&self, reason: Option<&str>) -> Result<()> {
        self.write(STOP_FILE, reason)
    }

    /// The endpoint of the set running on this host, as its launcher wrote it; `None` if none is.
    pub fn endpoint(&self) -> Result<Option<String>> {
        self.read(ENDPOINT_FILE)
    }

    /// Record the running set's endpoint (`None`: the set has stopped).
    pub fn set_endpoint(&self, endpoint: Option<&str>) -> Result<()> {
        self.write(ENDPOINT_FILE, endpoint)
    }

    /// File `name`'s one line; `None` if there is no such file.
    fn read(&self, name: &str) -> Result<Option<String>> {
        let file = self.path.join(name);
        match std::fs::read_to_string(&file) {
            Ok(line) => Ok(Some(line.trim_end().to_owned())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(fail(&file, format!("cannot read: {e}"))),
        }
    }

    /// Replace file `name` by one line (`None`: remove it). Atomic: a reader sees the old state
    /// or the new one, and a crash leaves one of them.
    fn write(&self, name: &str, line: Option<&str>) -> Result<()> {
        let file = self.path.join(name);
        match line {
            None => match std::fs::remove_file(&file) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    Err(fail(&file, format!("cannot remove: {e}")))
                }
                _ => Ok(()),
            },
            Some(line) => {
                let tmp = self.path.join(format!(".{name}.{}", std::process::id()));
                let written = std::fs::File::create(&tmp)
                    .and_then(|mut f| {
                        writeln!(f, "{}", line.replace('\n', " "))?;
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
            robot: "arm1".into(),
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
        // one holder per role: a second claim names the first; released with its holder
        let held = dir.claim("bridge").unwrap();
        let e = dir.claim("bridge").unwrap_err().to_string();
        let me = format!("pid {}", std::process::id());
        assert!(
            e.contains("a bridge of robot `arm1` is already running") && e.contains(&me),
            "{e}"
        );
        assert_eq!(dir.claimed("bridge").unwrap(), Some(me));
        assert_eq!(dir.claimed("torque").unwrap(), None);
        drop(held);
        assert_eq!(dir.claimed("bridge").unwrap(), None);
        let _again = dir.claim("bridge").unwrap();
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
