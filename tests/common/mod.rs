//! Shared helpers for the integration tests.
#![allow(dead_code, reason = "each test file uses a different subset")]

use quadswarm::prelude::*;

/// SplitMix64: a tiny seeded generator, so the tests need no extra crate. `next` is uniform
/// in [0, 1).
pub struct Rng(pub u64);

impl Rng {
    /// The next number in [0, 1).
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// The file names of every ready scenario in `scenarios/`, sorted.
pub fn ready_scenarios() -> Vec<String> {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut names: Vec<String> = std::fs::read_dir(format!("{root}/scenarios"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    names
}

/// Parses and validates a scenario written inline.
pub fn scenario(toml: &str) -> ValidScenario {
    Scenario::from_toml(toml)
        .expect("test scenario parses")
        .validate()
        .expect("test scenario validates")
}

/// Loads a scenario file of the repository.
pub fn scenario_file(name: &str) -> ValidScenario {
    let path = format!("{}/scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path)
        .expect("scenario file parses")
        .validate()
        .expect("scenario file validates")
}

/// Runs a scenario to its end and returns the summary.
pub fn run(v: &ValidScenario) -> Summary {
    let mut sim = Simulation::new(v, &SimOptions::default()).expect("simulation builds");
    sim.run(None, |_, _| {});
    sim.summary()
}

/// The path of the built `quadswarm` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_quadswarm"))
}

/// Runs `quadswarm run scenarios/<scenario>` with a thread count and a duration and returns
/// its JSON summary without the wall-clock fields (which legitimately differ between runs).
pub fn summary_without_timing(
    scenario: &str,
    threads: usize,
    duration_s: f64,
) -> serde_json::Value {
    let path = format!("{}/scenarios/{scenario}", env!("CARGO_MANIFEST_DIR"));
    let out = bin()
        .args([
            "run",
            &path,
            "--quiet",
            "--summary",
            "-",
            "--threads",
            &threads.to_string(),
            "--duration-s",
            &duration_s.to_string(),
        ])
        .output()
        .expect("binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("summary is JSON");
    strip_timing(&mut v);
    v
}

/// Removes the measured timings (wall clock, solve times) from a summary's JSON.
pub fn strip_timing(v: &mut serde_json::Value) {
    if let Some(map) = v.as_object_mut() {
        map.retain(|k, _| {
            !(k.starts_with("wall_time")
                || k == "real_time_factor"
                || k.ends_with("time_us")
                || k == "total_time_s")
        });
        for (_, child) in map.iter_mut() {
            strip_timing(child);
        }
    }
}

/// Rows per entity path in a stream of rerun messages (every chunk decoded).
pub fn chunks_of(
    msgs: impl IntoIterator<Item = rerun::log::LogMsg>,
) -> std::collections::BTreeMap<String, usize> {
    let mut rows = std::collections::BTreeMap::new();
    for msg in msgs {
        if let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg {
            let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).expect("chunk decodes");
            *rows.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
        }
    }
    rows
}

/// Decodes a whole .rrd file through rerun's own decoder (every message must decode) and
/// counts rows per entity path.
pub fn decode_rrd(path: &std::path::Path) -> std::collections::BTreeMap<String, usize> {
    let file = std::fs::File::open(path).expect("rrd exists");
    let decoder =
        rerun::external::re_log_encoding::DecoderApp::decode_eager(std::io::BufReader::new(file))
            .expect("rrd decodes");
    chunks_of(decoder.map(|m| m.expect("message decodes")))
}

/// A folder of its own under the system's temp dir (`quadswarm-{tag}-{pid}-{k}`, k counting
/// the guards of this process, so tests running side by side never share one), removed
/// when the guard goes out of scope, so a run of the suite leaves nothing behind (the
/// recordings of the signal tests alone were ~170 MB a run). When the test fails, the
/// folder stays for a look, and its path is printed.
pub struct TempDir(std::path::PathBuf);

impl TempDir {
    /// Makes the folder (emptied first, if an earlier process of the same id left it).
    pub fn new(tag: &str) -> Self {
        static MADE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let k = MADE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let name = format!("quadswarm-{tag}-{}-{k}", std::process::id());
        let dir = std::env::temp_dir().join(name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl std::ops::Deref for TempDir {
    type Target = std::path::Path;

    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept for a look: {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
