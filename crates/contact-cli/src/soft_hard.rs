//! `contactid eval-soft-hard`: the Soft/Hard network's accuracy on held-out simulated episodes
//! ([`contact_core::interaction_episodes`]) — simulated, not recorded contacts.

use std::fmt::Write as _;
use std::path::PathBuf;

use contact_core::handling::NatureNetwork;
use contact_core::interaction_episodes::{
    Approach, EpisodeOptions, SoftHardEvaluation, TorqueSensing, accuracy, evaluate_soft_hard,
};

use crate::error::Error;

pub struct Options {
    /// The network file (default: the bundled iiwa network for the torques evaluated).
    pub network: Option<PathBuf>,
    pub episodes: u64,
    pub first_seed: u64,
    /// Windows from the momentum observer of this gain instead of the joint torque sensors.
    pub observer_gain: Option<f64>,
}

pub fn run(options: &Options) -> Result<String, Error> {
    let model = contact_core::RobotModel::iiwa14_2k().map_err(contact_core::Error::from)?;
    let (network, name) = match &options.network {
        Some(path) => {
            let path = path.canonicalize().unwrap_or_else(|_| path.clone());
            let network = NatureNetwork::from_file(&path).map_err(contact_core::Error::from)?;
            if network.joints() != model.n_joints() {
                return Err(Error::NetworkJoints {
                    path,
                    network: network.joints(),
                    robot: model.n_joints(),
                });
            }
            (network, path.display().to_string())
        }
        // Compiled in, and trained for this iiwa: it reads its joints.
        None => {
            let (network, file) = match options.observer_gain {
                Some(_) => (
                    NatureNetwork::iiwa14_observer(),
                    contact_core::assets::IIWA14_NATURE_NETWORK_OBSERVER,
                ),
                None => (
                    NatureNetwork::iiwa14(),
                    contact_core::assets::IIWA14_NATURE_NETWORK,
                ),
            };
            let network = network.map_err(contact_core::Error::from)?;
            (network, format!("{file} (bundled)"))
        }
    };
    let mut episode_options = EpisodeOptions::iiwa(network.window());
    episode_options.period = network.period();
    if let Some(gain) = options.observer_gain {
        episode_options.sensing = TorqueSensing::Observer { gain };
    }
    let seeds = options.first_seed
        ..options
            .first_seed
            .checked_add(options.episodes)
            .ok_or(Error::SeedOverflow)?;
    let evaluation = evaluate_soft_hard(&model, &network, &episode_options, seeds.clone())
        .map_err(contact_core::Error::from)?;
    Ok(report(&evaluation, options, &seeds, &name, &network))
}

fn report(
    evaluation: &SoftHardEvaluation,
    options: &Options,
    seeds: &std::ops::Range<u64>,
    name: &str,
    network: &NatureNetwork,
) -> String {
    let mut out = String::new();
    let sensing = match options.observer_gain {
        Some(gain) => format!("momentum observer K_O = {gain}/s"),
        None => "joint torque sensors (Table 4.8 noise)".into(),
    };
    let _ = writeln!(
        out,
        "Soft/Hard network {name} on SIMULATED episodes (seeds {}..{}), iiwa 14 in closed loop, {sensing}, window {} samples at {} s",
        seeds.start,
        seeds.end,
        network.window(),
        network.period()
    );
    let all = evaluation.confusion(|_| true);
    let classified: usize = all.iter().flatten().sum();
    let _ = writeln!(
        out,
        "episodes {}: classified {classified}, never felt {}",
        seeds.end - seeds.start,
        evaluation.undetected
    );
    let _ = writeln!(
        out,
        "accuracy {:.4} ({} of {classified})",
        accuracy(&all),
        all[0][0] + all[1][1]
    );
    let _ = writeln!(out, "confusion (rows: truth, columns: verdict)");
    let _ = writeln!(out, "              soft    hard");
    for (name, row) in ["soft", "hard"].iter().zip(&all) {
        let _ = writeln!(out, "  {name:<8} {:>7} {:>7}", row[0], row[1]);
    }
    for approach in [Approach::Pressing, Approach::Collision] {
        let c = evaluation.confusion(|v| v.approach == approach);
        let _ = writeln!(
            out,
            "{:<10} accuracy {:.4} of {}",
            approach.as_str(),
            accuracy(&c),
            c.iter().flatten().sum::<usize>()
        );
    }
    let mut links: Vec<usize> = evaluation.verdicts.iter().map(|v| v.link).collect();
    links.sort_unstable();
    links.dedup();
    let by_link: Vec<String> = links
        .iter()
        .map(|&k| {
            let c = evaluation.confusion(|v| v.link == k);
            format!("{k}: {:.3}", accuracy(&c))
        })
        .collect();
    let _ = writeln!(out, "by link    {}", by_link.join("  "));
    let mut times: Vec<f64> = evaluation.verdicts.iter().map(|v| v.inference).collect();
    times.sort_by(f64::total_cmp);
    if let (Some(median), Some(max)) = (times.get(times.len() / 2), times.last()) {
        let _ = writeln!(
            out,
            "inference per window: median {:.1} µs, max {:.1} µs",
            median * 1e6,
            max * 1e6
        );
    }
    out
}
