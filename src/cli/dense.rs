//! `quadswarm bench --dense`: the dense-swarm suite (circle swaps, random transitions,
//! formation crossings) as one Markdown table.

use std::process::ExitCode;

use quadswarm::dense_bench::{DenseRow, dense_case, dense_table};
use quadswarm::generate::{self, BenchCommon};

/// What the dense suite flies.
#[derive(clap::Args, Debug, Clone)]
pub struct DenseArgs {
    /// Run the dense-swarm suite instead of the speed cases.
    #[arg(long)]
    pub dense: bool,
    /// Circle-swap sizes.
    #[arg(long, value_delimiter = ',', default_value = "8,16,32,64,128")]
    pub swap: Vec<usize>,
    /// Random-transition sizes (starts ~3 m apart, starts and goals ≥ 2.5 m apart).
    #[arg(long, value_delimiter = ',', default_value = "30,100")]
    pub transitions: Vec<usize>,
    /// Vehicles per formation of the 90° and 45° crossings (0: none).
    #[arg(long, default_value_t = 25)]
    pub crossing: usize,
    /// Cruise speeds [m/s].
    #[arg(long, value_delimiter = ',', default_value = "1.0,1.5")]
    pub speeds: Vec<f64>,
    /// Start jitters of the swap [deg].
    #[arg(long, value_delimiter = ',', default_value = "0,3")]
    pub jitter_deg: Vec<f64>,
    /// Seeds of the random transitions (and of the jitter).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub seeds: Vec<u64>,
    /// constraint or penalty.
    #[arg(long, default_value = "constraint")]
    pub avoidance: String,
}

fn run_case(
    rows: &mut Vec<DenseRow>,
    case: String,
    g: &generate::Generated,
    threads: Option<usize>,
) -> Result<(), String> {
    eprintln!("{case} ...");
    let (row, _) = dense_case(&case, g, threads).map_err(|e| e.to_string())?;
    rows.push(row);
    Ok(())
}

/// The suite's ranges: speeds in (0, 20] m/s, sizes 2..=10000, jitter in [0, 30] degrees.
fn check_ranges(a: &DenseArgs) -> Result<(), String> {
    if let Some(v) = a
        .speeds
        .iter()
        .find(|v| !(v.is_finite() && **v > 0.0 && **v <= 20.0))
    {
        return Err(format!("--speeds must be in (0, 20], got {v}"));
    }
    if let Some(n) = a
        .swap
        .iter()
        .chain(&a.transitions)
        .find(|n| **n < 2 || **n > 10_000)
    {
        return Err(format!(
            "--swap / --transitions sizes must be between 2 and 10000, got {n}"
        ));
    }
    if let Some(j) = a.jitter_deg.iter().find(|j| !(0.0..=30.0).contains(*j)) {
        return Err(format!("--jitter-deg must be in [0, 30], got {j}"));
    }
    Ok(())
}

/// Runs the suite and prints the table.
pub fn dense(a: &DenseArgs, threads: Option<usize>) -> ExitCode {
    let avoidance = match super::generate::parse_avoidance(&a.avoidance) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if let Err(e) = check_ranges(a) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    let mut rows = Vec::new();
    let mut go = || -> Result<(), String> {
        for &speed in &a.speeds {
            let c = |seed| BenchCommon {
                speed_mps: speed,
                avoidance,
                seed,
                ..BenchCommon::default()
            };
            for &n in &a.swap {
                for &j in &a.jitter_deg {
                    let seed = a.seeds.first().copied().unwrap_or(1);
                    let g = generate::circle_swap(n, generate::swap_radius(n, 3.0), j, &c(seed));
                    run_case(
                        &mut rows,
                        format!("swap, {speed} m/s, jitter {j}°"),
                        &g,
                        threads,
                    )?;
                }
            }
            for &n in &a.transitions {
                for &seed in &a.seeds {
                    let side = generate::transition_box(n, 3.0);
                    let Some(g) = generate::random_transitions(n, side, 2.5, &c(seed)) else {
                        return Err(format!("cannot place {n} transitions in {side:.1} m"));
                    };
                    run_case(
                        &mut rows,
                        format!("transitions, {speed} m/s, seed {seed}"),
                        &g,
                        threads,
                    )?;
                }
            }
            if a.crossing > 0 {
                for angle in [90.0, 45.0] {
                    let g = generate::crossing(a.crossing, angle, 60.0, &c(1));
                    run_case(
                        &mut rows,
                        format!("crossing {angle}°, {speed} m/s"),
                        &g,
                        threads,
                    )?;
                }
            }
        }
        Ok(())
    };
    if let Err(e) = go() {
        eprintln!("error: {e}");
        return ExitCode::from(1);
    }
    print!("{}", dense_table(&rows));
    ExitCode::SUCCESS
}
