//! The `ocp` command line. Exit codes: 0 success, 1 the solver did not converge, 2 invalid
//! input, 3 internal error.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ocp::driver::{self, Overrides};
use ocp::spec::SchemeSpec;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ocp",
    version,
    about = "Optimal control of human motion by LGR collocation and Ipopt"
)]
struct Cli {
    /// More log output (repeat for more).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// No progress display and no log output except errors.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Scheme {
    /// Legendre-Gauss-Radau (GPOPS-II)
    Lgr,
    /// flipped LGR = Radau IIA (CasADi, Moco)
    FlippedLgr,
}

#[derive(clap::Args)]
struct MeshArgs {
    /// Intervals per phase (overrides the file).
    #[arg(long)]
    intervals: Option<usize>,
    /// Collocation points per interval (overrides the file).
    #[arg(long)]
    points: Option<usize>,
    /// Collocation scheme (overrides the file).
    #[arg(long, value_enum)]
    scheme: Option<Scheme>,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a problem file and write the solution.
    Solve {
        /// The problem file (YAML).
        file: PathBuf,
        /// Output directory (default: results/<problem name>).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Print the summary as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        mesh: MeshArgs,
        /// Ipopt tolerance (overrides the file).
        #[arg(long)]
        tolerance: Option<f64>,
        /// Iteration limit (overrides the file).
        #[arg(long)]
        max_iterations: Option<usize>,
        /// Mesh-refinement tolerance (relative state error per interval; turns refinement on).
        #[arg(long)]
        mesh_tolerance: Option<f64>,
        /// Solve on the initial mesh only.
        #[arg(long)]
        no_refine: bool,
        /// The accuracy check's largest relative deviation of a re-integrated interval
        /// (overrides mesh.accuracy; `inf` turns the check off).
        #[arg(long)]
        accuracy: Option<f64>,
        /// Initial guess from a file: an earlier solution.csv, or a CSV/.sto with a time column.
        #[arg(long)]
        guess: Option<PathBuf>,
        /// Re-simulate the solution forward with its own controls (Radau IIA, rtol 1e-8) and
        /// report the largest state deviation per phase in the summary.
        #[arg(long)]
        verify: bool,
    },
    /// Inspect a model file.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Integrate a problem forward in time: with the controls of an earlier solution or of a
    /// table (`--controls`), or under IFDOC feedback following a motion (`--follow`).
    Simulate(SimulateArgs),
    /// Validate a problem file without solving and print a summary.
    Check {
        /// The problem file (YAML).
        file: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        mesh: MeshArgs,
    },
    /// The inverse path of a model problem: inverse dynamics and IFDO along the guess motion
    /// through its boundary and via postures, or along a recorded motion.
    Inverse {
        /// The problem file (YAML) with a `model:`.
        file: PathBuf,
        /// A recording (.mot/.sto/CSV with a time column and columns named like the model's
        /// coordinates) to use instead of the guess motion (single-phase problems).
        #[arg(long)]
        motion: Option<PathBuf>,
        /// Low-pass cut-off for the recording (Hz).
        #[arg(long, default_value_t = 10.0)]
        cutoff: f64,
        /// Output directory (default: results/<problem name>_inverse).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// (Re)write DIR/report.html from the solution.json an earlier `ocp solve` wrote there,
    /// or, for the directory of `ocp sweep`, the sweep's summary and report.
    Report {
        /// The output directory of a solve.
        dir: PathBuf,
    },
    /// Solve a problem on a grid of settings, in parallel worker processes
    /// (`ocp sweep merge` joins the result directories of shards).
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Sweep(SweepArgs),
    /// One point of a sweep (run by `ocp sweep` in a worker process).
    #[command(hide = true)]
    SweepWorker {
        /// The sweep directory.
        dir: PathBuf,
        /// The point.
        index: usize,
        /// The neighbour whose solution is the guess.
        #[arg(long, requires = "guess")]
        guess_from: Option<usize>,
        /// The neighbour's solution.csv.
        #[arg(long, requires = "guess_from")]
        guess: Option<PathBuf>,
        /// Do not exit when stdin closes.
        #[arg(long)]
        no_watch: bool,
    },
}

#[derive(clap::Args)]
struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// The problem file (YAML).
    #[arg(required = true)]
    file: Option<PathBuf>,
    /// A setting and its values: PATH=VALUES. PATH goes into the problem file (dots for maps,
    /// [k] or a name for list items: phases.down.states.q1.final, phases[0].tf; model.<field>
    /// also reaches into the model file); VALUES is a comma list or start:stop:step
    /// (inclusive), values may end in `deg` (converted to radians). Repeat for a grid.
    #[arg(long = "set", value_name = "PATH=VALUES", required = true)]
    set: Vec<String>,
    /// Pair the --set lists (equal lengths) instead of a Cartesian grid.
    #[arg(long)]
    zip: bool,
    /// Worker processes at once (default: the number of CPUs).
    #[arg(short, long)]
    jobs: Option<usize>,
    /// Continue a sweep in the same directory, skipping finished points.
    #[arg(long)]
    resume: bool,
    /// Solve only the points with index % N == I - 1 (e.g. a Slurm array task).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Start each point from the nearest solved neighbour's solution (primal guess only).
    #[arg(long)]
    warm_start: bool,
    /// Output directory: points/<index>/, summary.csv, summary.json, objective.svg.
    #[arg(short, long, required = true, value_name = "DIR")]
    output: Option<PathBuf>,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the result directories of the shards of one sweep into one summary.
    Merge {
        /// The sweep directories (each with sweep.json and points/).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write summary.csv, summary.json and objective.svg.
        #[arg(short, long, value_name = "DIR")]
        output: PathBuf,
    },
}

