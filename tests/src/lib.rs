//! The process-level test harness: runs a built binary (the tests pass `env!("CARGO_BIN_EXE_...")`,
//! so the binary comes from the same `cargo test` build) and on failure prints the command, its
//! exit status and everything it wrote.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// A binary under test.
#[derive(Debug, Clone)]
pub struct Binary {
    path: PathBuf,
}

impl Binary {
    pub fn new(path: &str) -> Self {
        Binary {
            path: PathBuf::from(path),
        }
    }

    /// Run with `args` from the repository root (any exit status).
    pub fn run(&self, args: &[&str]) -> Output {
        Command::new(&self.path)
            .args(args)
            .current_dir(root())
            .output()
            .unwrap_or_else(|e| panic!("spawning {}: {e}", self.path.display()))
    }

    /// Run and require success; panics with every log line otherwise.
    pub fn run_ok(&self, args: &[&str]) -> Output {
        let out = self.run(args);
        assert!(out.status.success(), "{}", describe(args, &out));
        out
    }
}

/// The command, its status, stdout and stderr, for failure messages.
pub fn describe(args: &[&str], out: &Output) -> String {
    format!(
        "{}\nstatus: {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}
