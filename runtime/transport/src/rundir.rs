//! The set's runtime directory: one per user and robot, readable by that user only. It holds
//! what must outlive a process of the set, and what no other user or set may touch: the
//! protective stop ([`RunDir::stop`]), which a restarted process reads before it may command,
//! and each role's claim on the robot ([`RunDir::claim`]): one bridge, one torque process, one
//! planner per robot on a host; and the set's shared memory ([`RunDir::shm_scope`]).
//!
//! Where: `$TELLEGEN_RUNTIME_DIR/<robot>` if that variable is set (a test host of the multi-host
//! harness has its own), else `$XDG_RUNTIME_DIR/tellegen/<robot>` (a tmpfs of the user's, gone
//! at logout or reboot), else `<temp dir>/tellegen-<uid>/<robot>`. Every directory made is mode
//! 0700; one that exists must belong to this user and give nobody else access (a directory in
//! the shared temp dir that another user made first is refused, not used).

use std::io::Write as _;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::local::ScopeHeld;
use crate::{Error, Result, RobotId, ShmScope};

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

/// A watch on a role's claim on this host, holding nothing: whether a live process holds the
/// claim now ([`ClaimWatch::held`]). The kernel releases a claim the moment its process ends, so
/// a watcher on the same host learns of a `kill -9` at its next look, without a network
/// round trip.
#[derive(Debug)]
pub struct ClaimWatch {
    file: std::fs::File,
}

impl ClaimWatch {
    /// Whether a live process holds the claim: one non-blocking attempt at a shared lock, which
    /// a claimed file refuses; when free, the lock taken is dropped at once (a claimant that
    /// meets it in that moment tries again, [`RunDir::claim`]). One system call, no allocation.
    pub fn held(&self) -> bool {
        match self.file.try_lock_shared() {
            Ok(()) => {
                let _ = self.file.unlock();
                false
            }
            Err(std::fs::TryLockError::WouldBlock) => true,
            Err(std::fs::TryLockError::Error(_)) => false,
        }
    }
}

/// How long a claimant tries again while its role's lock is taken, before it calls the role
/// claimed: longer than a [`ClaimWatch`] holds it, a scheduler's time slice included (a watcher
/// descheduled between its lock and its unlock holds the lock for a slice: with both cores busy,
/// 5 ms of patience refused up to 5 claims in 200 against a watcher looking without pause); and
/// at least this many tries, for a claimant that the scheduler holds back itself. Only a claim
/// that is refused waits it out, at start-up.
const CLAIM_PATIENCE: std::time::Duration = std::time::Duration::from_millis(50);
const CLAIM_TRIES: u32 = 25;

/// The file that holds an engaged protective stop: its reason, one line.
const STOP_FILE: &str = "stop";

/// The file that holds the running set's endpoint (its launcher's), for clients on this host.
const ENDPOINT_FILE: &str = "endpoint";

/// The directory of the set's iceoryx2 files, and the file naming its shared-memory prefix.
const SHM_DIR: &str = "shm";
const SHM_PREFIX_FILE: &str = "shm-prefix";
/// Locked shared by every process using the scope, exclusively by a launcher renewing it.
const SHM_LOCK_FILE: &str = "shm.lock";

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
        let (mut file, path) = self.lock_file(&format!("{role}.lock"))?;
        let until = std::time::Instant::now() + CLAIM_PATIENCE;
        let mut attempt = file.try_lock();
        let mut tries = 1;
        while matches!(attempt, Err(std::fs::TryLockError::WouldBlock))
            && (tries < CLAIM_TRIES || std::time::Instant::now() < until)
        {
            std::thread::sleep(std::time::Duration::from_micros(200));
            attempt = file.try_lock();
            tries += 1;
        }
        match attempt {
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

    /// Watch `role`'s claim on this host ([`ClaimWatch`]).
    pub fn watch(&self, role: &str) -> Result<ClaimWatch> {
        let (file, _) = self.lock_file(&format!("{role}.lock"))?;
        Ok(ClaimWatch { file })
    }

    /// The directory.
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

    /// The set's shared-memory scope ([`ShmScope`]): the prefix the set's launcher chose at its
    /// start, or, for a process started without one, the prefix already in use (a new one if
    /// none is: the first process made alone chooses it, the others join it). `clean_stale`:
    /// this process removes dead processes' leftovers when it opens its node.
    pub fn shm_scope(&self, clean_stale: bool) -> Result<ShmScope> {
        let (lock, _) = self.lock_file(SHM_LOCK_FILE)?;
        self.scope_held(lock, clean_stale)
    }

    /// Lock file `name` of the directory, open (made if missing), and its path.
    fn lock_file(&self, name: &str) -> Result<(std::fs::File, PathBuf)> {
        let path = self.path.join(name);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| fail(&path, format!("cannot open: {e}")))?;
        Ok((file, path))
    }

    /// The scope, its use held by `lock` (the scope's lock file), which it locks shared: it
    /// waits while a launcher renews the scope, and a renewing launcher's exclusive lock becomes
    /// a user's like the others' (the kernel converts it).
    fn scope_held(&self, lock: std::fs::File, clean_stale: bool) -> Result<ShmScope> {
        lock.lock_shared()
            .map_err(|e| fail(&self.path.join(SHM_LOCK_FILE), format!("cannot lock: {e}")))?;
        let file = self.path.join(SHM_PREFIX_FILE);
        let prefix = match self.read(SHM_PREFIX_FILE)? {
            Some(p) => p,
            None => {
                // made once, whoever comes first: a hard link fails where the file exists
                let tmp = self
                    .path
                    .join(format!(".{SHM_PREFIX_FILE}.{}", std::process::id()));
                std::fs::write(&tmp, format!("{}\n", new_prefix()?))
                    .map_err(|e| fail(&tmp, format!("cannot write: {e}")))?;
                let linked = std::fs::hard_link(&tmp, &file);
                let _ = std::fs::remove_file(&tmp);
                match linked {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                    Err(e) => return Err(fail(&file, format!("cannot write: {e}"))),
                }
                self.read(SHM_PREFIX_FILE)?
                    .ok_or_else(|| fail(&file, "vanished as it was made".into()))?
            }
        };
        if !valid_prefix(&prefix) {
            return Err(fail(
                &file,
                format!("`{prefix}` is not a prefix this program makes (remove the file)"),
            ));
        }
        let root = self.path.join(SHM_DIR);
        private_dir(&root)?;
        Ok(ShmScope {
            root,
            prefix,
            clean_stale,
            held: Some(ScopeHeld(std::sync::Arc::new(lock))),
        })
    }

    /// A new shared-memory scope for a set that starts now (its launcher, while no process of
    /// the robot runs on this host): everything of the previous scope goes (what killed
    /// processes left, and iceoryx2's management segment, one per prefix), and a new random
    /// prefix makes names that nobody could make before the set does. Only while no process
    /// holds the scope (one that started at the same moment may already use it): then it is
    /// joined instead. Whether it was renewed.
    pub fn renew_shm_scope(&self) -> Result<(ShmScope, bool)> {
        let (lock, path) = self.lock_file(SHM_LOCK_FILE)?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Ok((self.scope_held(lock, true)?, false));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(fail(&path, format!("cannot lock: {e}")));
            }
        }
        if let Some(old) = self.read(SHM_PREFIX_FILE)?
            && valid_prefix(&old)
        {
            remove_segments(&old)?;
            let root = self.path.join(SHM_DIR);
            match std::fs::remove_dir_all(&root) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(fail(&root, format!("cannot remove: {e}")));
                }
                _ => {}
            }
        }
        self.write(SHM_PREFIX_FILE, Some(&new_prefix()?))?;
        Ok((self.scope_held(lock, true)?, true))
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

