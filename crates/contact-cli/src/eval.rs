//! `contactid eval`: the accuracy protocol ([`contact_core::evaluation`]) printed as a Markdown table (and
//! optionally saved as Markdown and CSV), one row per method and link and one of all links, the
//! reliability of each method's probabilities, and optionally the reliability diagram as a PNG.
//!
//! The truth is sampled on one model (full-resolution mesh) and estimated with another (the 2k mesh), as the
//! thesis's estimator works with its model mesh while the real surface is finer. Both models must share the
//! kinematics. Approach 1 (Algorithm 14) fits every face centre of the k-range and keeps the least residual
//! inside the cone: it is the brute force the other methods are measured against.

use std::fmt::Write as _;
use std::path::PathBuf;

use contact_core::evaluation::{
    COVERAGE_RADIUS, Evaluation, Family, LinkSummary, Protocol, evaluate,
};
use contact_core::{Method, ModelOptions, RobotModel, assets};

use crate::error::Error;
use crate::reliability_plot;
use contact_logs::output_files;
use contact_logs::robot_files::{load_robot, torque_sigma};

pub struct Options {
    pub robot: Option<PathBuf>,
    pub truth: Option<PathBuf>,
    /// How both URDFs are read (`--package-path`, `--tip-link`).
    pub model_options: ModelOptions,
    /// `--torque-sigma` as given (see [`torque_sigma`](contact_logs::robot_files::torque_sigma)).
    pub torque_sigma: Vec<f64>,
    pub cases: usize,
    pub links: Vec<usize>,
    pub families: Vec<Family>,
    pub methods: Vec<Method>,
    pub noise_free: bool,
    pub friction: f64,
    /// μ of the estimator's cone (`--estimator-friction`).
    pub estimator_friction: f64,
    pub seed: u64,
    pub markdown: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    pub reliability: Option<PathBuf>,
    /// Replace existing outputs (checked before the run) and partial files left by a killed run.
    pub force: bool,
}

const CSV_HEADER: &str = "method,link,cases,right_link_pct,dp_selected_median_mm,dp_selected_mean_mm,\
dp_nearest_mean_mm,df_selected_median_n,df_selected_p99_n,df_nearest_mean_n,covered_pct,set_members,\
set_extent_mm,fail_pct,undetected_pct,truncated_pct,t_p50_us,t_p99_us,t_max_us";

/// A row's figures in table order (see [`CSV_HEADER`] from the fourth column on).
fn figures(r: &LinkSummary) -> [f64; 16] {
    [
        100.0 * (1.0 - r.wrong_link - r.failed - r.undetected),
        1e3 * r.point_selected.median,
        1e3 * r.point_selected.mean,
        1e3 * r.point_nearest.mean,
        r.force_selected.median,
        r.force_selected.p99,
        r.force_nearest.mean,
        100.0 * r.covered,
        r.set_members,
        1e3 * r.set_extent,
        100.0 * r.failed,
        100.0 * r.undetected,
        100.0 * r.truncated,
        1e6 * r.time.median,
        1e6 * r.time.p99,
        1e6 * r.time.max,
    ]
}

/// The report's text: the protocol, the table and the reliability of each method.
fn report(options: &Options, evaluation: &Evaluation) -> String {
    let families: Vec<&str> = options.families.iter().map(|f| f.as_str()).collect();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} contacts on links {:?}, families {}, |F| = 100 N in the μ = {} cone, noise: {}, seed {}; \
         estimator μ = {}; approach1 is the brute force (every face centre of the k-range)",
        options.cases,
        options.links,
        families.join(", "),
        options.friction,
        if options.noise_free {
            "none"
        } else {
            "Table 4.8"
        },
        options.seed,
        options.estimator_friction
    );
    let _ = writeln!(
        out,
        "\n| method | link | cases | right link % | selected |Δp| median / mean [mm] | nearest |Δp| mean [mm] \
         | selected |ΔF| median / p99 [N] | nearest |ΔF| mean [N] | truth within {:.0} mm of the set % \
         | set members / extent [mm] | fail % | undetected % | truncated % | T_c p50 / p99 / max [µs] |",
        1e3 * COVERAGE_RADIUS
    );
    let _ = writeln!(
        out,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in &evaluation.rows {
        let v = figures(r);
        let link = link_label(r.link);
        let _ = writeln!(
            out,
            "| {} | {link} | {} | {:.1} | {:.2} / {:.2} | {:.2} | {:.2} / {:.1} | {:.2} | {:.1} | {:.0} / {:.0} \
             | {:.1} | {:.1} | {:.1} | {:.1} / {:.1} / {:.1} |",
            r.method.as_str(),
            r.cases,
            v[0],
            v[1],
            v[2],
            v[3],
            v[4],
            v[5],
            v[6],
            v[7],
            v[8],
            v[9],
            v[10],
            v[11],
            v[12],
            v[13],
            v[14],
            v[15],
        );
    }
    let _ = writeln!(
        out,
        "\nReliability (candidates binned by probability; hit = within 1 cm of the truth on its link):"
    );
    for r in &evaluation.reliability {
        let bins: Vec<String> = r
            .bins
            .iter()
            .filter(|b| b.count > 0)
            .map(|b| format!("{:.2}→{:.2} ({})", b.mean_probability, b.hit_rate, b.count))
            .collect();
        let _ = writeln!(
            out,
            "- {}: expected calibration error {:.3}; {}",
            r.method.as_str(),
            r.expected_calibration_error,
            bins.join(", ")
        );
    }
    out
}

