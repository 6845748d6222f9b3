//! `contactid eval`: the thesis's accuracy protocol ([`contact_core::evaluation`]) printed as a Markdown
//! table (and optionally saved as Markdown and CSV), one row per method and link.
//!
//! The truth is sampled on one model (full-resolution mesh) and estimated with another (the 2k mesh), as the
//! thesis's estimator works with its model mesh while the real surface is finer. Both models must share the
//! kinematics.

use std::fmt::Write as _;
use std::path::PathBuf;

use contact_core::evaluation::{LinkSummary, Protocol, evaluate};
use contact_core::{Config, IIWA_TORQUE_SIGMA, Method, assets};

use crate::MethodArg;
use crate::inspect::load_robot;

pub struct Options {
    pub robot: Option<PathBuf>,
    pub truth: Option<PathBuf>,
    pub cases: usize,
    pub links: Vec<usize>,
    pub methods: Vec<MethodArg>,
    pub noise_free: bool,
    pub seed: u64,
    pub markdown: Option<PathBuf>,
    pub csv: Option<PathBuf>,
}

const CSV_HEADER: &str = "method,link,cases,df_nearest_mean_n,df_nearest_std_n,df_nearest_max_n,\
dp_nearest_mean_mm,dp_nearest_std_mm,dp_nearest_max_mm,dp_selected_mean_mm,df_selected_mean_n,\
wrong_link_pct,fail_pct,undetected_pct,tc_mean_us";

/// A row's figures in table order: nearest |ΔF| mean/std/max [N], nearest |Δp| mean/std/max [mm], selected
/// |Δp| [mm] and |ΔF| [N], wrong-link, fail and undetected [%], mean T_c [µs].
fn figures(r: &LinkSummary) -> [f64; 12] {
    let (f, p) = (r.force_nearest, r.point_nearest);
    [
        f.mean,
        f.std,
        f.max,
        1e3 * p.mean,
        1e3 * p.std,
        1e3 * p.max,
        1e3 * r.point_selected,
        r.force_selected,
        100.0 * r.wrong_link,
        100.0 * r.failed,
        100.0 * r.undetected,
        1e6 * r.mean_time,
    ]
}

pub fn run(options: &Options) -> Result<(), String> {
    let load = |path: &Option<PathBuf>, default: PathBuf| {
        load_robot(Some(path.as_deref().unwrap_or(&default)))
    };
    let model = load(&options.robot, assets::iiwa14_2k_urdf())?;
    let truth = load(&options.truth, assets::iiwa14_urdf())?;
    if model.n_joints() != IIWA_TORQUE_SIGMA.len() {
        return Err("eval uses the iiwa noise of Table 4.8 and needs a 7-joint arm".into());
    }
    let protocol = Protocol {
        cases: options.cases,
        links: options.links.clone(),
        noise: (!options.noise_free).then(|| IIWA_TORQUE_SIGMA.to_vec()),
        force: 100.0,
        mu: 0.6,
        seed: options.seed,
    };
    let methods: Vec<Method> = options.methods.iter().map(|&m| m.into()).collect();
    let rows = evaluate(&model, &truth, &Config::default(), &methods, &protocol)
        .map_err(|e| e.to_string())?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} contacts on links {:?}, |F| = 100 N in the μ = 0.6 cone, noise: {}, seed {}",
        options.cases,
        options.links,
        if options.noise_free {
            "none"
        } else {
            "Table 4.8"
        },
        options.seed
    );
    let _ = writeln!(
        out,
        "\n| method | link | cases | mean/std/max nearest |ΔF| [N] | mean/std/max nearest |Δp| [mm] | mean selected |Δp| [mm] | mean selected |ΔF| [N] | wrong link % | fail % | undetected % | mean T_c [µs] |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = format!("{CSV_HEADER}\n");
    for r in &rows {
        let v = figures(r);
        let _ = writeln!(
            out,
            "| {:?} | {} | {} | {:.2} / {:.2} / {:.1} | {:.2} / {:.2} / {:.1} | {:.2} | {:.2} | {:.1} | {:.1} | {:.1} | {:.1} |",
            r.method,
            r.link,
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
        );
        let values: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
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
            std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::scratch;

    #[test]
    fn the_csv_has_a_row_per_method_and_link_under_its_header() {
        let dir = scratch("eval");
        let csv = dir.join("eval.csv");
        run(&Options {
            robot: None,
            truth: Some(assets::iiwa14_2k_urdf()),
            cases: 6,
            links: vec![6, 7],
            methods: vec![MethodArg::Conventional, MethodArg::Enhanced],
            noise_free: true,
            seed: 3,
            markdown: None,
            csv: Some(csv.clone()),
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
            .flat_map(|m| ["6", "7"].map(|k| (m.to_string(), k.to_string())))
            .collect();
        assert_eq!(keys, want);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