enum Failure {
    Input(anyhow::Error),
    Internal(anyhow::Error),
}

fn overrides(mesh: &MeshArgs) -> Overrides {
    Overrides {
        intervals: mesh.intervals,
        points: mesh.points,
        scheme: mesh.scheme.map(|s| match s {
            Scheme::Lgr => SchemeSpec::Lgr,
            Scheme::FlippedLgr => SchemeSpec::FlippedLgr,
        }),
        ..Overrides::default()
    }
}

fn classify(e: driver::Error) -> Failure {
    if e.is_input_error() {
        Failure::Input(e.into())
    } else {
        Failure::Internal(e.into())
    }
}

/// An error found after the problem file was read (building or starting the NLP: a NaN at
/// the initial guess, say) names the problem file first.
fn in_file(file: &std::path::Path, f: Failure) -> Failure {
    match f {
        Failure::Input(e) => Failure::Input(e.context(file.display().to_string())),
        other => other,
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let level = if cli.quiet {
        "error"
    } else {
        ["warn", "info", "debug", "trace"][cli.verbose.min(3) as usize]
    };
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("OCP_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level)),
        )
        .with_writer(std::io::stderr)
        .try_init();
    let _ = ctrlc::set_handler(|| {
        ocp::nlp::interrupt_flag().store(true, std::sync::atomic::Ordering::SeqCst);
    });
    // the environment is input too: a bad OCP_MEMORY_LIMIT is refused before any work
    if let Err(e) = ocp::problem::memory_limit_from_env() {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    match run(&cli) {
        Ok(code) => code,
        Err(Failure::Input(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Internal(e)) => {
            eprintln!("internal error: {e:#}");
            ExitCode::from(3)
        }
    }
}

fn sweep_failure(e: ocp::sweep::SweepError) -> Failure {
    if e.is_input_error() {
        Failure::Input(e.into())
    } else {
        Failure::Internal(e.into())
    }
}

fn run_sweep(cli: &Cli, a: &SweepArgs) -> Result<ExitCode, Failure> {
    use ocp::sweep;
    let summary = if let Some(SweepCommand::Merge { dirs, output }) = &a.command {
        sweep::merge(dirs, output).map_err(sweep_failure)?
    } else {
        let (Some(file), Some(dir)) = (&a.file, &a.output) else {
            return Err(Failure::Input(anyhow::anyhow!(
                "a sweep needs FILE, --set and -o DIR"
            )));
        };
        let settings = a
            .set
            .iter()
            .map(|s| sweep::parse_set(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(sweep_failure)?;
        let shard = a
            .shard
            .as_deref()
            .map(sweep::parse_shard)
            .transpose()
            .map_err(|e| Failure::Input(anyhow::anyhow!(e)))?;
        if a.jobs == Some(0) {
            return Err(Failure::Input(anyhow::anyhow!("-j must be at least 1")));
        }
        let plan = sweep::Plan::new(file, settings, a.zip).map_err(sweep_failure)?;
        sweep::prepare(&plan, dir, a.resume).map_err(sweep_failure)?;
        let opts = sweep::RunOptions {
            jobs: a.jobs.unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            }),
            resume: a.resume,
            shard,
            warm_start: a.warm_start,
            worker: std::env::current_exe()
                .context("locating the ocp executable")
                .map_err(Failure::Internal)?,
            worker_args: Vec::new(),
            progress: !cli.quiet && std::io::stderr().is_terminal(),
        };
        sweep::run(&plan, dir, &opts).map_err(sweep_failure)?
    };
    let out = match &a.command {
        Some(SweepCommand::Merge { output, .. }) => output.clone(),
        None => a.output.clone().unwrap_or_default(),
    };
    if !cli.quiet {
        print_sweep(&summary, &out);
    }
    if summary.interrupted {
        eprintln!(
            "error: interrupted; continue with --resume (points not solved: {})",
            summary
                .points
                .iter()
                .filter(|p| p.status == "missing")
                .count()
        );
        return Ok(ExitCode::from(1));
    }
    if !summary.all_converged() {
        for p in summary.points.iter().filter(|p| !p.converged) {
            eprintln!(
                "error: point {} failed: {} {}",
                p.index, p.status, p.message
            );
        }
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn print_sweep(s: &ocp::sweep::Summary, dir: &std::path::Path) {
    if s.points.len() <= 50 {
        for p in &s.points {
            let set: Vec<String> = p
                .settings
                .iter()
                .map(|(k, v)| format!("{k}={v:.6}"))
                .collect();
            println!(
                "  {:>4}  {}  {:<22} objective {:>16}  {:>4} iterations{}",
                p.index,
                set.join(" "),
                p.status,
                p.objective
                    .map(|o| format!("{o:.10}"))
                    .unwrap_or_else(|| "-".into()),
                p.iterations,
                if p.attempts > 1 {
                    " (retried cold)"
                } else {
                    ""
                }
            );
        }
    }
    println!(
        "{}: {} points{}, {} converged, {} failed or missing ({} solved by this run); summary in {}",
        s.problem,
        s.points.len(),
        s.shard.as_ref().map(|x| format!(" (shard {x})")).unwrap_or_default(),
        s.converged,
        s.failed,
        s.solved_now,
        dir.join("summary.csv").display()
    );
}

/// `ocp check` on a shoulder task file (`shoulder_inverse:`): the task and its model are read
/// and checked as `ocp inverse` reads them, nothing is run.
fn check_task(cli: &Cli, file: &std::path::Path, json: bool) -> Result<ExitCode, Failure> {
    let task = ocp::inverse::shoulder::read_task(file).map_err(|e| Failure::Input(e.into()))?;
    ocp::inverse::shoulder::task_model(file, &task).map_err(|e| Failure::Input(e.into()))?;
    if json {
        let v = serde_json::json!({"task": task.name, "kind": "shoulder_inverse", "valid": true});
        println!("{v}");
    } else if !cli.quiet {
        println!(
            "{}: a valid shoulder inverse task '{}'; run it with `ocp inverse {}`",
            file.display(),
            task.name,
            file.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `ocp inverse` on a shoulder task file (`shoulder_inverse:`).
fn shoulder_inverse(
    cli: &Cli,
    file: &std::path::Path,
    output: Option<&std::path::Path>,
) -> Result<ExitCode, Failure> {
    let task = ocp::inverse::shoulder::read_task(file).map_err(|e| Failure::Input(e.into()))?;
    let model =
        ocp::inverse::shoulder::task_model(file, &task).map_err(|e| Failure::Input(e.into()))?;
    let out = output
        .map(std::path::Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("results").join(&task.name));
    let bar = if cli.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(0).with_style(
            ProgressStyle::with_template("{msg:>14} [{bar:30}] {pos}/{len} frames {elapsed}")
                .expect("template")
                .progress_chars("=> "),
        );
        b.set_draw_target(ProgressDrawTarget::stderr());
        b
    };
    let result =
        ocp::inverse::shoulder::run(&model, &task.shoulder_inverse, |stage, done, total| {
            bar.set_length(total as u64);
            bar.set_message(stage.to_string());
            bar.set_position(done as u64);
        });
    bar.finish_and_clear();
    let result = match result {
        Ok(r) => r,
        // bad settings are input; a numerical failure at a frame is a run that did not converge
        Err(e @ ocp::inverse::shoulder::ShoulderInverseError::Settings(_)) => {
            return Err(Failure::Input(anyhow::anyhow!("{}: {e}", file.display())))
        }
        Err(e) => {
            eprintln!("error: {}: {e}", file.display());
            return Ok(ExitCode::from(1));
        }
    };
    let summary = result
        .write(&task.name, &out)
        .map_err(|e| Failure::Internal(anyhow::anyhow!("writing {}: {e}", out.display())))?;
    if !cli.quiet {
        println!("{}", serde_json::to_string_pretty(&summary).expect("json"));
        println!("written to {} (report.html)", out.display());
    }
    if let Some((t, what)) = &summary.first_unconverged {
        eprintln!(
            "error: the load sharing did not converge at {} of {} frames (first at t = {t} s: \
             {what}); their last iterates are in the output",
            summary.unconverged_frames, summary.frames
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn run(cli: &Cli) -> Result<ExitCode, Failure> {
    match &cli.command {
        Command::Inverse {
            file,
            motion,
            cutoff,
            output,
        } => {
            if ocp::inverse::shoulder::is_task(file) {
                return shoulder_inverse(cli, file, output.as_deref());
            }
            let (_, problem) = driver::load(file, &Overrides::default()).map_err(classify)?;
            if !problem.phases.iter().any(|p| p.musculoskeletal().is_some()) {
                return Err(Failure::Input(anyhow::anyhow!(
                    "{}: `ocp inverse` needs a problem with a `model:`",
                    file.display()
                )));
            }
            let dir = output.clone().unwrap_or_else(|| {
                PathBuf::from("results").join(format!("{}_inverse", problem.name))
            });
            let summary = match motion {
                None => driver::write_inverse(&problem, &dir).map_err(classify)?,
                Some(m) => {
                    driver::write_inverse_recorded(&problem, m, *cutoff, &dir).map_err(classify)?
                }
            };
            if !cli.quiet {
                println!("{}", serde_json::to_string_pretty(&summary).expect("json"));
                println!("written to {}", dir.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Simulate(a) => simulate(cli, a),
        Command::Model(ModelCommand::Show {
            file,
            posture,
            output,
            reduce,
        }) => model_show(file, posture.as_deref(), output.as_deref(), reduce),
        Command::Model(ModelCommand::Import {
            file,
            output,
            reduce,
        }) => model_import(file, output, reduce, cli.quiet),
        Command::Report { dir } if dir.join(ocp::sweep::SWEEP_FILE).exists() => {
            // a sweep directory: rebuild its summary and report from the points
            ocp::sweep::merge(std::slice::from_ref(dir), dir).map_err(|e| {
                if e.is_input_error() {
                    Failure::Input(e.into())
                } else {
                    Failure::Internal(e.into())
                }
            })?;
            if !cli.quiet {
                println!("{}", dir.join("report.html").display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Report { dir } => {
            let sol = ocp::solution::Solution::read(dir)
                .with_context(|| format!("{} holds no solution of `ocp solve`", dir.display()))
                .map_err(Failure::Input)?;
            let path = ocp::report::write(&sol, dir)
                .with_context(|| format!("writing the report into {}", dir.display()))
                .map_err(Failure::Internal)?;
            if !cli.quiet {
                println!("{}", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Sweep(a) => run_sweep(cli, a),
        Command::SweepWorker {
            dir,
            index,
            guess_from,
            guess,
            no_watch,
        } => {
            let g = guess_from.zip(guess.clone());
            match ocp::sweep::worker_main(dir, *index, g, !*no_watch).map_err(sweep_failure)? {
                None => Ok(ExitCode::from(130)),
                Some(r) if r.converged => Ok(ExitCode::SUCCESS),
                Some(_) => Ok(ExitCode::from(1)),
            }
        }
        Command::Check { file, json, .. } if ocp::inverse::shoulder::is_task(file) => {
            check_task(cli, file, *json)
        }
        Command::Check { file, json, mesh } => {
            let (_, problem) = driver::load(file, &overrides(mesh)).map_err(classify)?;
            let summary = driver::check(&problem).map_err(|e| in_file(file, classify(e)))?;
            if *json {
                println!("{}", serde_json::to_string_pretty(&summary).expect("json"));
            } else {
                print_check(&summary);
            }
            if !cli.quiet {
                for w in summary["warnings"].as_array().into_iter().flatten() {
                    eprintln!("warning: {}", w.as_str().unwrap_or_default());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Solve {
            file,
            output,
            json,
            mesh,
            tolerance,
            max_iterations,
            mesh_tolerance,
            no_refine,
            accuracy,
            guess,
            verify,
        } => {
            let o = Overrides {
                tolerance: *tolerance,
                max_iterations: *max_iterations,
                mesh_tolerance: *mesh_tolerance,
                no_refine: *no_refine,
                accuracy: *accuracy,
                guess: guess.clone(),
                ..overrides(mesh)
            };
            let t = std::time::Instant::now();
            let (_, problem) = driver::load(file, &o).map_err(classify)?;
            let load_s = t.elapsed().as_secs_f64();
            let bar = if cli.quiet || !std::io::stderr().is_terminal() {
                ProgressBar::hidden()
            } else {
                let b = ProgressBar::new_spinner().with_style(
                    ProgressStyle::with_template("{spinner} {elapsed:>4} {msg}").expect("template"),
                );
                b.set_draw_target(ProgressDrawTarget::stderr());
                b.set_message(format!("{}: setting up", problem.name));
                b
            };
            let name = problem.name.clone();
            let mut observer = |mesh: usize, i: &ocp::nlp::IterInfo| {
                bar.set_message(format!(
                    "{name}: mesh {mesh}  iteration {:>4}  objective {:>14.7e}  inf_pr {:>8.1e}  inf_du {:>8.1e}{}",
                    i.iteration,
                    i.objective,
                    i.inf_pr,
                    i.inf_du,
                    if i.restoration { "  (restoration)" } else { "" }
                ));
                bar.tick();
                true
            };
            // the output directory, locked for the whole run before any work is done
            let dir = output
                .clone()
                .unwrap_or_else(|| PathBuf::from("results").join(&problem.name));
            let _lock = ocp::io::lock_dir(&dir).map_err(|e| Failure::Input(e.into()))?;
            let (_, mut sol) = driver::solve(&problem, Some(&mut observer))
                .map_err(|e| in_file(file, classify(e)))?;
            bar.finish_and_clear();
            sol.timing_s.setup += load_s;
            sol.timing_s.total += load_s;
            if *verify {
                let o = ocp::simulate::model::verify_options();
                match ocp::simulate::model::verify(&problem, &sol, &o) {
                    Ok(v) => sol.verification = Some(v),
                    Err(e) => tracing::warn!("--verify: the re-simulation failed: {e}"),
                }
            }
            if let Err(e) = ocp::report::write_solution(&sol, &dir) {
                return Err(rescue(&sol, &dir, e));
            }
            if *json {
                println!(
                    "{}",
                    serde_json::to_string(&sol.summary_json()).expect("json")
                );
            } else if !cli.quiet {
                print_solution(&sol, &dir);
            }
            if !cli.quiet {
                for w in &sol.warnings {
                    eprintln!("warning: {w}");
                }
            }
            if !sol.status.is_success() {
                eprintln!(
                    "error: {}: {} ({}); the last iterate was written to {}",
                    problem.name,
                    sol.message,
                    sol.status,
                    dir.display()
                );
                return Ok(ExitCode::from(1));
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// A solution that could not be written into `dir` (a full disk, a file in the way): written
/// into a fresh directory under the system's temporary directory instead, so the solve is not
/// lost; the error says where it went. Exit 2: the output place is the user's to fix.
fn rescue(
    sol: &ocp::solution::Solution,
    dir: &std::path::Path,
    e: ocp::solution::SolutionError,
) -> Failure {
    let name: String = sol
        .problem
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let fallback = std::env::temp_dir().join(format!("ocp-rescue-{name}-{}", std::process::id()));
    let outcome = match ocp::report::write_solution(sol, &fallback) {
        Ok(()) => format!("the solution was written to {} instead", fallback.display()),
        Err(e2) => format!("it could not be written elsewhere either ({e2})"),
    };
    Failure::Input(anyhow::anyhow!(
        "{e}; {} holds no summary.json of this run; {outcome}",
        dir.display()
    ))
}

/// `ocp model ...`.
#[derive(Subcommand, Debug)]
enum ModelCommand {
    /// Lengths, moment arms, closed-chain residuals and landmarks of a model at a posture.
    Show {
        /// The model file.
        file: PathBuf,
        /// Posture: CSV with rows `coordinate,angle_deg` (default: the DAS3 passive
        /// equilibrium for the shoulder, zeros for a planar model); for an OpenSim model
        /// (`.osim`) rows `coordinate,value` (degrees, metres for translations; default: the
        /// coordinates' default values).
        #[arg(long)]
        posture: Option<PathBuf>,
        /// Also write moment_arms.csv and landmarks.csv into this directory.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// OpenSim models: a smaller model first.
        #[command(flatten)]
        reduce: ReduceArgs,
    },
    /// Write an OpenSim model (`.osim`) as a model file of ours (YAML, the 3-D form), which
    /// loads back to the same model (`model: {file: X.yaml}`, `ocp model show X.yaml`).
    Import {
        /// The OpenSim model.
        file: PathBuf,
        /// The model file to write.
        #[arg(short, long)]
        output: PathBuf,
        /// A smaller model first.
        #[command(flatten)]
        reduce: ReduceArgs,
    },
}

/// How `ocp model show` makes a small model of an OpenSim one.
#[derive(clap::Args, Debug, Default)]
struct ReduceArgs {
    /// Lock the coordinates whose joint axes leave the sagittal plane (at their defaults).
    #[arg(long)]
    sagittal: bool,
    /// Lock a coordinate: NAME=VALUE (degrees; metres for translations). Repeatable.
    #[arg(long, value_name = "NAME=VALUE")]
    lock: Vec<String>,
    /// Keep only the muscles matching this name (`*` wildcards). Repeatable.
    #[arg(long, value_name = "PATTERN")]
    muscles: Vec<String>,
    /// Re-root the tree at this body, welded to the floor where the default posture puts it.
    #[arg(long, value_name = "BODY")]
    root: Option<String>,
    /// A coordinate equal to another: FOLLOWER=LEADER. Repeatable.
    #[arg(long, value_name = "FOLLOWER=LEADER")]
    follow: Vec<String>,
}

impl ReduceArgs {
    fn any(&self) -> bool {
        self.sagittal
            || !self.lock.is_empty()
            || !self.muscles.is_empty()
            || !self.follow.is_empty()
    }

    /// The OpenSim model, re-rooted when `--root` says so.
    fn load(&self, file: &std::path::Path) -> Result<ocp::biomech::osim::OsimModel, Failure> {
        let m = ocp::biomech::osim::load_osim(file).map_err(|e| Failure::Input(e.into()))?;
        let Some(root) = &self.root else {
            return Ok(m);
        };
        if m.skeleton.body(root).is_none() {
            let names = m.skeleton.bodies.iter().map(|(b, _)| b.as_str());
            let hint = ocp::spec::nearest(root, names)
                .map(|n| format!("; did you mean `{n}`?"))
                .unwrap_or_default();
            return Err(Failure::Input(anyhow::anyhow!(
                "--root {root}: the model has no body {root}{hint}"
            )));
        }
        ocp::biomech::osim::load_osim_rooted(file, Some(root)).map_err(|e| Failure::Input(e.into()))
    }

    /// The reduction, with lock values in the model's units.
    fn reduction(
        &self,
        m: &ocp::biomech::osim::OsimModel,
    ) -> Result<ocp::biomech::osim::reduce::Reduction, String> {
        let mut lock = Vec::new();
        for l in &self.lock {
            let (name, value) = l
                .split_once('=')
                .ok_or_else(|| format!("--lock {l}: write NAME=VALUE"))?;
            let v: f64 = value
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| format!("--lock {l}: `{value}` is not a finite number"))?;
            let c = m
                .skeleton
                .coordinates
                .iter()
                .find(|c| c.name == name.trim())
                .ok_or_else(|| format!("--lock {l}: the model has no coordinate {name}"))?;
            let v = match c.motion_type {
                ocp::biomech::osim::MotionType::Translational => v,
                _ => v.to_radians(),
            };
            lock.push((c.name.clone(), v));
        }
        Ok(ocp::biomech::osim::reduce::Reduction {
            lock,
            sagittal: self.sagittal,
            muscles: (!self.muscles.is_empty()).then(|| self.muscles.clone()),
            follow: self
                .follow
                .iter()
                .map(|f| {
                    f.split_once('=')
                        .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
                        .ok_or_else(|| format!("--follow {f}: write FOLLOWER=LEADER"))
                })
                .collect::<Result<_, _>>()?,
        })
    }
}

fn model_show(
    file: &std::path::Path,
    posture: Option<&std::path::Path>,
    output: Option<&std::path::Path>,
    reduce: &ReduceArgs,
) -> Result<ExitCode, Failure> {
    let input = |e: String| Failure::Input(anyhow::anyhow!(e));
    if file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("osim"))
    {
        let mut m = reduce.load(file)?;
        if reduce.any() {
            m = m
                .reduced(&reduce.reduction(&m).map_err(input)?)
                .map_err(input)?;
        }
        let q = match posture {
            Some(p) => m.read_posture(p).map_err(|e| Failure::Input(e.into()))?,
            None => m.default_posture(),
        };
        for w in &m.warnings {
            eprintln!("warning: {}: {w}", file.display());
        }
        let json = m
            .show(&q, output)
            .with_context(|| "writing the tables")
            .map_err(Failure::Internal)?;
        println!("{}", serde_json::to_string_pretty(&json).expect("json"));
        return Ok(ExitCode::SUCCESS);
    }
    if reduce.any() {
        return Err(input(
            "--sagittal, --lock and --muscles are for OpenSim models (.osim)".to_string(),
        ));
    }
    let m = ocp::biomech::load(file, &Default::default()).map_err(|e| Failure::Input(e.into()))?;
    let json = match m {
        ocp::biomech::AnyModel::Shoulder(s) => {
            let q = match posture {
                Some(p) => s.read_posture(p).map_err(|e| Failure::Input(e.into()))?,
                None => ocp::biomech::shoulder::das3_equilibrium(),
            };
            s.show(&q, output)
                .with_context(|| "writing the tables")
                .map_err(Failure::Internal)?
        }
        ocp::biomech::AnyModel::Musculoskeletal(m) => {
            if posture.is_some() {
                return Err(Failure::Input(anyhow::anyhow!(
                    "--posture is for the shoulder model; a planar model is shown at q = 0"
                )));
            }
            let q = vec![0.0; m.ndof()];
            let paths = m.muscle_paths(&q, &q);
            serde_json::json!({
                "model": m.name,
                "muscles": m.muscles.iter().zip(&paths).map(|(mu, p)| serde_json::json!({
                    "muscle": mu.name,
                    "length_m": p.length,
                    "moment_arms_m": m.coordinates.iter().zip(&p.moment_arms).map(|(c, r)| (c.name.clone(), *r)).collect::<std::collections::BTreeMap<_, _>>(),
                })).collect::<Vec<_>>(),
            })
        }
    };
    println!("{}", serde_json::to_string_pretty(&json).expect("json"));
    Ok(ExitCode::SUCCESS)
}

/// `ocp model import`: the OpenSim model (reduced as asked) as a model file of ours, checked
/// to load back to the same model before it is written (atomically).
fn model_import(
    file: &std::path::Path,
    output: &std::path::Path,
    reduce: &ReduceArgs,
    quiet: bool,
) -> Result<ExitCode, Failure> {
    let input = |e: String| Failure::Input(anyhow::anyhow!(e));
    if !file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("osim"))
    {
        return Err(input(format!(
            "{}: `ocp model import` reads OpenSim models (.osim)",
            file.display()
        )));
    }
    let mut m = reduce.load(file)?;
    let mut header = format!(
        "ocp model file (3-D form), written by `ocp model import` from {}",
        file.display()
    );
    if let Some(root) = &reduce.root {
        header.push_str(&format!(
            "
re-rooted: --root {root}"
        ));
    }
    if reduce.any() {
        m = m
            .reduced(&reduce.reduction(&m).map_err(input)?)
            .map_err(input)?;
        let mut how = Vec::new();
        if reduce.sagittal {
            how.push("--sagittal".to_string());
        }
        how.extend(reduce.lock.iter().map(|l| format!("--lock {l}")));
        how.extend(reduce.muscles.iter().map(|p| format!("--muscles '{p}'")));
        how.extend(reduce.follow.iter().map(|f| format!("--follow {f}")));
        header.push_str(&format!("\nreduced: {}", how.join(" ")));
    }
    header.push_str(&format!(
        "\nOpenSim model `{}`; muscles as De Groote 2016 muscles with a rigid tendon; \
         coupled coordinates follow their couplers (path_coordinates)",
        m.name
    ));
    for w in &m.warnings {
        eprintln!("warning: {}: {w}", file.display());
        header.push_str(&format!("\nnot imported: {w}"));
    }
    let (model, text) = m.model_file(&header).map_err(input)?;
    let back = ocp::biomech::load_model_str(&text, output, &Default::default())
        .map_err(|e| Failure::Internal(anyhow::anyhow!("the written model does not load: {e}")))?;
    if back != model {
        return Err(Failure::Internal(anyhow::anyhow!(
            "the written model does not load back to the same model"
        )));
    }
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(Failure::Input)?;
    }
    ocp::io::atomic_write(output, text.as_bytes())
        .with_context(|| format!("writing {}", output.display()))
        .map_err(Failure::Input)?;
    if !quiet {
        println!(
            "wrote {}: model `{}` from {}, {} coordinates, {} path coordinates, {} bodies, \
             {} muscles, {} wrap objects",
            output.display(),
            model.name,
            file.display(),
            model.coordinates.len(),
            model.path_coordinates.len(),
            model.multibody.bodies.len(),
            model.muscles.len(),
            model.wrap_objects.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `ocp simulate`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("drive").required(true).args(["controls", "follow"])))]
struct SimulateArgs {
    /// The problem file (YAML).
    file: PathBuf,
    /// Controls: the output directory of an earlier `ocp solve` (its solution.json: each phase
    /// starts from the collocation state and is compared with it), or a CSV/.sto/.mot table
    /// with a time column and one column per control (linearly interpolated).
    #[arg(long)]
    controls: Option<PathBuf>,
    /// IFDOC: follow a motion under feedback: the output directory of an earlier `ocp solve`,
    /// or a recording with one column per coordinate.
    #[arg(long)]
    follow: Option<PathBuf>,
    /// Integrator.
    #[arg(long, value_enum, default_value_t = ocp::simulate::Method::Rk45)]
    method: ocp::simulate::Method,
    /// Step (fixed-step methods) or first step (adaptive), s.
    #[arg(long, default_value_t = 1e-3)]
    step: f64,
    /// Keep the step fixed also for rk45 and radau.
    #[arg(long)]
    fixed_step: bool,
    /// Relative tolerance (adaptive methods).
    #[arg(long, default_value_t = 1e-8)]
    rtol: f64,
    /// Absolute tolerance (adaptive methods).
    #[arg(long, default_value_t = 1e-10)]
    atol: f64,
    /// IFDOC control step (s).
    #[arg(long, default_value_t = 0.0025)]
    control_step: f64,
    /// IFDOC feedback natural frequency (rad/s): Kp = ω², Kd = 2ω.
    #[arg(long, default_value_t = 20.0)]
    omega: f64,
    /// Low-pass cut-off for a recording followed by IFDOC (Hz).
    #[arg(long, default_value_t = 10.0)]
    cutoff: f64,
    /// Points per phase written for table controls.
    #[arg(long, default_value_t = 200)]
    outputs: usize,
    /// Output directory (default: results/<problem name>_simulation).
    #[arg(short, long)]
    output: Option<PathBuf>,
}

fn simulate(cli: &Cli, a: &SimulateArgs) -> Result<ExitCode, Failure> {
    let (_, problem) = driver::load(&a.file, &Overrides::default()).map_err(classify)?;
    let request = ocp::simulate::request::Request {
        controls: a.controls.clone(),
        follow: a.follow.clone(),
        options: ocp::simulate::Options {
            method: a.method,
            step: a.step,
            adaptive: !a.fixed_step,
            rtol: a.rtol,
            atol: a.atol,
            ..Default::default()
        },
        ifdoc: ocp::simulate::model::IfdocSettings {
            step: a.control_step,
            omega: a.omega,
            ..Default::default()
        },
        cutoff: a.cutoff,
        outputs: a.outputs,
    };
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("{}_simulation", problem.name)));
    let summary = ocp::simulate::request::run(&problem, &request, &dir).map_err(|e| match e {
        ocp::simulate::SimError::Input(m) => Failure::Input(anyhow::anyhow!(m)),
        e @ ocp::simulate::SimError::Write { .. } => Failure::Internal(e.into()),
        e => Failure::Internal(anyhow::anyhow!("simulation failed: {e}")),
    })?;
    if !cli.quiet {
        println!("{}", serde_json::to_string_pretty(&summary).expect("json"));
        println!("written to {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn print_check(s: &serde_json::Value) {
    println!("{}: valid", s["problem"].as_str().unwrap_or(""));
    for ph in s["phases"].as_array().into_iter().flatten() {
        println!(
            "  phase {}: states {}, controls {}, {} path constraints, {} integrals, mesh {} intervals",
            ph["name"].as_str().unwrap_or(""),
            ph["states"],
            ph["controls"],
            ph["path_constraints"],
            ph["integrals"],
            ph["intervals"]
        );
    }
    println!(
        "  parameters {}, events {}, linkage {}",
        s["parameters"], s["events"], s["linkage"]
    );
    let n = &s["nlp"];
    println!(
        "  NLP: {} variables, {} constraints, {} Jacobian and {} Hessian nonzeros",
        n["variables"], n["constraints"], n["jacobian_nonzeros"], n["hessian_nonzeros"]
    );
}

fn print_solution(sol: &ocp::solution::Solution, dir: &std::path::Path) {
    println!(
        "{}: {} after {} iterations: objective {:.10}",
        sol.problem, sol.status, sol.iterations, sol.objective
    );
    if let Some(r) = &sol.reference {
        println!(
            "  reference {:.10}: relative error {:.2e} ({})",
            r.objective,
            r.error_rel,
            if r.ok {
                "within tolerance"
            } else {
                "OUTSIDE tolerance"
            }
        );
    }
    for c in &sol.costs {
        println!(
            "  {:<20} weight {:<10} value {:.8e}",
            c.name, c.weight, c.value
        );
    }
    for p in &sol.parameters {
        println!("  parameter {} = {:.8}", p.0, p.1);
    }
    if sol.mesh_history.len() > 1 || sol.mesh_history.iter().any(|m| m.max_error.is_some()) {
        for m in &sol.mesh_history {
            println!(
                "  mesh {}: {:?} intervals, {:?} points, max error {}, {} Ipopt iterations, {:.3} s",
                m.iteration,
                m.intervals,
                m.points,
                m.max_error.map(|e| format!("{e:.2e}")).unwrap_or_else(|| "-".into()),
                m.ipopt_iterations,
                m.time_s
            );
        }
    }
    println!(
        "  NLP {} variables, {} constraints; time {:.3} s (callbacks {:.3} s, Ipopt {:.3} s)",
        sol.nlp.variables,
        sol.nlp.constraints,
        sol.timing_s.total,
        sol.timing_s.callbacks,
        sol.timing_s.ipopt
    );
    println!("  written to {}", dir.display());
}
