use contact_core::sim::{ForceDirection, Simulator};
use contact_core::*;
fn main() {
    let link: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(5);
    let model = RobotModel::from_urdf(&assets::iiwa14_2k_urdf(), &ModelOptions::default()).unwrap();
    let truth = RobotModel::from_urdf(&assets::iiwa14_urdf(), &ModelOptions::default()).unwrap();
    let mut est = Estimator::new(
        &model,
        Config {
            history_length: 0,
            ..Config::default()
        },
    )
    .unwrap();
    let mut sim = Simulator::new(&truth, 1);
    let mut rows = vec![];
    for i in 0..400 {
        let q = sim.random_configuration(0.0);
        let c = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
            .unwrap();
        let mut tau = sim.torques(&q, &c);
        sim.add_noise(&mut tau, &IIWA_TORQUE_SIGMA);
        let e = est.estimate(&q, &tau).unwrap();
        let seg =
            |a: nalgebra::Vector3<f64>, b: nalgebra::Vector3<f64>, x: nalgebra::Vector3<f64>| {
                let ab = b - a;
                let u = if ab.norm_squared() > 0.0 {
                    ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (a + ab * u - x).norm()
            };
        let mut dp = f64::INFINITY;
        let mut df = f64::INFINITY;
        let mut dpl = String::new();
        for x in e.candidates() {
            let d = (x.point - c.point).norm();
            if d < dp {
                dp = d;
                dpl = format!("c{}{:?}", x.link, x.origin);
            }
            df = df.min((x.force - c.force).norm());
        }
        for s in e.segments() {
            let d = seg(s.a.coords, s.b.coords, c.point.coords);
            if d < dp {
                dp = d;
                dpl = format!("s{}d{}", s.link, s.rank_deficiency);
            }
            df = df.min(seg(s.force_a, s.force_b, c.force));
        }
        let inrange = e.k_range().is_some_and(|(a, b)| a <= link && link <= b);
        rows.push((
            dp * 1e3,
            df,
            i,
            format!(
                "{:?} kr {:?} in {} q4 {:.2} near {} tau {:?}",
                e.kind(),
                e.k_range(),
                inrange,
                q[3],
                dpl,
                tau.iter()
                    .map(|t| (t * 10.0).round() / 10.0)
                    .collect::<Vec<_>>()
            ),
        ));
    }
    let n = rows.len() as f64;
    println!(
        "mean dp {:.2} df {:.2}",
        rows.iter().map(|r| r.0).sum::<f64>() / n,
        rows.iter().map(|r| r.1).sum::<f64>() / n
    );
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    for r in rows.iter().take(12) {
        println!("dp {:7.1} df {:7.1} #{} {}", r.0, r.1, r.2, r.3);
    }
    rows.sort_by(|a, b| b.1.total_cmp(&a.1));
    for r in rows.iter().take(6) {
        println!("DF {:7.1} dp {:7.1} #{} {}", r.1, r.0, r.2, r.3);
    }
    // contribution of top 5% to mean
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    let top: f64 = rows.iter().take(20).map(|r| r.0).sum::<f64>() / n;
    println!("top-20 contribute {:.2} mm to the mean dp", top);
}
