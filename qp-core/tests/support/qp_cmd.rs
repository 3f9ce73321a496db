//! Running the `qp` binary cargo built for the integration tests, and
//! temp paths no other test (or process) uses. Shared by `tests/cli.rs`
//! and `tests/mpc_cmd.rs` (`#[path = "support/qp_cmd.rs"] mod qp_cmd;`).

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What one run of `qp` gave.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

/// Run the `qp` binary with `args`.
pub fn qp(args: &[&str]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_qp"))
        .args(args)
        .output()
        .expect("run qp");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `TMP/PREFIX-PID-K-NANOSSUFFIX`: unique per process, call and time.
pub fn unique_temp_path(prefix: &str, suffix: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    std::env::temp_dir().join(format!(
        "{prefix}-{}-{}-{nanos}{suffix}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    ))
}
