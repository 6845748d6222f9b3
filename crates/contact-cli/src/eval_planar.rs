//! `contactid eval --planar`: the simulation study of thesis §3.5.1 ([`contact_core::planar::evaluate_planar`])
//! on the planar iiwa of Fig. 3.7, printed as Markdown beside the thesis's Tables 3.8 (accuracy against
//! torque noise) and 3.7 (time of one estimate), and optionally saved as Markdown and CSV.

use std::fmt::Write as _;
use std::path::PathBuf;

use contact_core::planar::{PlanarArm, PlanarProtocol, PlanarRow, evaluate_planar};

use contact_logs::output_files;

use crate::error::Error;

pub struct Options {
    /// Cases per noise level.
    pub cases: usize,
    /// μ of the cone the forces are drawn from and of the estimator.
    pub friction: f64,
    pub seed: u64,
    pub markdown: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    /// Replace existing outputs (checked before the run) and partial files left by a killed run.
    pub force: bool,
}

/// Popov 2023, Table 3.8, one row per noise level: σ [N·m], and the errors in force amplitude [N], force
/// direction [deg] and contact position [cm], and the non-intersection rate [%].
pub const TABLE_3_8: [(f64, f64, f64, f64, f64); 5] = [
    (0.0, 1e-13, 1e-14, 1e-13, 0.0),
    (0.1, 0.41, 0.33, 0.93, 0.0),
    (0.5, 2.08, 1.53, 4.63, 0.51),
    (1.0, 4.23, 2.89, 8.23, 6.86),
    (2.0, 8.31, 5.96, 12.42, 25.51),
];

/// Popov 2023, Table 3.7: computing time min / avg / max [µs] of the proposed analytical technique and of
/// the straightforward optimisation (Matlab `fmincon`), over the noise levels of Table 3.8.
pub const TABLE_3_7: [(&str, [f64; 3]); 2] = [
    ("thesis, analytical (Matlab)", [0.19, 0.21, 0.78]),
    ("thesis, fmincon (Matlab)", [286.0, 414.0, 1065.0]),
];

pub const CSV_HEADER: &str = "sigma_nm,cases,force_error_n,direction_error_deg,position_error_cm,\
non_intersection_pct,fallback_pct,undetected_pct,no_estimate_pct,intersecting_cases,\
intersecting_force_error_n,intersecting_direction_error_deg,intersecting_position_error_cm,\
t_min_us,t_mean_us,t_max_us,thesis_force_error_n,thesis_direction_error_deg,thesis_position_error_cm,\
thesis_non_intersection_pct";

/// A mean error: fixed-point from 0.01 up, in exponent form below (the noise-free row's rounding).
fn figure(x: f64) -> String {
    if x != 0.0 && x.abs() < 0.005 {
        format!("{x:.1e}")
    } else {
        format!("{x:.2}")
    }
}

/// The report's text: the protocol, Table 3.8 and Table 3.7, ours beside the thesis's.
fn report(options: &Options, rows: &[PlanarRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Planar iiwa (Fig. 3.7, 4 joints, links 3–4 touched in turn), thesis §3.5.1: {} cases per noise level, \
         |F| = 100 N inside the μ = {} cone, N(0, σ²) noise on each torque, one estimate per case (no \
         history), seed {}. Thesis rows: Popov 2023, Tables 3.8 and 3.7.",
        options.cases, options.friction, options.seed
    );
    let _ = writeln!(
        out,
        "\nTable 3.8, accuracy. \"ours\": means over every case with an estimate, the fallback's (the contact on \
         the link's surface, force in its cone, that fits the torques best) included; \"ours, intersecting\": over the cases whose estimate is a \
         member of the solution set (where the action line enters a surface inside the cone: the cases the \
         thesis's estimator answers). Non-intersection: detected cases whose solution set is empty \
         (the thesis's estimator has no answer); fallback: estimates that are that contact; no \
         estimate: detected cases left without one.\n"
    );
    let _ = writeln!(
        out,
        "| σ [N·m] | row | cases | force amplitude error [N] | direction error [°] | position error [cm] \
         | non-intersection [%] | fallback [%] | undetected [%] | no estimate [%] |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    for (row, thesis) in rows.iter().zip(&TABLE_3_8) {
        let e = &row.errors;
        let i = &row.intersecting;
        let _ = writeln!(
            out,
            "| {:.1} | ours | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
            row.sigma,
            e.cases,
            figure(e.force),
            figure(e.direction),
            figure(100.0 * e.position),
            100.0 * row.non_intersection,
            100.0 * row.fallback,
            100.0 * row.undetected,
            100.0 * row.missing,
        );
        let _ = writeln!(
            out,
            "| {:.1} | ours, intersecting | {} | {} | {} | {} | | | | |",
            row.sigma,
            i.cases,
            figure(i.force),
            figure(i.direction),
            figure(100.0 * i.position),
        );
        let _ = writeln!(
            out,
            "| {:.1} | thesis | 10000 | {} | {} | {} | {:.2} | | | |",
            thesis.0,
            figure(thesis.1),
            figure(thesis.2),
            figure(thesis.3),
            thesis.4,
        );
    }
    let _ = writeln!(
        out,
        "\nTable 3.7, time of one estimate [µs] (ours: wall time of each call, clock reads included, on this \
         machine; the thesis's: Matlab):\n"
    );
    let _ = writeln!(out, "| σ [N·m] | row | min | mean | max |");
    let _ = writeln!(out, "|---|---|---|---|---|");
    for row in rows {
        let _ = writeln!(
            out,
            "| {:.1} | ours | {:.2} | {:.2} | {:.2} |",
            row.sigma,
            1e6 * row.time_min,
            1e6 * row.time_mean,
            1e6 * row.time_max
        );
    }
    for (name, [min, mean, max]) in TABLE_3_7 {
        let _ = writeln!(out, "| – | {name} | {min:.2} | {mean:.2} | {max:.2} |");
    }
    out
}

/// One CSV line per noise level under [`CSV_HEADER`].
fn csv(rows: &[PlanarRow]) -> String {
    let mut csv = format!("{CSV_HEADER}\n");
    for (row, thesis) in rows.iter().zip(&TABLE_3_8) {
        let (e, i) = (&row.errors, &row.intersecting);
        let values = [
            e.force,
            e.direction,
            100.0 * e.position,
            100.0 * row.non_intersection,
            100.0 * row.fallback,
            100.0 * row.undetected,
            100.0 * row.missing,
            i.cases as f64,
            i.force,
            i.direction,
            100.0 * i.position,
            1e6 * row.time_min,
            1e6 * row.time_mean,
            1e6 * row.time_max,
            thesis.1,
            thesis.2,
            thesis.3,
            thesis.4,
        ];
        let values: Vec<String> = values.iter().map(|x| format!("{x:e}")).collect();
        let _ = writeln!(csv, "{},{},{}", row.sigma, row.cases, values.join(","));
    }
    csv
}

pub fn run(options: &Options) -> Result<(), Error> {
    let arm = PlanarArm::iiwa().map_err(contact_core::Error::from)?;
    let protocol = PlanarProtocol {
        cases: options.cases,
        mu: options.friction,
        ..PlanarProtocol::thesis(options.seed)
    };
    let rows = evaluate_planar(&arm, &protocol)?;
    let out = report(options, &rows);
    print!("{out}");
    for (path, text) in [(&options.markdown, &out), (&options.csv, &csv(&rows))] {
        if let Some(path) = path {
            output_files::write_file(path, text.as_bytes(), options.force)?;
        }
    }
    Ok(())
}
