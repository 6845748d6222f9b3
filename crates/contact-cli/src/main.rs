//! `contactid`: command-line front of contact-core.

mod error;
#[cfg(test)]
mod estimate_tests;
mod eval;
mod eval_planar;
mod eval_tracking;
mod fleet;
mod inspect;
mod reliability_plot;
mod simulate;
mod soft_hard;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;
use std::time::Duration;

use clap::{Parser, Subcommand};
use contact_core::Method;
use contact_core::evaluation::Family;
use contact_logs::episodes;
use contact_logs::estimate::{self, EstimateArgs, core_names};
use contact_logs::output_files::{self, Output};
use contact_logs::progress::Progress;
use contact_logs::robot_files::{self, SensorNoise, UrdfReading};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use error::Error;

#[derive(Parser)]
#[command(
    name = "contactid",
    version,
    about = "Where a robot is touched and how hard, from its joint torques",
    after_help = "Examples:\n  contactid simulate --duration 60 -o sim.mcap\n  contactid estimate sim.mcap -o estimates.mcap --summary episodes.csv\n  contactid inspect estimates.mcap\n  contactid robot assets/iiwa\n  contactid eval --cases 1000"
)]
struct Cli {
    /// Replace outputs that exist already (never a file the command reads), and partial files left by a
    /// killed run. Without it such a run is refused before it starts, and no file changes.
    #[arg(long, global = true)]
    force: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Accuracy and timing on simulated contacts (thesis §4.4 protocol: |F| = 100 N inside the friction cone,
    /// Table 4.8 noise, ground truth on the full-resolution mesh).
    ///
    /// Example: contactid eval --cases 1000 --links 3,4,5,6,7
    /// Example: contactid eval --planar --cases 10000
    Eval {
        /// URDF the estimator uses (default: bundled iiwa 14 with 2k-triangle meshes).
        #[arg(long)]
        robot: Option<PathBuf>,
        /// URDF the ground truth is sampled on (default: bundled full-resolution iiwa 14).
        #[arg(long)]
        truth: Option<PathBuf>,
        #[command(flatten)]
        urdf: UrdfReading,
        #[command(flatten)]
        noise: SensorNoise,
        /// The planar estimator of chapter 3 instead, on the planar iiwa of Fig. 3.7: Tables 3.8 and 3.7
        /// (noise σ = 0, 0.1, 0.5, 1.0, 2.0 N·m, |F| = 100 N in the --friction cone, links 3–4, no history),
        /// ours beside the thesis's.
        #[arg(long, conflicts_with_all = ["robot", "truth", "package_paths", "tip_link", "torque_sigma", "links", "families", "methods", "noise_free", "reliability"])]
        planar: bool,
        /// Number of simulated contacts [default: 1000; with --planar 10000 per noise level].
        #[arg(long)]
        cases: Option<usize>,
        /// Links to touch, 1-based.
        #[arg(long, value_delimiter = ',', default_values_t = [3, 4, 5, 6, 7])]
        links: Vec<usize>,
        /// Families of cases, in turn: random (F in the cone), normal (F along the normal), through-axis (F
        /// aimed at the touched link's axis), stretched (q2 = q4 = q6 = 0).
        #[arg(long, value_delimiter = ',', value_parser = Family::from_str, default_values = ["random", "normal", "through-axis", "stretched"])]
        families: Vec<Family>,
        /// Methods to compare; approach1 is the brute force (every face centre of the k-range, ~10–50× slower).
        #[arg(long, value_delimiter = ',', default_values = ["conventional", "enhanced", "approach1"], value_parser = core_names::<Method>(Method::ALL.map(Method::as_str)))]
        methods: Vec<Method>,
        /// Turn off the torque noise.
        #[arg(long)]
        noise_free: bool,
        /// Friction coefficient of the cone the true forces are drawn from (the estimator keeps its μ = 0.6;
        /// with --planar it takes this one).
        #[arg(long, default_value_t = 0.5)]
        friction: f64,
        /// Friction coefficient μ of the estimator's cone (with --planar the estimator takes --friction).
        #[arg(long, default_value_t = 0.6, conflicts_with = "planar")]
        estimator_friction: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Write the reliability diagram of the candidates' probabilities to this PNG file.
        #[arg(long)]
        reliability: Option<PathBuf>,
        /// Write the table as Markdown to this file as well.
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Write the table as CSV (one row per method and link) to this file as well.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// The contact tracker on pushes that hold their point on a link for their life while the arm swings
    /// (or holds still): the tracked contact's link and errors per sample from 0.3 s after each onset, next
    /// to the single-sample selection.
    ///
    /// Example: contactid eval-tracking --contacts 20 --seeds 1,2,3
    EvalTracking {
        /// URDF the estimator uses (default: bundled iiwa 14 with 2k-triangle meshes).
        #[arg(long)]
        robot: Option<PathBuf>,
        /// URDF the ground truth is sampled on (default: bundled full-resolution iiwa 14).
        #[arg(long)]
        truth: Option<PathBuf>,
        #[command(flatten)]
        urdf: UrdfReading,
        /// Links to push, 1-based.
        #[arg(long, value_delimiter = ',', default_values_t = [3, 4, 5, 6, 7])]
        links: Vec<usize>,
        /// Pushes per link and seed.
        #[arg(long, default_value_t = 20)]
        contacts: usize,
        #[arg(long, value_delimiter = ',', default_values_t = [1, 2, 3])]
        seeds: Vec<u64>,
        /// Life of each push [s], its 0.1 s ramps included (default 1 s; 1.5 s with --two-contacts).
        #[arg(long)]
        duration: Option<f64>,
        /// The arm holds its pose (the push is then fixed in the link frame too).
        #[arg(long)]
        still: bool,
        /// Two contacts (Algorithm 16 with tracking): a second push on another of the links joins at 0.5 s
        /// while the first's force stays fixed on its link; both are scored from 0.3 s after it joins.
        #[arg(long)]
        two_contacts: bool,
        /// Turn off the torque noise.
        #[arg(long)]
        noise_free: bool,
        /// Run the single-sample search on every N-th call only while the tracker explains the contact (as
        /// for estimate).
        #[arg(long, default_value_t = 1)]
        search_every: usize,
    },
    /// The Soft/Hard network's accuracy and confusion matrix on held-out simulated contacts: the iiwa 14
    /// in closed loop, soft (1–10 kN/m) and hard (100–500 kN/m) contacts pressing the arm or in its way.
    ///
    /// Example: contactid eval-soft-hard --episodes 4000
    EvalSoftHard {
        /// The network file (default: the bundled iiwa network for the torques evaluated, compiled in
        /// from assets/iiwa/soft_hard_network.txt or, with --observer-gain, soft_hard_network_observer.txt).
        #[arg(long)]
        network: Option<PathBuf>,
        #[arg(long, default_value_t = 4000)]
        episodes: u64,
        /// Seed of the first episode (training used seeds below 1 000 000).
        #[arg(long, default_value_t = 1_000_000)]
        first_seed: u64,
        /// Windows from the momentum observer of this gain [1/s] instead of the joint torque sensors.
        #[arg(long)]
        observer_gain: Option<f64>,
    },
    /// What MCAP files hold: channels, schemas, message counts, time range. A damaged file is reported up to
    /// the byte where it breaks, and the command exits non-zero.
    ///
    /// Example: contactid inspect log.mcap
    Inspect {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// One JSON object per file, on one line (summary, channels with log-time ranges, damage).
        #[arg(long)]
        json: bool,
        /// With --json: every sensor_msgs/msg/JointState message, decoded.
        #[arg(long, requires = "json")]
        joint_states: bool,
    },
    /// A simulated log: joint states and external torques (the sensors' noise: --torque-sigma, Table 4.8
    /// for the iiwa) of the moving arm with contact episodes, and their truth on /contact/truth.
    ///
    /// Scenarios: random (contacts of 0.5–3 s on links 3–7, 1–3 s apart), track (one contact on link 6
    /// throughout), singular-crossing (link 5 held while q4 swings through 0), multi (the random episodes,
    /// each joined by a second contact on another link).
    #[command(
        after_help = "Examples:\n  contactid simulate --scenario random --duration 60 --rate 1000 -o sim.mcap\n  contactid simulate --scenario multi --duration 3600 --seed 7 -o hour.mcap"
    )]
    Simulate {
        /// URDF, or a folder holding exactly one (default: the bundled full-resolution iiwa 14).
        #[arg(long)]
        robot: Option<PathBuf>,
        #[command(flatten)]
        urdf: UrdfReading,
        #[command(flatten)]
        noise: SensorNoise,
        #[arg(long, value_enum, default_value_t = simulate::Scenario::Random)]
        scenario: simulate::Scenario,
        /// Links the episodes of random, push, grasp, slide and multi touch, 1-based.
        #[arg(long, value_delimiter = ',', default_values_t = [3, 4, 5, 6, 7])]
        links: Vec<usize>,
        /// The arm in closed loop: joint impedance control tracking the trajectory, spring–damper
        /// contacts (soft 1–10 kN/m or hard 100–300 kN/m), rigid-body dynamics; /joint_states holds the raw
        /// measurements (position, velocity, measured motor torque in effort) for --torque-source observer,
        /// /external_torque the true τ_ext with Table 4.8 noise, as a torque-sensing arm reports it.
        #[arg(long)]
        dynamics: bool,
        /// Body inertias for --dynamics replacing the URDF's (a URDF fragment, as for estimate).
        #[arg(long)]
        inertias: Option<PathBuf>,
        /// With --dynamics: hard contacts are obstacles the moving arm runs into (a wall tangent to the
        /// link surface at a point the arm drives into it), not imposed indentations.
        #[arg(long)]
        obstacles: bool,
        /// The arm holds its pose (push, grasp and slide alike; with --dynamics the controller holds it).
        #[arg(long)]
        still: bool,
        /// Friction coefficient μ of the cone the simulated forces stay in (1.17).
        #[arg(long, default_value_t = simulate::FRICTION)]
        friction: f64,
        /// Log length [s].
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Samples per second.
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The MCAP file to write (written as OUT.mcap.partial and renamed when complete).
        #[arg(short, long)]
        output: PathBuf,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Contact estimates over MCAP logs: joint states and external torques (sensor_msgs/msg/JointState,
    /// CDR or JSON) paired by log time and joint name, estimated with history (reset whenever no contact
    /// is felt), in parallel across files and across the contact episodes of a file. Written: /contact/estimate
    /// (JSON: kind, selection, candidate points, the sizes of segment and face sets), /contact/wrench (geometry_msgs/msg/WrenchStamped,
    /// CDR: F and p × F in the base frame), /tf (the link frames) and /contact/scene (foxglove.SceneUpdate JSON: force arrow,
    /// candidates), with the input channels if asked, and the episode table (the --summary columns but the
    /// file) as the metadata record contactid.episodes. Reports what was read, paired, estimated and skipped,
    /// the contact episodes, and the accuracy against /contact/truth when the log has it. A damaged input
    /// keeps what was read before the damage and exits non-zero.
    #[command(
        after_help = "Examples:\n  contactid estimate sim.mcap -o estimates.mcap\n  contactid estimate day/*.mcap -o estimates/ --summary episodes.csv\n  contactid estimate robot.mcap -o out.mcap --robot my_arm/ --joint-topic /arm/joint_states \\\n      --torque-topic /arm/external_torque --copy-inputs\n  contactid estimate raw.mcap -o out.mcap --torque-source observer --observer-gain 50"
    )]
    Estimate {
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        #[command(flatten)]
        args: EstimateArgs,
        /// Write the contact episodes (start, end, link, peak force, kind) of every file as CSV.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// No progress bar and no report on standard output (errors still go to standard error).
        #[arg(short, long)]
        quiet: bool,
    },
    /// Contact estimates over many logs on Ray (`contactid.fleet`, Python: pip install 'contactid[fleet]'):
    /// one task per log on a local Ray or the cluster --ray-address (or RAY_ADDRESS) names, each output as
    /// `estimate` writes it, the episodes of every log in DIR/episodes.parquet. Runs `python3 -m
    /// contactid.fleet` ($CONTACTID_PYTHON to choose the interpreter); `contactid fleet --help` lists its
    /// options, the options of `estimate` following the inputs.
    #[command(
        disable_help_flag = true,
        after_help = "Examples:\n  contactid fleet 'day-*/*.mcap' -o estimates/\n  contactid fleet 's3://cell-3/2026-12/*.mcap' -o /shared/estimates --ray-address head:6379 --torque-source observer"
    )]
    Fleet {
        /// IN… -o DIR [--ray-address ADDR] [--cpus-per-log N] [estimate options…]
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        arguments: Vec<OsString>,
    },
    /// What a robot model holds: joints, limits, links, touchable triangles, excluded internal faces and the
    /// patches the χ²-thick set is grown over.
    ///
    /// Example: contactid robot assets/iiwa/iiwa14.urdf
    Robot {
        /// A URDF, or a folder holding exactly one.
        target: PathBuf,
        #[command(flatten)]
        urdf: UrdfReading,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = remove_partials_on_signal() {
        eprintln!("contactid: {e}");
        return ExitCode::FAILURE;
    }
    let force = cli.force;
    let result = match cli.command {
        Command::Eval {
            planar: true,
            cases,
            friction,
            seed,
            markdown,
            csv,
            ..
        } => output_files::check_outputs(
            &[contact_core::assets::iiwa14_2k_urdf().as_path()],
            &[
                ("--markdown", markdown.as_deref()),
                ("--csv", csv.as_deref()),
            ]
            .into_iter()
            .filter_map(|(option, path)| Some(Output::file(option, path?)))
            .collect::<Vec<_>>(),
            force,
        )
        .map_err(Error::from)
        .and_then(|()| {
            eval_planar::run(&eval_planar::Options {
                cases: cases.unwrap_or(10_000),
                friction,
                seed,
                markdown,
                csv,
                force,
            })
        }),
        Command::Eval {
            planar: false,
            robot,
            truth,
            urdf,
            noise,
            cases,
            links,
            families,
            methods,
            noise_free,
            friction,
            estimator_friction,
            seed,
            reliability,
            markdown,
            csv,
        } => output_files::check_outputs(
            &[robot.as_deref(), truth.as_deref()]
                .into_iter()
                .flatten()
                .collect::<Vec<_>>(),
            &[
                ("--markdown", markdown.as_deref()),
                ("--csv", csv.as_deref()),
                ("--reliability", reliability.as_deref()),
            ]
            .into_iter()
            .filter_map(|(option, path)| Some(Output::file(option, path?)))
            .collect::<Vec<_>>(),
            force,
        )
        .map_err(Error::from)
        .and_then(|()| {
            eval::run(&eval::Options {
                robot,
                truth,
                model_options: urdf.options(),
                torque_sigma: noise.torque_sigma,
                cases: cases.unwrap_or(1000),
                links,
                families,
                methods,
                noise_free,
                friction,
                estimator_friction,
                seed,
                markdown,
                csv,
                reliability,
                force,
            })
        }),
        Command::EvalTracking {
            robot,
            truth,
            urdf,
            links,
            contacts,
            seeds,
            duration,
            still,
            two_contacts,
            noise_free,
            search_every,
        } => eval_tracking::run(&eval_tracking::Options {
            robot,
            truth,
            model_options: urdf.options(),
            links,
            contacts,
            seeds,
            duration,
            still,
            two_contacts,
            noise_free,
            search_every,
        }),
        Command::EvalSoftHard {
            network,
            episodes,
            first_seed,
            observer_gain,
        } => soft_hard::run(&soft_hard::Options {
            network,
            episodes,
            first_seed,
            observer_gain,
        })
        .map(|report| print!("{report}")),
        Command::Inspect {
            files,
            json,
            joint_states,
        } => {
            let mut failed = Vec::new();
            for file in &files {
                let report = if json {
                    inspect::inspect_json(file, joint_states)
                } else {
                    inspect::inspect(file)
                };
                match report {
                    Ok(report) => print!("{report}"),
                    Err(e) => failed.push(e),
                }
            }
            if failed.is_empty() {
                Ok(())
            } else {
                Err(Error::Several(failed))
            }
        }
        Command::Estimate {
            inputs,
            args,
            summary,
            quiet,
        } => args
            .outputs(&inputs)
            .map_err(Error::from)
            .and_then(|outputs| {
                let read: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
                let mut written = args.written(&outputs);
                written.extend(summary.as_deref().map(|s| Output::file("--summary", s)));
                let (model, options) = args.prepare(&read, &written, force)?;
                if inputs.len() > 1 {
                    std::fs::create_dir_all(&args.output).map_err(|source| {
                        contact_logs::Error::Write {
                            path: args.output.clone(),
                            source,
                        }
                    })?;
                }
                let progress = progress_bar(quiet, "samples estimated");
                let results =
                    estimate::run_all(&model, &options, &inputs, &outputs, &Bar(&progress));
                progress.finish_and_clear();
                report_estimates(&inputs, results, summary.as_deref(), quiet, force)
            }),
        Command::Fleet { arguments } => return fleet::forward(&arguments, force),
        Command::Robot { target, urdf } => {
            inspect::robot(&target, &urdf.options()).map(|report| print!("{report}"))
        }
        Command::Simulate {
            robot,
            urdf,
            noise,
            scenario,
            links,
            dynamics,
            inertias,
            obstacles,
            still,
            friction,
            duration,
            rate,
            seed,
            output,
            quiet,
        } => {
            let options = simulate::Options {
                torque_sigma: noise.torque_sigma,
                scenario,
                duration,
                rate,
                seed,
                links,
                dynamics,
                obstacles,
                still,
                friction,
                force,
            };
            let read: Vec<&Path> = [&robot, &inertias]
                .into_iter()
                .flatten()
                .map(PathBuf::as_path)
                .collect();
            output_files::check_outputs(&read, &[Output::file("-o", &output)], force)
                .and_then(|()| robot_files::load_robot(robot.as_deref(), &urdf.options()))
                .and_then(|model| robot_files::with_inertias(model, inertias.as_deref()))
                .map_err(Error::from)
                .and_then(|model| {
                    let progress = progress_bar(quiet, "samples simulated");
                    let samples = simulate::run(&model, &options, &output, &progress);
                    progress.finish_and_clear();
                    samples
                })
                .map(|samples| println!("{}: {samples} samples", output.display()))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("contactid: {e}");
            ExitCode::FAILURE
        }
    }
}

