//! Figures: the paper scenario's figures are valid PNGs of the asked size with something
//! drawn on them, `plot` from the MCAP file draws the same pixels as the live run, the
//! deterministic figures repeat exactly, a cut-off recording still plots, and bad input
//! exits 2 naming what is wrong.

mod common;

use std::path::Path;

use glam::DVec3;
use quadswarm::figures::{self, Figure, FigureData, FigureOptions, SolveSample, VehicleSample};
use quadswarm::mpc::planner::PlanOutcome;
use quadswarm::recording::{FormationInfo, RunContext};

const SIZE: (u32, u32) = (1000, 640);

fn temp(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("fig-{name}"))
}

fn paper() -> String {
    format!("{}/scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"))
}

/// Decodes a PNG: (width, height, RGB bytes).
fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().expect("size known")];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: bad PNG data: {e}", path.display()));
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Checks a figure pair: the PNG has the size and real content, the SVG is an SVG of the
/// size with text in it.
fn check_figure(dir: &Path, fig: Figure, size: (u32, u32)) {
    let png = dir.join(format!("{}.png", fig.stem()));
    let (w, h, rgb) = decode(&png);
    assert_eq!((w, h), size, "{}", png.display());
    let pixels = rgb.len() / 3;
    let inked = rgb.chunks(3).filter(|p| p != &[255, 255, 255]).count();
    let coloured = rgb
        .chunks(3)
        .filter(|p| p[0].abs_diff(p[1]) > 40 || p[1].abs_diff(p[2]) > 40)
        .count();
    assert!(
        inked * 50 > pixels,
        "{}: only {inked} of {pixels} pixels drawn",
        png.display()
    );
    assert!(
        coloured * 500 > pixels,
        "{}: hardly any coloured pixels ({coloured}): no data lines?",
        png.display()
    );
    let svg = std::fs::read_to_string(dir.join(format!("{}.svg", fig.stem()))).unwrap();
    assert!(svg.starts_with("<svg"), "{} svg", fig.stem());
    assert!(
        svg.contains(&format!("width=\"{}\"", size.0)),
        "{} svg",
        fig.stem()
    );
    assert!(svg.contains("<text"), "{} svg has text", fig.stem());
}