/// `t<12 hex digits>_`: 48 random bits, short enough for iceoryx2's socket names.
fn new_prefix() -> Result<String> {
    let mut bytes = [0u8; 6];
    getrandom::fill(&mut bytes).map_err(Error::Random)?;
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("t{hex}_"))
}

/// Where iceoryx2 makes its shared-memory segments (POSIX shared memory on Linux).
const SHM_FS: &str = "/dev/shm";

/// Remove this user's segments named with `prefix` (a scope that no process uses any more).
fn remove_segments(prefix: &str) -> Result<()> {
    let dir = Path::new(SHM_FS);
    let me = nix::unistd::geteuid().as_raw();
    let entries = std::fs::read_dir(dir).map_err(|e| fail(dir, format!("cannot list: {e}")))?;
    for entry in entries.flatten() {
        let mine = entry.metadata().is_ok_and(|m| m.uid() == me);
        if mine && entry.file_name().to_string_lossy().starts_with(prefix) {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| fail(&path, format!("cannot remove: {e}")))?;
        }
    }
    Ok(())
}

fn valid_prefix(p: &str) -> bool {
    p.len() == 14
        && p.starts_with('t')
        && p.ends_with('_')
        && p[1..13].bytes().all(|b| b.is_ascii_hexdigit())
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
        // a watcher sees the claim held, and released with its holder
        let watch = dir.watch("bridge").unwrap();
        assert!(watch.held());
        drop(held);
        assert!(!watch.held());
        assert_eq!(dir.claimed("bridge").unwrap(), None);
        // a watcher looking all the while does not make a claimant fail
        let looking = std::sync::atomic::AtomicBool::new(true);
        std::thread::scope(|s| {
            s.spawn(|| {
                while looking.load(std::sync::atomic::Ordering::Relaxed) {
                    watch.held();
                }
            });
            let refused = (0..200).filter(|_| dir.claim("bridge").is_err()).count();
            looking.store(false, std::sync::atomic::Ordering::Relaxed);
            assert_eq!(refused, 0, "claims refused while a watcher looked");
        });
        let _again = dir.claim("bridge").unwrap();
        assert!(watch.held());
        // one shared-memory prefix per start of a set, joined by processes started alone
        let joined = dir.shm_scope(false).unwrap();
        assert!(
            valid_prefix(&joined.prefix) && !joined.clean_stale,
            "{joined:?}"
        );
        assert_eq!(dir.shm_scope(true).unwrap().prefix, joined.prefix);
        let old_segment = Path::new(SHM_FS).join(format!("{}test", joined.prefix));
        std::fs::write(&old_segment, b"").unwrap();
        // while a process holds the scope it is joined, not renewed
        let (kept, renewed) = dir.renew_shm_scope().unwrap();
        assert!(!renewed && kept.prefix == joined.prefix && old_segment.exists());
        let prefix = joined.prefix.clone();
        drop((kept, joined));
        let (renewed, fresh) = dir.renew_shm_scope().unwrap();
        assert!(fresh);
        assert_ne!(renewed.prefix, prefix);
        assert!(
            !old_segment.exists(),
            "the old scope's segments are removed"
        );
        assert_eq!(dir.shm_scope(false).unwrap().prefix, renewed.prefix);
        assert_eq!(renewed.root, dir.path().join(SHM_DIR));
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
