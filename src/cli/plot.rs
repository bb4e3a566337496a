//! `quadswarm plot`: the figures from an MCAP recording, or the sweep summary from its CSV.

use std::path::PathBuf;
use std::process::ExitCode;

use super::error::bad_input;

/// Arguments of `plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// The recording (.mcap) or sweep table (.csv).
    recording: PathBuf,
    /// Folder for the figures (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Figure size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1280x800")]
    figure_size: String,
    /// PNG only.
    #[arg(long)]
    no_svg: bool,
}

/// Draws what `a.recording` holds.
pub fn plot(a: PlotArgs) -> ExitCode {
    draw(a.recording, a.out, a.figure_size, a.no_svg)
}

/// `quadswarm plot`: the figures from an MCAP recording.
#[cfg(all(feature = "figures", feature = "mcap"))]
fn draw(recording: PathBuf, out: PathBuf, size: String, no_svg: bool) -> ExitCode {
    use quadswarm::figures;
    let size = match figures::parse_size(&size) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    let mut head = [0u8; 16];
    let n = match std::fs::File::open(&recording).and_then(|mut f| {
        use std::io::Read;
        f.read(&mut head)
    }) {
        Ok(n) => n,
        Err(e) => return bad_input(format!("{}: cannot read: {e}", recording.display())),
    };
    if let Err(e) = std::fs::create_dir_all(&out) {
        return bad_input(format!(
            "--out {}: cannot create the folder: {e}",
            out.display()
        ));
    }
    let opts = figures::FigureOptions { size, svg: !no_svg };
    if figures::looks_like_sweep(&head[..n]) {
        return plot_sweep(&recording, &out, &opts);
    }
    let read = match figures::read_mcap(&recording) {
        Ok(r) => r,
        Err(e) => return bad_input(e),
    };
    if let Some(why) = &read.truncated {
        eprintln!(
            "warning: {}: {why}; plotting what was read",
            recording.display()
        );
    }
    written(figures::render(&read.data, &out, &opts))
}

/// `quadswarm plot results.csv`: the sweep summary.
#[cfg(all(feature = "figures", feature = "mcap"))]
fn plot_sweep(
    csv: &std::path::Path,
    out: &std::path::Path,
    opts: &quadswarm::figures::FigureOptions,
) -> ExitCode {
    use quadswarm::figures;
    let text = match std::fs::read_to_string(csv) {
        Ok(t) => t,
        Err(e) => return bad_input(format!("{}: cannot read: {e}", csv.display())),
    };
    let table = match figures::parse_sweep(&text) {
        Ok(t) => t,
        Err(e) => return bad_input(format!("{}: {e}", csv.display())),
    };
    if table.cut_last_row {
        eprintln!(
            "warning: {}: the last line is cut short (a sweep still running?); left out",
            csv.display()
        );
    }
    let name = csv
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().to_string());
    written(figures::render_sweep(&table, &name, out, opts))
}

/// Prints the files written, or the error (exit 1).
#[cfg(all(feature = "figures", feature = "mcap"))]
fn written(r: Result<Vec<PathBuf>, quadswarm::figures::FigureError>) -> ExitCode {
    match r {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(not(all(feature = "figures", feature = "mcap")))]
fn draw(_: PathBuf, _: PathBuf, _: String, _: bool) -> ExitCode {
    bad_input("this build has no `plot` (built without the `figures` and `mcap` features)")
}
