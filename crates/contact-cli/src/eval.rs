//! `contactid eval`: simulated contacts in, accuracy and timing per link out.
//!
//! The truth is sampled on one model (full-resolution mesh) and estimated with another (the 2k mesh), as the
//! thesis's estimator works with its model mesh while the real surface is finer. Both models must share the
//! kinematics. Errors: |ΔF| and |Δp| to the candidate nearest the truth (the thesis's metric) and to the
//! selected candidate; "fail" counts detected contacts with no candidate at all (the thesis's empty solution
//! sets), "undetected" those whose torques all stay under the detection threshold (Table 4.4).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{
    Config, Estimate, Estimator, IIWA_TORQUE_SIGMA, Kind, Method, ModelOptions, RobotModel, assets,
};
use nalgebra::Vector3;

use crate::MethodArg;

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

#[derive(Default)]
struct Stats {
    values: Vec<f64>,
}

impl Stats {
    fn push(&mut self, v: f64) {
        self.values.push(v);
    }
    fn mean(&self) -> f64 {
        self.values.iter().sum::<f64>() / self.values.len().max(1) as f64
    }
    fn std(&self) -> f64 {
        let m = self.mean();
        let n = self.values.len();
        if n < 2 {
            return 0.0;
        }
        (self.values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64).sqrt()
    }
    fn max(&self) -> f64 {
        self.values.iter().copied().fold(0.0, f64::max)
    }
}

#[derive(Default)]
struct LinkReport {
    cases: usize,
    failed: usize,
    undetected: usize,
    wrong_link: usize,
    df_nearest: Stats,
    dp_nearest: Stats,
    dp_selected: Stats,
    df_selected: Stats,
    micros: Stats,
}

