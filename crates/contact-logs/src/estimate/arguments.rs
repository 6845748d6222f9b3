//! The options of `contactid estimate`, as clap parses them: the command line flattens [`EstimateArgs`]
//! into its `estimate` command, and Python (`contactid.logs.estimate_mcap`) builds the same command line
//! from its keywords and parses it here, so that both read one list of options with one meaning.

use std::path::{Path, PathBuf};

use clap::builder::{PossibleValuesParser, TypedValueParser};
use contact_core::handling::{
    Handler, HandlerConfig, HandlerSession, Intent, Nature, NatureSource, StateMachine,
};
use contact_core::{Method, RobotModel};

use super::{Options, TorqueField, TorqueSource, WINDOW_SAMPLES, nature_classifier};
use crate::Error;
use crate::output_files::{self, Output};
use crate::robot_files::{self, SensorNoise, UrdfReading};

/// A clap value parser over the core's own names and `FromStr` (`Method`, `Intent`, `Nature`): the
/// command's help lists the names the core accepts, and the core alone turns them into values.
pub fn core_names<T>(
    names: impl IntoIterator<Item = &'static str>,
) -> impl TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    T::Err: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    PossibleValuesParser::new(names).try_map(|s| s.parse::<T>())
}

/// How to estimate a log, and where to write the estimates: every option of `contactid estimate` but its
/// inputs and what the command line alone does with the reports (`--summary`, `--quiet`).
#[derive(clap::Args, Clone, Debug)]
pub struct EstimateArgs {
    /// The MCAP file to write for one input (written as OUT.mcap.partial and renamed when complete);
    /// for several, a folder that receives INPUT_STEM.contact.mcap for each.
    #[arg(short, long)]
    pub output: PathBuf,
    /// URDF, or a folder holding exactly one (default: the bundled iiwa 14 with 2k-triangle meshes).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// How the robot's URDF is read (`--package-path`, `--tip-link`).
    #[command(flatten)]
    pub urdf: UrdfReading,
    /// The noise of the robot's joint torque sensors (`--torque-sigma`).
    #[command(flatten)]
    pub noise: SensorNoise,
    /// Friction coefficient μ of the estimator's cone (1.17): forces outside it are no solution.
    #[arg(long, default_value_t = 0.6)]
    pub friction: f64,
    /// The topic of the joint states (sensor_msgs/msg/JointState).
    #[arg(long, default_value = "/joint_states")]
    pub joint_topic: String,
    /// The topic of the external torques (sensor_msgs/msg/JointState), for --torque-source topic.
    #[arg(long, default_value = "/external_torque")]
    pub torque_topic: String,
    /// The topic of the simulated truth (contactid simulate's), scored against when the log has it.
    #[arg(long, default_value = "/contact/truth")]
    pub truth_topic: String,
    /// The JointState array of the torque topic that holds the external torques.
    #[arg(long, value_enum, default_value_t = TorqueField::Effort)]
    pub torque_field: TorqueField,
    /// Where τ_ext comes from: the torque topic, or computed from the joint topic's position, velocity
    /// and effort (the measured motor torque) by the momentum observer or the direct model estimate
    /// (rigid-body dynamics from the URDF inertials).
    #[arg(long, value_enum, default_value_t = TorqueSource::Topic)]
    pub torque_source: TorqueSource,
    /// Gain K_O of the momentum observer, every joint [1/s] (time constant 1/K_O).
    #[arg(long, default_value_t = 50.0)]
    pub observer_gain: f64,
    /// Viscous joint friction the observer subtracts from the measured torque, every joint [N·m·s/rad].
    #[arg(long, default_value_t = 0.0)]
    pub viscous_friction: f64,
    /// Coulomb joint friction the observer subtracts from the measured torque, every joint [N·m].
    #[arg(long, default_value_t = 0.0)]
    pub coulomb_friction: f64,
    /// Body inertias replacing the URDF's (often rough) ones: a URDF fragment whose <link> elements carry
    /// <inertial> only, each naming a moving link and giving its whole body's inertia in its frame.
    #[arg(long)]
    pub inertias: Option<PathBuf>,
    /// Largest log-time difference of a paired joint-state and torque sample [ms].
    #[arg(long, default_value_t = 1.0)]
    pub tolerance_ms: f64,
    /// The point-estimation method: conventional (Algorithm 9), enhanced (Algorithm 13's weighted
    /// Gauss–Newton on the faces; alias approach2) or approach1 (every face centre of the k-range, slow).
    #[arg(long, default_value = "enhanced", value_parser = core_names::<Method>(Method::ALL.map(Method::as_str)))]
    pub method: Method,
    /// Algorithm 16: a second contact while the first is held.
    #[arg(long)]
    pub multiple_contacts: bool,
    /// Judge each sample alone, with Hypothesis 8's history, instead of tracking each contact over its
    /// samples (`selected` is then the sample's own selection).
    #[arg(long)]
    pub no_tracking: bool,
    /// While the tracker explains a contact (its most probable hypothesis, past its first 50 samples, within
    /// the χ² test), run the single-sample search (candidates, sets) on every N-th sample only; the tracker
    /// answers the others, with the last search's candidates refitted at their torques (1: every sample).
    /// A log's contacts last seconds, and the default estimates them about 4× faster than searching every
    /// sample, with the same tracked accuracy and the same emergency stops under --handle (README).
    #[arg(long, default_value_t = 32)]
    pub search_every: usize,
    /// Copy every input channel into the output.
    #[arg(long)]
    pub copy_inputs: bool,
    /// Write a rosbag2 bag: -o names a folder, which gets metadata.yaml and OUT_0.mcap (profile ros2),
    /// for `ros2 bag` and rosbags. Every channel is then a ROS 2 message: /contact/estimate (and
    /// /contact/mode) as std_msgs/msg/String holding the JSON, /contact/wrench, /tf; no /contact/scene
    /// (Foxglove's scene is JSON: use the plain MCAP output for it); --copy-inputs copies the CDR channels.
    #[arg(long)]
    pub rosbag2: bool,
    /// Write every candidate (not only those of probability ≥ 0.1 %) and every segment of a solution
    /// set in each /contact/estimate, not only their number (the scene draws them either way).
    #[arg(long)]
    pub full_sets: bool,
    /// /contact/scene updates per second of log time (0: none).
    #[arg(long, default_value_t = 50.0)]
    pub scene_rate: f64,
    /// Contacts closer in time than this are one episode of the summary [ms].
    #[arg(long, default_value_t = 50.0)]
    pub episode_gap_ms: f64,
    /// Shorter episodes are counted as brief detections, not listed in the summary [ms].
    #[arg(long, default_value_t = 5.0)]
    pub min_episode_ms: f64,
    /// Run the interaction handler (thesis ch. 5) over the estimates and write /contact/mode: the
    /// behaviour state, the reaction and the interaction classes at every sample.
    #[arg(long)]
    pub handle: bool,
    /// The handler's state machine in the text form of contact_core::handling::machine (default: the
    /// thesis's, Fig. 5.1).
    #[arg(long)]
    pub machine: Option<PathBuf>,
    /// What the program declares for the contacts of the log.
    #[arg(long, default_value = "accidental", value_parser = core_names::<Intent>(Intent::ALL.map(Intent::as_str)))]
    pub intent: Intent,
    /// Soft or hard for every contact, if known; without it the Soft/Hard network classifies each
    /// contact from the first 64 ms of its external torques.
    #[arg(long, value_parser = core_names::<Nature>(Nature::ALL.map(Nature::as_str)))]
    pub nature: Option<Nature>,
    /// The Soft/Hard network (default: the bundled one trained on simulated iiwa contacts at 1 kHz as
    /// the torque source reports them — joint torque sensors for the topic and the direct estimate,
    /// the momentum observer at K_O = 50/s for the observer).
    #[arg(long)]
    pub soft_hard_network: Option<PathBuf>,
    /// Act as an operator who acknowledges every emergency stop once the force has stayed under the
    /// limit for 0.5 s (without it the first stop lasts to the end of the log).
    #[arg(long)]
    pub operator_clears: bool,
    /// A contact lasting this long is Long [ms].
    #[arg(long, default_value_t = 500.0)]
    pub long_after_ms: f64,
    /// Force of a soft contact that guides the robot [N].
    #[arg(long, default_value_t = 30.0)]
    pub guiding_force: f64,
    /// Force above which the robot stops for an operator [N].
    #[arg(long, default_value_t = 150.0)]
    pub force_limit: f64,
    /// First link that counts as the tool (default: the last link).
    #[arg(long)]
    pub tool_link: Option<usize>,
}

