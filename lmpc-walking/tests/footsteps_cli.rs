//! `lmpc-walking simulate --footsteps auto` and `push-limit`: outputs with
//! the fixed mode's keys, dumps in its problem format, the push limits of
//! both modes, refused arguments.
#![cfg(feature = "cli")]

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lmpc-walking"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lmpc-walking-fs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn keys(v: &serde_json::Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

#[test]
fn simulate_auto_keeps_the_summary_keys_and_dumps() {
    let (auto, fixed, dump) = (tmp("auto"), tmp("fixed"), tmp("dump"));
    let common = ["--duration", "2.0", "--repeat", "1", "--no-plots"];
    let o = bin()
        .args(["simulate", "--footsteps", "auto", "--variants"])
        .arg("structured-cold-exact,structured-warm-exact,structured-warm-2iter")
        .args(common)
        .args(["--dump-every", "20", "--out"])
        .arg(&auto)
        .arg("--dump-qps")
        .arg(&dump)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o2 = bin()
        .args(["simulate", "--variants", "structured-cold-exact"])
        .args(common)
        .arg("--out")
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(o2.status.success());
    let read = |d: &PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    let (a, f) = (read(&auto), read(&fixed));
    assert_eq!(keys(&a), keys(&f));
    assert_eq!(keys(&a["variants"][0]), keys(&f["variants"][0]));
    // n and m: the largest over the ticks, jerks and two feet on both axes.
    assert_eq!((a["n"].as_u64(), a["m"].as_u64()), (Some(154), Some(154)));
    assert_eq!(a["variants"].as_array().unwrap().len(), 3);
    let steps: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(auto.join("footsteps.json")).unwrap())
            .unwrap();
    assert_eq!(steps[1]["active_set_mismatches"].as_u64(), Some(0));
    // Dumps: every 20th QP of 100, in the problem format with a feasible x0.
    let mut files: Vec<_> = std::fs::read_dir(&dump)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 5);
    let q: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files[4]).unwrap()).unwrap();
    let (h, a_rows, x0) = (
        q["H"].as_array().unwrap(),
        q["A"].as_array().unwrap(),
        q["x0"].as_array().unwrap(),
    );
    assert_eq!(h.len(), x0.len());
    for (r, row) in a_rows.iter().enumerate() {
        let v: f64 = row
            .as_array()
            .unwrap()
            .iter()
            .zip(x0)
            .map(|(a, x)| a.as_f64().unwrap() * x.as_f64().unwrap())
            .sum();
        let lb = q["lb"][r].as_f64().unwrap_or(f64::NEG_INFINITY);
        let ub = q["ub"][r].as_f64().unwrap_or(f64::INFINITY);
        assert!(
            v >= lb - 1e-9 && v <= ub + 1e-9,
            "row {r}: {lb} <= {v} <= {ub}"
        );
    }
    assert!(q["exact_active"].is_array() && q["warm_start"].is_array());
}

#[test]
fn push_limit_reports_both_modes() {
    let o = bin()
        .args(["push-limit", "--at", "3", "--axis", "y", "--duration", "6"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let limit = |mode: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("footsteps {mode}:")))
            .unwrap();
        let v = line.split("survived: ").nth(1).unwrap();
        v.split(' ').next().unwrap().parse().unwrap()
    };
    let (fixed, auto) = (limit("fixed"), limit("auto"));
    assert!(fixed < 0.25, "fixed footsteps survive {fixed} m/s");
    assert!(auto >= 0.25 && auto > fixed, "auto {auto}, fixed {fixed}");
}

#[test]
fn refused_arguments() {
    for args in [
        vec!["simulate", "--footsteps", "walk", "--duration", "0.1"],
        vec![
            "simulate",
            "--footsteps",
            "auto",
            "--variants",
            "cholesky-cold-add-only",
            "--duration",
            "0.1",
        ],
        vec!["push-limit", "--axis", "z"],
        vec!["push-limit", "--footsteps", "both"],
        vec!["push-limit", "--at", "20"],
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(!o.stderr.is_empty());
    }
}