/// The thesis's accuracy metrics (§4.3.2, Tables 4.5–4.15): the distance from the true point to the nearest
/// point of the reported set, and separately from the true force to the nearest force of the set —
/// candidate points with their forces, and solution-set segments with the forces along them (a pencil
/// segment's force interpolated between its ends, a d = 3 segment's force range).
fn nearest_in_set(estimate: &Estimate, truth: &Contact) -> Option<(f64, f64)> {
    let points = estimate.candidates().iter().map(|c| {
        (
            (c.point - truth.point).norm(),
            (c.force - truth.force).norm(),
        )
    });
    let nearest_on = |a: &Vector3<f64>, b: &Vector3<f64>, x: &Vector3<f64>| {
        let ab = b - a;
        let u = if ab.norm_squared() > 0.0 {
            ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (a + ab * u - x).norm()
    };
    let segments = estimate.segments().iter().map(|s| {
        (
            nearest_on(&s.a.coords, &s.b.coords, &truth.point.coords),
            nearest_on(&s.force_a, &s.force_b, &truth.force),
        )
    });
    points
        .chain(segments)
        .reduce(|a, b| (a.0.min(b.0), a.1.min(b.1)))
}

impl LinkReport {
    /// The table's figures, in column order: nearest |ΔF| mean/std/max, nearest |Δp| mean/std/max, selected
    /// |Δp| mean, selected |ΔF| mean, wrong-link %, fail %, undetected %, mean T_c.
    fn row(&self) -> [f64; 12] {
        let percent = |count: usize| 100.0 * count as f64 / self.cases.max(1) as f64;
        [
            self.df_nearest.mean(),
            self.df_nearest.std(),
            self.df_nearest.max(),
            self.dp_nearest.mean(),
            self.dp_nearest.std(),
            self.dp_nearest.max(),
            self.dp_selected.mean(),
            self.df_selected.mean(),
            percent(self.wrong_link),
            percent(self.failed),
            percent(self.undetected),
            self.micros.mean(),
        ]
    }
}

pub fn run(options: &Options) -> Result<(), String> {
    let load = |path: &Option<PathBuf>, default: PathBuf| {
        let path = path.clone().unwrap_or(default);
        RobotModel::from_urdf(&path, &ModelOptions::default())
            .map_err(|e| format!("{}: {e}", path.display()))
    };
    let model = load(&options.robot, assets::iiwa14_2k_urdf())?;
    let truth_model = load(&options.truth, assets::iiwa14_urdf())?;
    if model.n_joints() != truth_model.n_joints() {
        return Err("the estimator and truth models have different joint counts".into());
    }
    for &k in &options.links {
        if truth_model.surface(k).is_none() {
            return Err(format!("link {k} has no surface in the truth model"));
        }
    }
    let sigma = if model.n_joints() == IIWA_TORQUE_SIGMA.len() {
        IIWA_TORQUE_SIGMA.to_vec()
    } else {
        return Err("eval uses the iiwa noise of Table 4.8 and needs a 7-joint arm".into());
    };
    let mut out = String::new();
    let mut csv = String::from(
        "method,link,cases,df_nearest_mean_n,df_nearest_std_n,df_nearest_max_n,dp_nearest_mean_mm,\
         dp_nearest_std_mm,dp_nearest_max_mm,dp_selected_mean_mm,df_selected_mean_n,wrong_link_pct,fail_pct,undetected_pct,tc_mean_us\n",
    );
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
    for &method_arg in &options.methods {
        let method = match method_arg {
            MethodArg::Conventional => Method::Conventional,
            MethodArg::Enhanced => Method::Enhanced,
            MethodArg::Approach1 => Method::Approach1,
        };
        // Every case is an independent contact: no history (Hypothesis 8) across them.
        let config = Config {
            method,
            history_length: 0,
            ..Config::default()
        };
        let mut estimator = Estimator::new(&model, config).map_err(|e| e.to_string())?;
        let mut sim = Simulator::new(&truth_model, options.seed);
        let mut reports: Vec<LinkReport> = options
            .links
            .iter()
            .map(|_| LinkReport::default())
            .collect();
        for i in 0..options.cases {
            let slot = i % options.links.len();
            let link = options.links[slot];
            let q = sim.random_configuration(0.0);
            let contact = sim
                .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
                .ok_or("link without surface")?;
            let mut tau = sim.torques(&q, &contact);
            if !options.noise_free {
                sim.add_noise(&mut tau, &sigma);
            }
            let start = Instant::now();
            let estimate = estimator.estimate(&q, &tau).map_err(|e| e.to_string())?;
            let elapsed = start.elapsed().as_secs_f64() * 1e6;
            let r = &mut reports[slot];
            r.cases += 1;
            r.micros.push(elapsed);
            match (nearest_in_set(estimate, &contact), estimate.selected()) {
                (Some((dp, df)), Some(selected)) => {
                    r.df_nearest.push(df);
                    r.dp_nearest.push(1e3 * dp);
                    r.dp_selected
                        .push(1e3 * (selected.point - contact.point).norm());
                    r.df_selected.push((selected.force - contact.force).norm());
                    if selected.link != link {
                        r.wrong_link += 1;
                    }
                }
                // All torques under the detection threshold (Table 4.4: a force through the shoulder point,
                // or along the axes it crosses, moves no joint): not a failure to solve.
                _ if estimate.kind() == Kind::NoContact => r.undetected += 1,
                _ => r.failed += 1,
            }
        }
        for (r, link) in reports.iter().zip(&options.links) {
            let v = r.row();
            let _ = writeln!(
                csv,
                "{},{link},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{:.3}",
                method.as_str(),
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
            let _ = writeln!(
                out,
                "| {method:?} | {link} | {} | {:.2} / {:.2} / {:.1} | {:.2} / {:.2} / {:.1} | {:.2} | {:.2} | {:.1} | {:.1} | {:.1} | {:.1} |",
                r.cases, v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11],
            );
        }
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

    /// The CSV rows as (method, link, column name → value).
    fn table(csv: &str) -> Vec<std::collections::HashMap<String, String>> {
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        lines
            .map(|l| {
                header
                    .iter()
                    .zip(l.split(','))
                    .map(|(h, v)| (h.to_string(), v.to_string()))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn noise_free_contacts_are_recovered_and_noise_degrades_them() {
        let dir = std::env::temp_dir().join(format!("contactid-eval-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let run_with = |noise_free: bool| {
            let csv = dir.join(format!("eval-{noise_free}.csv"));
            run(&Options {
                robot: None,
                // The same mesh for truth and estimate: without noise the recovery is then exact.
                truth: Some(assets::iiwa14_2k_urdf()),
                cases: 60,
                links: vec![5, 6, 7],
                methods: vec![MethodArg::Enhanced],
                noise_free,
                seed: 3,
                markdown: None,
                csv: Some(csv.clone()),
            })
            .unwrap();
            table(&std::fs::read_to_string(csv).unwrap())
        };
        let exact = run_with(true);
        let noisy = run_with(false);
        assert_eq!(exact.len(), 3);
        for (e, n) in exact.iter().zip(&noisy) {
            let value = |row: &std::collections::HashMap<String, String>, key: &str| -> f64 {
                row[key].parse().unwrap()
            };
            assert_eq!(value(e, "cases"), 20.0);
            assert_eq!(value(e, "fail_pct"), 0.0, "{e:?}");
            assert!(value(e, "dp_nearest_max_mm") < 1e-3, "{e:?}");
            assert!(value(e, "df_nearest_max_n") < 1e-3, "{e:?}");
            // Table 4.8 noise moves the point by millimetres, not by nothing and not by the link size.
            let dp = value(n, "dp_nearest_mean_mm");
            assert!(dp > 0.05 && dp < 50.0, "{n:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