fn run_with_figures(dir: &Path, mcap: Option<&Path>, threads: &str) {
    let mut cmd = common::bin();
    cmd.args(["run", &paper(), "--quiet", "--threads", threads])
        .args(["--figure-size", "1000x640", "--figures"])
        .arg(dir);
    if let Some(m) = mcap {
        cmd.arg("--mcap").arg(m);
    }
    let out = cmd.output().expect("binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn paper_figures_are_valid_and_plot_from_mcap_draws_the_same() {
    let root = temp("paper");
    let (live, replay, again) = (root.join("live"), root.join("replay"), root.join("again"));
    let mcap = root.join("paper.mcap");
    run_with_figures(&live, Some(&mcap), "2");
    for fig in Figure::ALL {
        check_figure(&live, fig, SIZE);
    }
    // The SVGs carry the axis titles with their units.
    let top = std::fs::read_to_string(live.join("fig3_trajectories_top.svg")).unwrap();
    assert!(
        top.contains("x (east) [m]") && top.contains("l_D = 4 m"),
        "labels"
    );
    let dist = std::fs::read_to_string(live.join("fig5_distances.svg")).unwrap();
    assert!(
        dist.contains("2 d_M = 1 m") && dist.contains("l_M = 2 m"),
        "levels"
    );

    let out = common::bin()
        .arg("plot")
        .arg(&mcap)
        .args(["--figure-size", "1000x640", "--out"])
        .arg(&replay)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let listed = String::from_utf8_lossy(&out.stdout);
    assert_eq!(listed.lines().count(), 2 * Figure::ALL.len(), "{listed}");
    for fig in Figure::ALL {
        let name = format!("{}.png", fig.stem());
        assert!(
            std::fs::read(live.join(&name)).unwrap() == std::fs::read(replay.join(&name)).unwrap(),
            "{name}: plot from MCAP differs from the live run's figure"
        );
    }

    // Same scenario, other thread count: every figure but the wall-clock one is identical.
    run_with_figures(&again, None, "1");
    for fig in Figure::ALL.into_iter().filter(|f| !f.is_timing()) {
        let name = format!("{}.png", fig.stem());
        assert!(
            std::fs::read(live.join(&name)).unwrap() == std::fs::read(again.join(&name)).unwrap(),
            "{name}: differs between runs"
        );
    }

    // A recording cut off mid-file (a killed run) still plots, with a warning.
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = root.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = common::bin()
        .arg("plot")
        .arg(&cut)
        .arg("--no-svg")
        .arg("--out")
        .arg(root.join("cut"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("ends early"), "{stderr}");
    let (w, h, _) = decode(&root.join("cut").join("fig3_trajectories_top.png"));
    assert_eq!((w, h), (1280, 800), "default size");
    assert!(!root.join("cut").join("fig3_trajectories_top.svg").exists());
}

#[test]
fn bad_plot_and_figure_options_exit_2_naming_the_value() {
    let root = temp("bad");
    let not_mcap = root.join("not.mcap");
    std::fs::write(&not_mcap, "hello").unwrap();
    let a_file = root.join("file");
    std::fs::write(&a_file, "x").unwrap();
    let missing = root.join("missing.mcap");
    let p = paper();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "plot".into(),
                missing.display().to_string(),
                "--out".into(),
                root.display().to_string(),
            ],
            "missing.mcap",
        ),
        (
            vec![
                "plot".into(),
                not_mcap.display().to_string(),
                "--out".into(),
                root.display().to_string(),
            ],
            "not an MCAP file",
        ),
        (
            vec![
                "plot".into(),
                not_mcap.display().to_string(),
                "--out".into(),
                root.display().to_string(),
                "--figure-size".into(),
                "10x10".into(),
            ],
            "--figure-size",
        ),
        (
            vec![
                "run".into(),
                p.clone(),
                "--figures".into(),
                root.display().to_string(),
                "--figure-size".into(),
                "wide".into(),
            ],
            "\"wide\"",
        ),
        (
            vec![
                "run".into(),
                p.clone(),
                "--figures".into(),
                a_file.join("sub").display().to_string(),
            ],
            "--figures",
        ),
        (
            vec![
                "plot".into(),
                not_mcap.display().to_string(),
                "--out".into(),
                a_file.join("sub").display().to_string(),
            ],
            "--out",
        ),
    ];
    for (args, needle) in cases {
        let out = common::bin().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// Twelve vehicles in two formations (the many-vehicle drawings), a leader hand-over, no
/// obstacles and no solves (the empty panels), drawn through the library, on one thread or
/// on several.
#[test]
fn many_vehicles_leader_change_and_empty_panels_draw() {
    let ctx = RunContext {
        name: "synthetic".into(),
        obstacles: vec![],
        obstacle_min_m: 2.0,
        obstacle_danger_m: 4.0,
        vehicle_min_m: 0.5,
        vehicle_danger_m: 1.25,
        formations: (0..2)
            .map(|f| FormationInfo {
                offsets_m: (0..6)
                    .map(|s| DVec3::new(-(s as f64), f as f64 * 3.0, 0.0))
                    .collect(),
                path_m: vec![DVec3::ZERO, DVec3::new(20.0, 0.0, 2.0)],
            })
            .collect(),
    };
    let mut d = FigureData::new(ctx);
    for k in 0..200 {
        let t = k as f64 * 0.1;
        d.begin_sample(t);
        for id in 0..12u32 {
            let (f, s) = (id / 6, id % 6);
            // Vehicle 0 is lost at t = 10 s; vehicle 1 leads formation 0 from then on.
            if id == 0 && t >= 10.0 {
                continue;
            }
            let slot = if f == 0 && t >= 10.0 { s - 1 } else { s };
            d.push_vehicle(VehicleSample {
                id,
                formation: f,
                slot,
                slot_offset: DVec3::new(-(slot as f64), 0.0, 0.0),
                position: DVec3::new(
                    t - s as f64,
                    f as f64 * 3.0 + (t + id as f64).sin() * 0.1,
                    2.0,
                ),
                attitude: DVec3::new(0.01 * t.sin(), 0.02 * t.cos(), 0.0),
            });
            d.set_setpoint(
                id,
                DVec3::new(0.01 * t.sin(), 0.02, 0.0),
                DVec3::new(t, 0.0, 2.0),
            );
        }
    }
    d.finish();
    assert_eq!(d.vehicles.len(), 12);
    assert!(
        d.vehicles[0].position[150].x.is_nan(),
        "gone vehicle is NaN"
    );
    let leaders = figures::derive::leaders(&d);
    assert_eq!(leaders[0][50], 0);
    assert_eq!(leaders[0][150], 1, "hand-over followed");
    let dir = temp("many");
    let files = figures::render(
        &d,
        &dir,
        &FigureOptions {
            size: (800, 500),
            svg: false,
        },
    )
    .unwrap();
    assert_eq!(files.len(), Figure::ALL.len());
    for f in &files {
        assert_eq!(decode(f).0, 800);
    }
    // With solves, the histogram shows each kind.
    for (k, o) in [
        PlanOutcome::ClosedForm,
        PlanOutcome::Solved,
        PlanOutcome::Brake,
    ]
    .into_iter()
    .enumerate()
    {
        d.push_solve(SolveSample {
            t_s: k as f64,
            vehicle: 1,
            time_us: 10.0 * (k + 1) as f64,
            outcome: o,
        });
    }
    let opts = FigureOptions {
        size: (800, 500),
        svg: true,
    };
    figures::render(&d, &dir, &opts).unwrap();
    // Drawn on one thread or on several, the files are the same, byte for byte.
    let dir1 = temp("many-one-thread");
    let one = figures::render_on(&d, &dir1, &opts, 1).unwrap();
    let three = figures::render_on(&d, &dir, &opts, 3).unwrap();
    assert_eq!(one.len(), 2 * Figure::ALL.len());
    for (a, b) in one.iter().zip(&three) {
        assert_eq!(a.file_name(), b.file_name());
        let (a_bytes, b_bytes) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
        assert!(a_bytes == b_bytes, "{} differs", b.display());
    }
}

/// After a leader is lost the slots' offsets move; the figures' formation error follows them
/// and stays within what the run's own metric measured (which samples every tick).
#[test]
fn formation_error_follows_a_leader_hand_over() {
    let v = common::scenario_file("leader_loss.toml");
    let dir = temp("handover");
    let mut sim = quadswarm::prelude::Simulation::new(&v, &Default::default()).unwrap();
    let mcap = dir.join("run.mcap");
    sim.record(&quadswarm::recording::RecordOptions {
        figures: Some(dir.to_path_buf()),
        mcap: Some(mcap.clone()),
        ..Default::default()
    })
    .unwrap();
    sim.run(None, |_, _| {});
    let d = sim.figure_data().expect("figures recorded");
    let leaders = figures::derive::leaders(&d);
    let errors = figures::derive::formation_errors(&d, &leaders);
    let max = errors
        .iter()
        .flat_map(|e| e.1.iter().copied())
        .filter(|e| e.is_finite())
        .fold(0.0, f64::max);
    let (summary, errs) = sim.finish();
    assert!(errs.is_empty(), "{errs:?}");
    let m = summary.formation_error_max_m;
    // The metric samples at the attitude ticks (tick % 5 == 0), the figures at the record
    // ticks ((tick + 1) % 10 == 0): different instants, so the figure's maximum may exceed
    // the metric's by what the error changes in a few milliseconds.
    assert!(
        max <= m + 0.01 && max > 0.95 * m,
        "figure max {max} vs metric {m}"
    );
    let n = d.times.len();
    assert!(
        leaders[0][0] != leaders[0][n - 1],
        "the leader changed during the run"
    );
    assert!(dir.join("formation_error.png").exists());
    // The hand-over is marked on the time plots, and the MCAP file gives the same data,
    // events included.
    let labels: Vec<&str> = d.events.iter().map(|e| e.label.as_str()).collect();
    assert!(labels.contains(&"leader_failover"), "{labels:?}");
    let read = figures::read_mcap(&mcap).expect("recording reads");
    assert!(read.truncated.is_none());
    assert_eq!(read.data.events, d.events);
    assert_eq!(read.data.times, d.times);
    assert_eq!(read.data.solves, d.solves);
    assert_eq!(read.data.vehicles.len(), d.vehicles.len());
    // Values compare as numbers, NaN (the lost vehicle's padding) equal to itself; protobuf
    // leaves zeros out, so -0.0 reads back as 0.0 (equal as numbers, drawn the same).
    let same_f = |x: f64, y: f64| x == y || (x.is_nan() && y.is_nan());
    let same_v = |x: &[DVec3], y: &[DVec3]| {
        x.len() == y.len()
            && x.iter()
                .zip(y)
                .all(|(p, q)| same_f(p.x, q.x) && same_f(p.y, q.y) && same_f(p.z, q.z))
    };
    for (a, b) in read.data.vehicles.iter().zip(&d.vehicles) {
        assert_eq!(a.id, b.id);
        assert_eq!(a.formation, b.formation, "vehicle {}", a.id);
        assert_eq!(a.slot, b.slot, "vehicle {}", a.id);
        assert!(same_v(&a.slot_offset, &b.slot_offset), "vehicle {}", a.id);
        assert!(same_v(&a.position, &b.position), "vehicle {}", a.id);
        assert!(same_v(&a.attitude, &b.attitude), "vehicle {}", a.id);
        assert!(
            same_v(&a.attitude_setpoint, &b.attitude_setpoint),
            "vehicle {}",
            a.id
        );
        assert!(same_v(&a.reference, &b.reference), "vehicle {}", a.id);
    }
}
