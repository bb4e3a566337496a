//! `quadswarm generate`: writes the dense benchmarks' scenario files
//! (`quadswarm::generate`), and the options `bench --dense` shares with it.

use std::path::PathBuf;
use std::process::ExitCode;

use quadswarm::generate::{self, BenchCommon, Generated};
use quadswarm::mpc::planner::Avoidance;

/// Options every benchmark shares.
#[derive(clap::Args, Debug, Clone)]
pub struct CommonArgs {
    /// Cruise speed of every reference [m/s].
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub speed_mps: f64,
    /// Avoidance formulation: constraint or penalty.
    #[arg(long, default_value = "constraint")]
    pub avoidance: String,
    /// Seed (start jitter, random starts and goals).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl CommonArgs {
    /// Checked settings.
    pub fn common(&self) -> Result<BenchCommon, String> {
        if !(self.speed_mps.is_finite() && self.speed_mps > 0.0 && self.speed_mps <= 20.0) {
            return Err(format!(
                "--speed-mps must be in (0, 20], got {}",
                self.speed_mps
            ));
        }
        Ok(BenchCommon {
            speed_mps: self.speed_mps,
            avoidance: parse_avoidance(&self.avoidance)?,
            seed: self.seed,
            ..BenchCommon::default()
        })
    }
}

/// `constraint` or `penalty`.
pub fn parse_avoidance(s: &str) -> Result<Avoidance, String> {
    match s {
        "constraint" => Ok(Avoidance::Constraint),
        "penalty" => Ok(Avoidance::Penalty),
        other => Err(format!(
            "--avoidance must be constraint or penalty, got {other:?}"
        )),
    }
}

/// Which benchmark to write.
#[derive(clap::Subcommand, Debug)]
pub enum Benchmark {
    /// Antipodal circle swap: N vehicles on a circle, each to the opposite point.
    Swap {
        /// Vehicles.
        #[arg(long)]
        vehicles: usize,
        /// Distance between neighbours on the circle [m] (sets the radius).
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
        spacing_m: f64,
        /// Each start turned by up to this much, seeded [deg].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        jitter_deg: f64,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Random point-to-point transitions in a box.
    Transitions {
        /// Vehicles.
        #[arg(long)]
        vehicles: usize,
        /// Mean horizontal spacing of the starts (sets the box side) [m].
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
        spacing_m: f64,
        /// Least distance between two starts and between two goals [m].
        #[arg(long, default_value_t = 2.5, allow_negative_numbers = true)]
        min_separation_m: f64,
        #[command(flatten)]
        common: CommonArgs,
    },
    /// Two grid formations crossing at an angle.
    Crossing {
        /// Vehicles per formation.
        #[arg(long, default_value_t = 25)]
        per_formation: usize,
        /// Angle between the two paths [deg].
        #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
        angle_deg: f64,
        /// Length of each path [m].
        #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
        length_m: f64,
        #[command(flatten)]
        common: CommonArgs,
    },
}

fn positive(name: &str, v: f64, max: f64) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(v)
    } else {
        Err(format!("--{name} must be in (0, {max}], got {v}"))
    }
}

fn count(name: &str, n: usize, min: usize) -> Result<usize, String> {
    if (min..=10_000).contains(&n) {
        Ok(n)
    } else {
        Err(format!("--{name} must be between {min} and 10000, got {n}"))
    }
}

/// Builds the scenario a benchmark describes.
pub fn build(b: &Benchmark) -> Result<Generated, String> {
    match b {
        Benchmark::Swap {
            vehicles,
            spacing_m,
            jitter_deg,
            common,
        } => {
            let n = count("vehicles", *vehicles, 2)?;
            let spacing = positive("spacing-m", *spacing_m, 100.0)?;
            if !(jitter_deg.is_finite() && (0.0..=30.0).contains(jitter_deg)) {
                return Err(format!("--jitter-deg must be in [0, 30], got {jitter_deg}"));
            }
            let r = generate::swap_radius(n, spacing);
            Ok(generate::circle_swap(n, r, *jitter_deg, &common.common()?))
        }
        Benchmark::Transitions {
            vehicles,
            spacing_m,
            min_separation_m,
            common,
        } => {
            let n = count("vehicles", *vehicles, 1)?;
            let spacing = positive("spacing-m", *spacing_m, 100.0)?;
            let sep = positive("min-separation-m", *min_separation_m, 100.0)?;
            let side = generate::transition_box(n, spacing);
            generate::random_transitions(n, side, sep, &common.common()?).ok_or_else(|| {
                format!(
                    "--min-separation-m {sep} is too large for {n} vehicles at --spacing-m {spacing} (box {side:.1} m)"
                )
            })
        }
        Benchmark::Crossing {
            per_formation,
            angle_deg,
            length_m,
            common,
        } => {
            let n = count("per-formation", *per_formation, 1)?;
            let angle = positive("angle-deg", *angle_deg, 180.0)?;
            let length = positive("length-m", *length_m, 10_000.0)?;
            Ok(generate::crossing(n, angle, length, &common.common()?))
        }
    }
}

/// `quadswarm generate BENCHMARK ... [--out FILE]`.
#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    #[command(subcommand)]
    benchmark: Benchmark,
    /// Where to write the scenario ("-": standard output).
    #[arg(long, global = true, default_value = "-")]
    out: PathBuf,
}

/// Runs the generate command.
pub fn generate(a: GenerateArgs) -> ExitCode {
    let g = match build(&a.benchmark) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if a.out.as_os_str() == "-" {
        print!("{}", g.toml);
        return ExitCode::SUCCESS;
    }
    match std::fs::write(&a.out, &g.toml) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: cannot write {}: {e}", a.out.display());
            ExitCode::from(1)
        }
    }
}