/// A table row's link: its number, or "all" for the row of every link (0).
pub fn link_label(link: usize) -> String {
    if link == 0 {
        "all".to_string()
    } else {
        link.to_string()
    }
}

/// The estimator's model (default: the bundled 2k iiwa) and the truth's (default: the full-resolution one)
/// of an evaluation.
pub fn load_models(
    robot: &Option<PathBuf>,
    truth: &Option<PathBuf>,
    options: &ModelOptions,
) -> Result<(RobotModel, RobotModel), Error> {
    let load = |path: &Option<PathBuf>, default: PathBuf| {
        load_robot(Some(path.as_deref().unwrap_or(&default)), options)
    };
    let model = load(robot, assets::iiwa14_2k_urdf())?;
    let truth = load(truth, assets::iiwa14_urdf())?;
    Ok((model, truth))
}

pub fn run(options: &Options) -> Result<(), Error> {
    let (model, truth) = load_models(&options.robot, &options.truth, &options.model_options)?;
    let sigma = torque_sigma(&model, &options.torque_sigma)?;
    let protocol = Protocol {
        cases: options.cases,
        links: options.links.clone(),
        families: options.families.clone(),
        noise: (!options.noise_free).then(|| sigma.clone()),
        force: 100.0,
        mu: options.friction,
        seed: options.seed,
    };
    let evaluation = evaluate(
        &model,
        &truth,
        &contact_core::Config {
            friction: options.estimator_friction,
            ..contact_core::Config::new(sigma)
        },
        &options.methods,
        &protocol,
    )
    .map_err(contact_core::Error::from)?;
    let out = report(options, &evaluation);
    let mut csv = format!("{CSV_HEADER}\n");
    for r in &evaluation.rows {
        let values: Vec<String> = figures(r).iter().map(|x| format!("{x:.6}")).collect();
        let _ = writeln!(
            csv,
            "{},{},{},{}",
            r.method.as_str(),
            r.link,
            r.cases,
            values.join(",")
        );
    }
    print!("{out}");
    for (path, text) in [(&options.markdown, &out), (&options.csv, &csv)] {
        if let Some(path) = path {
            output_files::write_file(path, text.as_bytes(), options.force)?;
        }
    }
    if let Some(path) = &options.reliability {
        reliability_plot::write(path, &evaluation.reliability, options.force)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use contact_logs::test_support::scratch;

    #[test]
    fn the_csv_has_a_row_per_method_and_link_under_its_header_and_the_plot_is_a_png() {
        let dir = scratch("eval");
        let (csv, png) = (dir.join("eval.csv"), dir.join("reliability.png"));
        run(&Options {
            torque_sigma: Vec::new(),
            robot: None,
            truth: Some(assets::iiwa14_2k_urdf()),
            model_options: ModelOptions::default(),
            cases: 8,
            links: vec![6, 7],
            families: vec![Family::Random, Family::Stretched],
            methods: vec![Method::Conventional, Method::Enhanced],
            noise_free: true,
            friction: 0.5,
            estimator_friction: 0.6,
            seed: 3,
            markdown: None,
            csv: Some(csv.clone()),
            reliability: Some(png.clone()),
            force: false,
        })
        .unwrap();
        let text = std::fs::read_to_string(&csv).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        let columns = CSV_HEADER.split(',').count();
        let keys: Vec<(String, String)> = lines[1..]
            .iter()
            .map(|l| {
                let cells: Vec<&str> = l.split(',').collect();
                assert_eq!(cells.len(), columns, "{l}");
                assert!(cells[3..].iter().all(|c| c.parse::<f64>().is_ok()), "{l}");
                (cells[0].to_string(), cells[1].to_string())
            })
            .collect();
        let want: Vec<(String, String)> = ["conventional", "enhanced"]
            .iter()
            .flat_map(|m| ["6", "7", "0"].map(|k| (m.to_string(), k.to_string())))
            .collect();
        assert_eq!(keys, want);
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let reader = decoder.read_info().unwrap();
        assert_eq!(reader.info().width, 480);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
