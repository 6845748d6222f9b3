//! `contactid eval-tracking`: the contact tracker judged as users meet it, contact by contact
//! ([`contact_core::tracking_evaluation`]): pushes that hold their point on a link while the arm swings (or
//! holds still), estimated at 1 kHz with tracking on, each scored from 0.3 s after its onset until its force
//! begins to fall. One Markdown row per link and one of all links; the single-sample selection beside the
//! tracked contact. With `two_contacts`, a second push joins each (Algorithm 16), and both are scored.

use std::fmt::Write as _;
use std::path::PathBuf;

use contact_core::tracking_evaluation::{
    TrackingProtocol, TwoContactRow, evaluate_tracking, evaluate_two_contacts,
};
use contact_core::{Config, IIWA_TORQUE_SIGMA, ModelOptions};

use crate::error::Error;
use crate::eval::{link_label, load_models};

pub struct Options {
    pub robot: Option<PathBuf>,
    pub truth: Option<PathBuf>,
    /// How both URDFs are read (`--package-path`, `--tip-link`).
    pub model_options: ModelOptions,
    pub links: Vec<usize>,
    pub contacts: usize,
    pub seeds: Vec<u64>,
    pub duration: Option<f64>,
    pub still: bool,
    pub two_contacts: bool,
    pub noise_free: bool,
    pub search_every: usize,
}

pub fn run(options: &Options) -> Result<(), Error> {
    let (model, truth) = load_models(&options.robot, &options.truth, &options.model_options)?;
    if model.n_joints() != IIWA_TORQUE_SIGMA.len() {
        return Err(Error::TrackingNeedsIiwa {
            joints: model.n_joints(),
        });
    }
    let base = if options.two_contacts {
        TrackingProtocol::two_contacts()
    } else {
        TrackingProtocol::default()
    };
    let protocol = TrackingProtocol {
        links: options.links.clone(),
        contacts_per_link: options.contacts,
        seeds: options.seeds.clone(),
        duration: options.duration.unwrap_or(base.duration),
        still: options.still,
        noise: (!options.noise_free).then(|| IIWA_TORQUE_SIGMA.to_vec()),
        ..base
    };
    let config = Config {
        search_every: options.search_every,
        ..contact_core::presets::iiwa::config()
    };
    if options.two_contacts {
        let rows = evaluate_two_contacts(&truth, &model, &config, &protocol)
            .map_err(contact_core::Error::from)?;
        print!("{}", two_contact_report(&protocol, options, &rows));
        return Ok(());
    }
    let rows =
        evaluate_tracking(&truth, &model, &config, &protocol).map_err(contact_core::Error::from)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} pushes per link and seed (seeds {:?}) of {} s, peak {} N fixed in the world inside the μ = {} cone, \
         {}; scored from {} s after onset until the force falls",
        protocol.contacts_per_link,
        protocol.seeds,
        protocol.duration,
        protocol.peak,
        protocol.mu,
        conditions(&protocol, options),
        protocol.scored_from,
    );
    let _ = writeln!(
        out,
        "\n| link | contacts | samples | detected % | tracked: right link % | point median / p90 [mm] | force median [N] \
         | truth held % | tracked set: holds truth % | members | extent [mm] \
         | single sample: right link % | point median [mm] | C_p narrowing by 0.5 s \
         | moments alone: point median / p90 [mm] |"
    );
    let _ = writeln!(
        out,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in &rows {
        let link = link_label(r.link);
        let _ = writeln!(
            out,
            "| {link} | {} | {} | {:.1} | {:.1} | {:.1} / {:.1} | {:.2} | {:.1} | {:.1} | {:.0} | {:.0} | {:.1} | {:.1} | {:.0}× | {} |",
            r.contacts,
            r.samples,
            100.0 * r.detected,
            100.0 * r.tracked_right_link,
            1e3 * r.tracked_point_median,
            1e3 * r.tracked_point_p90,
            r.tracked_force_median,
            100.0 * r.held_truth,
            100.0 * r.set_held_truth,
            r.set_members_median,
            1e3 * r.set_extent_median,
            100.0 * r.single_right_link,
            1e3 * r.single_point_median,
            r.narrowing_median,
            r.moments_alone
                .map_or("–".to_string(), |(median, p90)| format!(
                    "{:.1} / {:.1}",
                    1e3 * median,
                    1e3 * p90
                )),
        );
    }
    let _ = writeln!(
        out,
        "\nMoments alone: on links whose single samples leave the point free (3 and 4 of an arm whose first three \
         axes meet), the face centroids that the moments about the shoulder since the onset allow with the force \
         free from call to call (χ² within its 99 % quantile of the least), against the truth: a yardstick, not an \
         estimate."
    );
    let _ = writeln!(
        out,
        "\nTracked set: the faces that explain every call since the onset with one point fixed on the link and one \
         force fixed in the link frame, within the χ² test of the point's two coordinates at 99.9 % \
         (`Estimate::tracked_set`); it holds the truth when a member's face on the pushed link lies within 5 mm of \
         it, the single-sample sets' radius; members and extent (the diagonal of the members' bounding box) are \
         medians over the scored samples."
    );
    print!("{out}");
    Ok(())
}

fn two_contact_report(
    protocol: &TrackingProtocol,
    options: &Options,
    rows: &[TwoContactRow],
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} pushes per link and seed (seeds {:?}) of {} s, peak {} N, each joined at {} s by a second push on \
         another link; the first's force constant in the world, the second's fixed in the world inside the \
         μ = {} cone; {}; scored from {} s after the second joins until the forces fall",
        protocol.contacts_per_link,
        protocol.seeds,
        protocol.duration,
        protocol.peak,
        protocol.second_onset.unwrap_or(0.0),
        protocol.mu,
        conditions(protocol, options),
        protocol.scored_from,
    );
    let _ = writeln!(
        out,
        "\n| first link | contacts | samples | two reported % | first: error median / p90 [mm] \
         | second: error median / p90 [mm] | both within 10 mm % |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} |",
            link_label(r.link),
            r.contacts,
            r.samples,
            100.0 * r.both_reported,
            1e3 * r.first_median,
            1e3 * r.first_p90,
            1e3 * r.second_median,
            1e3 * r.second_p90,
            100.0 * r.both_within,
        );
    }
    out
}

/// The arm, the noise and the search rate of a run, for its header line.
fn conditions(protocol: &TrackingProtocol, options: &Options) -> String {
    format!(
        "arm {}, noise: {}; single-sample search every {} call(s) of a contact the tracker explains",
        if protocol.still { "still" } else { "swinging" },
        if options.noise_free {
            "none"
        } else {
            "Table 4.8"
        },
        options.search_every,
    )
}