/// On Ctrl-C, SIGTERM or SIGHUP: removes every partial file and exits with status 130 — or, while
/// `contactid fleet` runs its Python module, passes the interruption on to it and lets the command end with
/// it (the module removes its own temporary files).
fn remove_partials_on_signal() -> Result<(), Error> {
    ctrlc::set_handler(|| {
        if fleet::interrupt_running() {
            return;
        }
        output_files::remove_partials_then(|removed| {
            eprintln!(
                "contactid: interrupted; {removed} partial output file(s) removed, earlier outputs left as they were"
            );
            std::process::exit(130);
        })
    })
    .map_err(Error::Signal)
}

/// A progress bar with rate and ETA on standard error; hidden with `quiet` (and by indicatif when standard
/// error is not a terminal).
fn progress_bar(quiet: bool, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
    let template = format!(
        "{{elapsed_precise}} {{wide_bar}} {{human_pos}}/{{human_len}} {what} ({{per_sec}}, ETA {{eta}})"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(250));
    bar
}

/// The library's progress on a progress bar.
struct Bar<'a>(&'a ProgressBar);

impl Progress for Bar<'_> {
    fn add_work(&self, samples: u64) {
        self.0.inc_length(samples);
    }
    fn done(&self, samples: u64) {
        self.0.inc(samples);
    }
}

