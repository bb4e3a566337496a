//! Runs stopped by the things that run them: SIGTERM (Slurm, Kubernetes, `docker stop`),
//! SIGHUP, and a doubled SIGINT (GNU `timeout` forwarding to the child and its group) all
//! finish the recordings and the summary; a stopped sweep keeps complete rows and resumes.
//! Every child is bounded in time and killed if it overruns.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

fn dir(tag: &str) -> common::TempDir {
    common::TempDir::new(&format!("signal-{tag}"))
}

#[expect(unsafe_code, reason = "libc::kill on our own child")]
fn send(child: &Child, signal: libc::c_int) {
    // SAFETY: sends a signal to our own child process; no memory is touched.
    let rc = unsafe { libc::kill(child.id() as libc::pid_t, signal) };
    assert_eq!(rc, 0, "signal sent");
}

/// Waits for the child at most `limit`; kills it and fails past that.
fn wait_bounded(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait works").is_some() {
            return child.wait_with_output().expect("output");
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("child did not stop within {limit:?} of the signal");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until `ready` holds (the run is under way), at most 60 s.
fn wait_until(mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run never got going"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A long recorded run of the paper scenario.
fn start_recorded_run(d: &Path) -> (Child, PathBuf, PathBuf, PathBuf) {
    let (rrd, mcap, summary) = (d.join("t.rrd"), d.join("t.mcap"), d.join("t.json"));
    let scenario = format!("{}/scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    let child = common::bin()
        .args([
            "run",
            &scenario,
            "--duration-s",
            "100000",
            "--threads",
            "1",
            "--quiet",
        ])
        .arg("--rrd")
        .arg(&rrd)
        .arg("--mcap")
        .arg(&mcap)
        .arg("--summary")
        .arg(&summary)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary starts");
    // Under way: the MCAP writer has flushed a first chunk (it does every 0.5 s of wall time).
    wait_until(|| std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 10_000));
    std::thread::sleep(Duration::from_millis(500));
    (child, rrd, mcap, summary)
}

/// Every recording finished and readable, the summary written.
fn assert_finished(out: &Output, code: i32, name: &str, rrd: &Path, mcap: &Path, summary: &Path) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{stderr}");
    assert!(
        stderr.contains(&format!("interrupted ({name})")),
        "{stderr}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary).expect("summary written"))
            .expect("summary is JSON");
    let t = s["sim_time_s"].as_f64().unwrap();
    assert!(t > 1.0 && t < 100000.0, "stopped part-way: {t}");
    let bytes = std::fs::read(mcap).unwrap();
    let summary_section = mcap::Summary::read(&bytes)
        .expect("MCAP summary reads")
        .expect("MCAP has its summary section and footer");
    assert!(summary_section.channels.len() > 5);
    let mut topics = std::collections::BTreeMap::<String, usize>::new();
    let mut last = 0;
    for msg in mcap::MessageStream::new(&bytes).expect("valid MCAP") {
        let msg = msg.expect("every message decodes");
        *topics.entry(msg.channel.topic.clone()).or_default() += 1;
        if msg.channel.topic == "/vehicles/0/state" {
            assert!(msg.log_time >= last, "log times monotonic");
            last = msg.log_time;
        }
    }
    assert_eq!(topics.get("/summary"), Some(&1), "{topics:?}");
    assert!(topics["/vehicles/0/state"] > 50);
    let rows = common::decode_rrd(rrd);
    assert!(rows["/world/vehicles/0"] > 50, "{rows:?}");
}

#[test]
fn sigterm_mid_run_finishes_both_recordings_and_the_summary_with_exit_143() {
    let d = dir("term");
    let (child, rrd, mcap, summary) = start_recorded_run(&d);
    send(&child, libc::SIGTERM);
    let out = wait_bounded(child, Duration::from_secs(60));
    assert_finished(&out, 143, "SIGTERM", &rrd, &mcap, &summary);
}

#[test]
fn two_sigints_a_millisecond_apart_still_stop_gracefully() {
    let d = dir("int2");
    let (child, rrd, mcap, summary) = start_recorded_run(&d);
    send(&child, libc::SIGINT);
    std::thread::sleep(Duration::from_millis(1));
    send(&child, libc::SIGINT);
    let out = wait_bounded(child, Duration::from_secs(60));
    assert_finished(&out, 130, "SIGINT", &rrd, &mcap, &summary);
}

#[test]
fn sighup_stops_gracefully_with_exit_129() {
    let d = dir("hup");
    let (child, rrd, mcap, summary) = start_recorded_run(&d);
    send(&child, libc::SIGHUP);
    let out = wait_bounded(child, Duration::from_secs(60));
    assert_finished(&out, 129, "SIGHUP", &rrd, &mcap, &summary);
}

/// The indices of a sweep CSV's rows, checking that every line is complete.
fn rows_of(csv: &str, header: &str) -> Vec<usize> {
    assert!(csv.ends_with('\n'), "the file ends on a complete row");
    let columns = header.split(',').count();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(header));
    lines
        .map(|l| {
            assert_eq!(l.split(',').count(), columns, "complete row: {l}");
            l.split(',').next().unwrap().parse().unwrap()
        })
        .collect()
}

#[test]
fn sigterm_to_a_sweep_keeps_complete_rows_and_resume_finishes_it() {
    let d = dir("sweep");
    let out = d.join("rows.csv");
    let scenario = format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let args = |resume: bool| {
        let mut c = common::bin();
        c.args([
            "sweep", &scenario, "--seeds", "1..60", "--jobs", "2", "--quiet", "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
        if resume {
            c.arg("--resume");
        }
        c
    };
    let child = args(false).spawn().expect("binary starts");
    wait_until(|| std::fs::read_to_string(&out).is_ok_and(|t| t.lines().count() >= 3));
    send(&child, libc::SIGTERM);
    let stopped = wait_bounded(child, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    let header = text.lines().next().unwrap().to_string();
    let first = rows_of(&text, &header);
    assert!(
        !first.is_empty() && first.len() < 60,
        "stopped part-way: {} rows",
        first.len()
    );
    // Every row written is a finished run: status ok and a summary.
    for line in text.lines().skip(1) {
        assert!(line.contains(",ok,"), "{line}");
    }
    // Resume: only the missing indices run; together every index exactly once.
    let resumed = wait_bounded(args(true).spawn().unwrap(), Duration::from_secs(300));
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let mut all = rows_of(&text, &header);
    assert_eq!(
        &all[..first.len()],
        &first[..],
        "earlier rows kept as they were"
    );
    all.sort_unstable();
    assert_eq!(all, (0..60).collect::<Vec<_>>());
}

#[test]
fn resume_cuts_a_torn_last_line_and_refuses_a_foreign_file() {
    let d = dir("torn");
    let out = d.join("rows.csv");
    let scenario = format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let sweep = |extra: &[&str]| {
        common::bin()
            .args([
                "sweep",
                &scenario,
                "--seeds",
                "1..3",
                "--set",
                "sim.duration_s=5.0",
                "--quiet",
                "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(sweep(&[]).status.success());
    let full = std::fs::read_to_string(&out).unwrap();
    // Cut the file in the middle of its last row, as a killed writer could leave it.
    let cut = full.len() - 10;
    std::fs::write(&out, &full[..cut]).unwrap();
    let r = sweep(&["--resume"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let header = full.lines().next().unwrap();
    let mut rows = rows_of(&text, header);
    rows.sort_unstable();
    assert_eq!(rows, vec![0, 1, 2]);
    // A CSV of another sweep (other columns) is refused, exit 2, the file untouched.
    std::fs::write(&out, "index,seed,other\n0,1,x\n").unwrap();
    let r = sweep(&["--resume"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--resume"));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "index,seed,other\n0,1,x\n"
    );
    // --resume to standard output makes no sense.
    let r = common::bin()
        .args(["sweep", &scenario, "--resume", "--out", "-"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
}
