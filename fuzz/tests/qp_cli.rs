//! The `qp` binary over the problem-file corpus (its parser is private to
//! `qp-core/src/bin/qp.rs`, so it is driven as a process): the contract of
//! `qp_core::format` and `qp solve --help` (exit 0/1/2, one-line message and
//! empty stdout on exit 2, never an internal error), agreement with the
//! library path of the `qp_text` fuzz body on what is invalid, and feasible
//! answers.

use qp_core::{BackendKind, QpSolver};
use qp_fuzz::check::{worst_violation, Metric, Rows};
use qp_fuzz::{files_in, text};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

/// The `qp` binary; its path.
///
/// `CARGO_BIN_EXE_qp` is only set for qp-core's own integration tests, so
/// this looks where cargo puts it for them: `cargo test` (the `test`
/// profile) links it as `debug/qp` in the target directory
/// (`CARGO_TARGET_DIR`, else the workspace's `target/`). That binary is used
/// when it is there and not older than qp-core's sources, as after
/// `cargo test --workspace`; otherwise it is built with the cargo running
/// this test, in the same profile (`cargo build --profile test` links it at
/// the same path).
fn qp_binary() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf();
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root.join(p) })
        .unwrap_or_else(|| root.join("target"));
    let bin = target.join("debug").join("qp");
    let sources = root.join("qp-core");
    let newest_source = [
        newest_mtime(&sources.join("src")),
        mtime(&sources.join("Cargo.toml")),
        mtime(&root.join("Cargo.toml")),
        mtime(&root.join("Cargo.lock")),
    ]
    .into_iter()
    .flatten()
    .max();
    let fresh = match (mtime(&bin), newest_source) {
        (Some(built), Some(source)) => built >= source,
        _ => false,
    };
    if !fresh {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
        let status = Command::new(&cargo)
            .args(["build", "-q", "-p", "qp-core", "--bin", "qp"])
            .args(["--profile", "test"])
            .current_dir(&root)
            .status()
            .expect("run cargo build");
        assert!(
            status.success(),
            "cargo build -p qp-core --bin qp --profile test failed"
        );
    }
    assert!(bin.exists(), "no qp binary at {}", bin.display());
    bin
}

/// The modification time of `path`, if it has one.
fn mtime(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// The latest modification time of the files below `dir`.
fn newest_mtime(dir: &Path) -> Option<SystemTime> {
    let mut newest = None;
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let path = entry.path();
        let t = if path.is_dir() {
            newest_mtime(&path)
        } else {
            mtime(&path)
        };
        newest = newest.max(t);
    }
    newest
}

#[test]
fn qp_cli_over_text_corpus() {
    let bin = qp_binary();
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = files_in(&here.join("corpus/qp_text"));
    files.extend(files_in(&here.join("artifacts/qp_text")));
    assert!(files.len() >= 10, "corpus too small: {}", files.len());
    let mut problems = Vec::new();
    for file in &files {
        let data = std::fs::read(file).unwrap();
        let lib = text::parse_problem(&data);
        for args in [
            &["--mode", "exact"][..],
            &["--mode", "add-only"],
            &["--backend", "cholesky"],
            &["--backend", "gram-schmidt"],
            &["--backend", "gram"],
            &["--max-iter", "2"],
        ] {
            let out = Command::new(&bin)
                .arg("solve")
                .arg(file)
                .args(args)
                .output()
                .expect("run qp");
            let code = out.status.code();
            let stdout = String::from_utf8_lossy(&out.stdout);
            let stderr = String::from_utf8_lossy(&out.stderr);
            let tag = format!("{} {args:?}", file.display());
            let mut problem = |msg: String| problems.push(format!("{tag}: {msg}"));
            if stderr.contains("internal error") || stderr.contains("panicked") {
                problem(format!("panic: {stderr}"));
                continue;
            }
            match code {
                Some(2) => {
                    if !stdout.is_empty() || stderr.lines().count() != 1 {
                        problem(format!(
                            "exit 2 must print one line on stderr only: {stderr:?}"
                        ));
                    }
                    if let Ok(p) = &lib {
                        // Data the library accepts may still be refused at
                        // setup (H not positive definite, or too
                        // ill-conditioned): with the library's own message.
                        let setup = p
                            .built
                            .result
                            .as_ref()
                            .ok()
                            .map(|qp| QpSolver::new(qp, BackendKind::Cholesky).map(|_| ()));
                        let refused_at_setup = matches!(
                            &setup,
                            Some(Err(e)) if stderr.contains(&e.to_string())
                        );
                        if p.built.result.is_ok()
                            && !refused_at_setup
                            && !stderr.contains("positive definite")
                            && !stderr.contains("x0:")
                        {
                            problem(format!("exit 2 for data the library accepts: {stderr}"));
                        }
                    }
                }
                Some(c @ (0 | 1)) => {
                    let v: serde_json::Value = match serde_json::from_str(&stdout) {
                        Ok(v) => v,
                        Err(e) => {
                            problem(format!("stdout is not JSON ({e}): {stdout}"));
                            continue;
                        }
                    };
                    let status = v["status"].as_str().unwrap_or("");
                    if (c == 1) != (status == "infeasible") {
                        problem(format!("exit {c} with status {status:?}"));
                    }
                    match &lib {
                        Err(msg) => {
                            problem(format!("answer for a file the library path refuses: {msg}"))
                        }
                        Ok(p) => match &p.built.result {
                            Err(e) => problem(format!("answer for data the library refuses: {e}")),
                            Ok(qp) if status != "infeasible" => {
                                let x: Vec<f64> = v["x"]
                                    .as_array()
                                    .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
                                    .unwrap_or_default();
                                let rows = Rows::new(qp);
                                let metric = Metric::new(qp);
                                let (viol, r) = worst_violation(&rows, metric.as_ref(), &x);
                                if x.len() != qp.n() || viol > 1e-7 {
                                    problem(format!(
                                        "{status} x violates row {r} by {viol:e} (scaled)"
                                    ));
                                }
                            }
                            Ok(_) => {}
                        },
                    }
                }
                other => problem(format!("exit {other:?}")),
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{} problems:\n{}",
        problems.len(),
        problems.join("\n")
    );
}