impl EstimateArgs {
    /// Where each input's estimates go: `output` itself for one input, `output/STEM.contact.mcap` (a bag:
    /// `output/STEM.contact`) for several (two inputs with one stem are refused rather than overwritten).
    pub fn outputs(&self, inputs: &[PathBuf]) -> Result<Vec<PathBuf>, Error> {
        if let [_] = inputs {
            return Ok(vec![self.output.clone()]);
        }
        if self.output.exists() && !self.output.is_dir() {
            return Err(Error::OutputNotFolder(self.output.clone()));
        }
        let mut paths: Vec<PathBuf> = Vec::new();
        for input in inputs {
            let stem = input.file_stem().unwrap_or(input.as_os_str());
            let extension = if self.rosbag2 { "" } else { ".mcap" };
            let path = self
                .output
                .join(format!("{}.contact{extension}", stem.to_string_lossy()));
            if paths.contains(&path) {
                return Err(Error::SameOutput(path));
            }
            paths.push(path);
        }
        Ok(paths)
    }

    /// `outputs` as the files a run writes, for [`output_files::check_outputs`].
    pub fn written<'a>(&self, outputs: &'a [PathBuf]) -> Vec<Output<'a>> {
        outputs
            .iter()
            .map(|path| Output {
                option: "-o",
                path,
                bag: self.rosbag2,
            })
            .collect()
    }

    /// The robot and the options of a run reading the logs `inputs` and writing `written`, once the
    /// outputs are checked ([`output_files::check_outputs`]: none is a file read, none exists unless
    /// `force`), so that a refused run changes no file.
    pub fn prepare(
        &self,
        inputs: &[&Path],
        written: &[Output],
        force: bool,
    ) -> Result<(RobotModel, Options), Error> {
        let robot = self
            .robot
            .clone()
            .unwrap_or_else(contact_core::assets::iiwa14_2k_urdf);
        let read: Vec<&Path> = inputs
            .iter()
            .copied()
            .chain(
                [
                    Some(&robot),
                    self.inertias.as_ref(),
                    self.machine.as_ref(),
                    self.soft_hard_network.as_ref(),
                ]
                .into_iter()
                .flatten()
                .map(PathBuf::as_path),
            )
            .collect();
        output_files::check_outputs(&read, written, force)?;
        let model = robot_files::load_robot(Some(&robot), &self.urdf.options())
            .and_then(|model| robot_files::with_inertias(model, self.inertias.as_deref()))?;
        let config = contact_core::Config {
            method: self.method,
            multiple_contacts: self.multiple_contacts,
            tracking: !self.no_tracking,
            search_every: self.search_every,
            friction: self.friction,
            torque_sigma: robot_files::torque_sigma(&model, &self.noise.torque_sigma)?,
            ..contact_core::presets::iiwa::config()
        };
        let options = Options {
            joint_topic: self.joint_topic.clone(),
            torque_topic: self.torque_topic.clone(),
            torque_field: self.torque_field,
            torque_source: self.torque_source,
            observer_gain: self.observer_gain,
            friction: (self.viscous_friction, self.coulomb_friction),
            truth_topic: self.truth_topic.clone(),
            tolerance: milliseconds(self.tolerance_ms),
            handling: self.handling(&model, &config)?,
            config,
            copy_inputs: self.copy_inputs,
            rosbag2: self.rosbag2,
            full_sets: self.full_sets,
            scene_rate: self.scene_rate.max(0.0),
            episode_gap: milliseconds(self.episode_gap_ms),
            min_episode: milliseconds(self.min_episode_ms),
            piece_samples: contact_core::series::PIECE_ROWS,
            window_samples: WINDOW_SAMPLES,
            force,
        };
        Ok((model, options))
    }

    /// `--handle`: the interaction handler of `model` over estimates made with `config`.
    fn handling(
        &self,
        model: &RobotModel,
        config: &contact_core::Config,
    ) -> Result<Option<HandlerSession>, Error> {
        if !self.handle {
            return Ok(None);
        }
        let machine = match &self.machine {
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
                    path: path.clone(),
                    source,
                })?;
                StateMachine::parse(&text).map_err(|source| Error::Machine {
                    path: path.clone(),
                    source,
                })?
            }
            None => StateMachine::thesis(),
        };
        let nature = match self.nature {
            Some(nature) => NatureSource::Given(nature),
            None => {
                let classifier = nature_classifier(
                    self.soft_hard_network.as_deref(),
                    self.torque_source,
                    config,
                    HandlerConfig::iiwa().release_after,
                )?;
                NatureSource::Classified(Box::new(classifier))
            }
        };
        let handler = Handler::new(
            machine,
            HandlerConfig {
                long_after: self.long_after_ms.max(0.0) * 1e-3,
                guiding_force: self.guiding_force,
                force_limit: self.force_limit,
                tool_link: self.tool_link.unwrap_or(model.n_joints()),
                ..HandlerConfig::iiwa()
            },
        );
        Ok(Some(HandlerSession::new(
            handler,
            self.intent,
            nature,
            self.operator_clears,
        )))
    }
}

/// `ms` milliseconds in nanoseconds (negative: 0).
fn milliseconds(ms: f64) -> u64 {
    (ms.max(0.0) * 1e6) as u64
}
