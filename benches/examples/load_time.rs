//! The time a URDF takes to load into a `RobotModel`, meshes and surfaces included: the median of `RUNS`
//! loads, in one process, with each link's face counts.
//!
//! Run: `cargo run --release -p contact-benches --example load_time -- URDF [NAME=DIR …] [--runs RUNS]
//! [--tip-link TIP]`, `NAME=DIR` mapping `package://NAME/…` to DIR.

use std::path::PathBuf;
use std::time::Instant;

use contact_core::model::{ModelOptions, RobotModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let urdf = PathBuf::from(
        args.next()
            .ok_or("usage: load_time URDF [NAME=DIR …] [--runs RUNS]")?,
    );
    let mut options = ModelOptions::default();
    let mut runs = 3;
    while let Some(arg) = args.next() {
        if arg == "--runs" {
            runs = args.next().ok_or("--runs needs a count")?.parse()?;
        } else if arg == "--tip-link" {
            options.tip_link = Some(args.next().ok_or("--tip-link needs a link")?);
        } else {
            let (name, dir) = arg.split_once('=').ok_or("a package path is NAME=DIR")?;
            options
                .package_paths
                .insert(name.to_owned(), PathBuf::from(dir));
        }
    }
    let mut seconds = Vec::with_capacity(runs);
    let mut model = None;
    for _ in 0..runs.max(1) {
        let start = Instant::now();
        model = Some(RobotModel::from_urdf(&urdf, &options)?);
        seconds.push(start.elapsed().as_secs_f64());
    }
    seconds.sort_by(f64::total_cmp);
    let model = model.ok_or("no run")?;
    let faces: Vec<usize> = (1..=model.n_joints())
        .map(|k| model.surface(k).map_or(0, |s| s.face_count()))
        .collect();
    println!(
        "{}: {} joints, median load {:.3} s over {} runs; faces per link {:?}",
        urdf.display(),
        model.n_joints(),
        seconds[seconds.len() / 2],
        seconds.len(),
        faces
    );
    Ok(())
}
