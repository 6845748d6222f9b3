//! `contactid`: command-line front of contact-core.

mod estimate;
mod eval;
mod inspect;
mod joint_state;
mod mcap_file;
mod simulate;
#[cfg(test)]
mod test_support;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(
    name = "contactid",
    version,
    about = "Where a robot is touched and how hard, from its joint torques"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum MethodArg {
    Conventional,
    Enhanced,
    Approach1,
}

impl From<MethodArg> for contact_core::Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Conventional => contact_core::Method::Conventional,
            MethodArg::Enhanced => contact_core::Method::Enhanced,
            MethodArg::Approach1 => contact_core::Method::Approach1,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Accuracy and timing on simulated contacts (thesis §4.4 protocol: |F| = 100 N inside the friction cone,
    /// Table 4.8 noise, ground truth on the full-resolution mesh).
    ///
    /// Example: contactid eval --cases 1000 --links 3,4,5,6,7
    Eval {
        /// URDF the estimator uses (default: bundled iiwa 14 with 2k-triangle meshes).
        #[arg(long)]
        robot: Option<PathBuf>,
        /// URDF the ground truth is sampled on (default: bundled full-resolution iiwa 14).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Number of simulated contacts.
        #[arg(long, default_value_t = 1000)]
        cases: usize,
        /// Links to touch, 1-based.
        #[arg(long, value_delimiter = ',', default_values_t = [3, 4, 5, 6, 7])]
        links: Vec<usize>,
        /// Methods to compare (Approach 1 enumerates every face: ~10–50× slower).
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [MethodArg::Conventional, MethodArg::Enhanced])]
        methods: Vec<MethodArg>,
        /// Turn off the torque noise.
        #[arg(long)]
        noise_free: bool,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Write the table as Markdown to this file as well.
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Write the table as CSV (one row per method and link) to this file as well.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// What MCAP files hold: channels, schemas, message counts, time range. A damaged file is reported up to
    /// the byte where it breaks, and the command exits non-zero.
    ///
    /// Example: contactid inspect log.mcap
    Inspect {
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// A simulated log: joint states and external torques (Table 4.8 noise) of the moving arm with contact
    /// episodes, and their truth on /contact/truth.
    ///
    /// Example: contactid simulate --scenario random --duration 60 --rate 1000 -o sim.mcap
    Simulate {
        /// URDF, or a folder holding exactly one (default: the bundled full-resolution iiwa 14).
        #[arg(long)]
        robot: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = simulate::Scenario::Random)]
        scenario: simulate::Scenario,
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
    },
    /// Contact estimates over an MCAP log: joint states and external torques (sensor_msgs/msg/JointState,
    /// CDR or JSON) paired by log time, estimated with history; /contact/estimate (JSON) written to OUT, and
    /// the accuracy against /contact/truth when the log has it.
    ///
    /// Example: contactid estimate sim.mcap -o estimates.mcap
    Estimate {
        input: PathBuf,
        /// The MCAP file to write (written as OUT.mcap.partial and renamed when complete).
        #[arg(short, long)]
        output: PathBuf,
        /// URDF, or a folder holding exactly one (default: the bundled iiwa 14 with 2k-triangle meshes).
        #[arg(long)]
        robot: Option<PathBuf>,
        #[arg(long, default_value = "/joint_states")]
        joint_topic: String,
        #[arg(long, default_value = "/external_torque")]
        torque_topic: String,
        #[arg(long, default_value = "/contact/truth")]
        truth_topic: String,
        /// Largest log-time difference of a paired joint-state and torque sample [ms].
        #[arg(long, default_value_t = 1.0)]
        tolerance_ms: f64,
        #[arg(long, value_enum, default_value_t = MethodArg::Enhanced)]
        method: MethodArg,
    },
    /// What a robot model holds: joints, limits, links, touchable triangles and excluded internal faces.
    ///
    /// Example: contactid robot assets/iiwa/iiwa14.urdf
    Robot {
        /// A URDF, or a folder holding exactly one.
        target: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval {
            robot,
            truth,
            cases,
            links,
            methods,
            noise_free,
            seed,
            markdown,
            csv,
        } => eval::run(&eval::Options {
            robot,
            truth,
            cases,
            links,
            methods,
            noise_free,
            seed,
            markdown,
            csv,
        }),
        Command::Inspect { files } => {
            let mut failed = Vec::new();
            for file in &files {
                match inspect::inspect(file) {
                    Ok(report) => print!("{report}"),
                    Err(e) => failed.push(e),
                }
            }
            if failed.is_empty() {
                Ok(())
            } else {
                Err(failed.join("\n"))
            }
        }
        Command::Estimate {
            input,
            output,
            robot,
            joint_topic,
            torque_topic,
            truth_topic,
            tolerance_ms,
            method,
        } => {
            let options = estimate::Options {
                joint_topic,
                torque_topic,
                truth_topic,
                tolerance: (tolerance_ms.max(0.0) * 1e6) as u64,
                method: method.into(),
            };
            let robot = robot.unwrap_or_else(contact_core::assets::iiwa14_2k_urdf);
            inspect::load_robot(Some(&robot))
                .and_then(|model| estimate::run(&model, &options, &input, &output))
                .map(|report| print!("{}", estimate::describe(&report)))
        }
        Command::Robot { target } => inspect::robot(&target).map(|report| print!("{report}")),
        Command::Simulate {
            robot,
            scenario,
            duration,
            rate,
            seed,
            output,
        } => {
            let options = simulate::Options {
                scenario,
                duration,
                rate,
                seed,
            };
            inspect::load_robot(robot.as_deref())
                .and_then(|model| simulate::run(&model, &options, &output))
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