/// Prints each file's report (unless `quiet`), writes the episode summary, and fails if any file failed
/// or was damaged. The summary is written (through its partial file) when every input was estimated, a
/// damaged one up to its damage as its estimates are; when an input could not be estimated at all, it is
/// not written.
fn report_estimates(
    inputs: &[PathBuf],
    results: Vec<Result<estimate::Report, contact_logs::Error>>,
    summary: Option<&Path>,
    quiet: bool,
    force: bool,
) -> Result<(), Error> {
    let estimated = results.iter().all(Result::is_ok);
    let mut failures = Vec::new();
    let mut episodes = Vec::new();
    for (input, result) in inputs.iter().zip(results) {
        match result {
            Ok(report) => {
                if !quiet {
                    if inputs.len() > 1 {
                        println!("{}:", input.display());
                    }
                    print!("{}", estimate::describe(&report));
                }
                failures.extend(report.damage.map(Error::Damaged));
                episodes.push((input.display().to_string(), report.episodes));
            }
            Err(e) => failures.push(Error::from(e)),
        }
    }
    match summary {
        Some(path) if estimated => {
            output_files::write_file(path, episodes::csv(&episodes).as_bytes(), force)?
        }
        Some(path) => failures.push(Error::SummaryNotWritten(path.to_path_buf())),
        None => {}
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(Error::Several(failures))
    }
}
