//! The process-level test harness: builds the `tellegen` binary once (same profile as the tests),
//! runs it, and on failure prints the command, its exit status and everything it wrote.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// Repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Path of the `tellegen` binary, built on first use with the profile of the running tests.
pub fn tellegen() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/<test> -> target/<profile>
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>/deps")
            .to_path_buf();
        let profile = profile_dir
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("debug")
            .to_owned();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(root())
            .args(["build", "--quiet", "-p", "tellegen"]);
        if profile != "debug" {
            cmd.args([
                "--profile",
                if profile == "release" {
                    "release"
                } else {
                    &profile
                },
            ]);
        }
        let status = cmd.status().expect("running cargo build");
        assert!(status.success(), "cargo build -p tellegen failed");
        profile_dir.join("tellegen")
    })
}

/// Run `tellegen args...` and return its output; panics with every log line if it fails.
pub fn run_ok(args: &[&str]) -> Output {
    let out = run(args);
    assert!(out.status.success(), "{}", describe(args, &out));
    out
}

/// Run `tellegen args...` (any exit status).
pub fn run(args: &[&str]) -> Output {
    Command::new(tellegen())
        .args(args)
        .current_dir(root())
        .output()
        .expect("spawning tellegen")
}

/// The command, its status, stdout and stderr, for failure messages.
pub fn describe(args: &[&str], out: &Output) -> String {
    format!(
        "tellegen {}\nstatus: {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}
