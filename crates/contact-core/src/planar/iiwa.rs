//! The planar KUKA LBR iiwa 14 of Fig. 3.7, cut from the bundled URDF and meshes.
//!
//! With the roll joints A1, A3, A5, A7 at zero the pitch joints A2, A4, A6 are parallel and the arm moves in
//! the plane through the base perpendicular to them. Fig. 3.7 gives that arm four joints (τ_1 … τ_4) and
//! §3.5.1 touches links 3 and 4, so the full-rank equilibrium (k ≥ 3) must cover both: the thesis does not
//! say which joint is the fourth. Here it is the base's mounting, a pivot at the base origin, so that
//!
//! | planar joint | at | planar link | iiwa links | length |
//! |---|---|---|---|---|
//! | 1 | base (pivot) | 1 | 0, 1 (base, shoulder) | 0.36 m |
//! | 2 | A2 | 2 | 2, 3 (upper arm) | 0.42 m |
//! | 3 | A4 | 3 | 4, 5 (forearm) | 0.40 m |
//! | 4 | A6 | 4 | 6, 7 (wrist, flange) | 0.126 m |
//!
//! with the lengths read from the URDF's joint origins (A6 → flange is A6 → A7 → `iiwa_link_ee`), q = 0 the
//! upright arm, and the planar angles turning about A2's axis (A4's and A6's turn the other way in the URDF,
//! so planar q_3, q_4 are −A4, −A6 where A2's axis is +y; the geometry does not depend on it).
//!
//! Each planar link's surface is its two iiwa links' meshes (`meshes_2k`) sliced by the plane of motion, as
//! the convex hull of the slice (the iiwa's links are convex in side view up to shallow waists at the
//! joints) simplified to at most 20 segments, the thesis's count.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::arm::{PlanarArm, PlanarArmError, Polyline};
use super::outline::{convex_hull, simplify, slice};

/// The segments of each link's outline (§3.5.1: "up to 20").
pub const IIWA_SEGMENTS: usize = 20;

/// Why the planar iiwa could not be cut from its URDF.
#[derive(Debug, thiserror::Error)]
pub enum PlanarIiwaError {
    /// A link's mesh file could not be read.
    #[error("cannot read `{}`: {source}", path.display())]
    Io {
        /// The mesh file's path.
        path: PathBuf,
        /// The reading error.
        source: std::io::Error,
    },
    /// The URDF could not be read or does not parse.
    #[error("malformed URDF `{}`: {message}", path.display())]
    Urdf {
        /// The URDF's path.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A link's mesh file does not parse.
    #[error("cannot parse mesh file `{}`: {message}", path.display())]
    Mesh {
        /// The mesh file's path.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The URDF is not the iiwa this preset expects.
    #[error("not the iiwa's planar geometry: {0}")]
    Geometry(String),
    /// The outlines cut from the meshes do not make a valid planar arm.
    #[error(transparent)]
    Arm(#[from] PlanarArmError),
}

impl PlanarArm {
    /// The planar iiwa 14 of Fig. 3.7 from the bundled `assets/iiwa/iiwa14_2k.urdf` (see the module docs).
    pub fn iiwa() -> Result<Self, PlanarIiwaError> {
        Self::iiwa_from_urdf(&crate::assets::iiwa14_2k_urdf())
    }

    /// The planar iiwa from an iiwa URDF (`iiwa_link_0` … `iiwa_link_7`, `iiwa_link_ee`, `iiwa_joint_1` …
    /// `iiwa_joint_7`) whose mesh paths are relative to it.
    pub fn iiwa_from_urdf(path: &Path) -> Result<Self, PlanarIiwaError> {
        let robot = urdf_rs::read_file(path).map_err(|e| PlanarIiwaError::Urdf {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let (poses, axes) = poses_at_zero(&robot)?;
        let pose = |name: &str| {
            poses
                .get(name)
                .copied()
                .ok_or_else(|| PlanarIiwaError::Geometry(format!("no link `{name}`")))
        };
        let axis = |name: &str| {
            axes.get(name)
                .copied()
                .ok_or_else(|| PlanarIiwaError::Geometry(format!("no joint `{name}`")))
        };
        let origin = |name: &str| pose(name).map(|p| Point3::from(p.translation.vector));
        // Joints: the base, A2, A4, A6 (the origins of links 2, 4, 6), then the flange.
        let joints = [
            origin("iiwa_link_0")?,
            origin("iiwa_link_2")?,
            origin("iiwa_link_4")?,
            origin("iiwa_link_6")?,
            origin("iiwa_link_ee")?,
        ];
        let (base, flange) = (joints[0], joints[4]);
        let normal = axis("iiwa_joint_2")?;
        for joint in ["iiwa_joint_4", "iiwa_joint_6"] {
            if axis(joint)?.cross(&normal).norm() > 1e-9 {
                return Err(PlanarIiwaError::Geometry(format!(
                    "`{joint}` is not parallel to `iiwa_joint_2` at q = 0"
                )));
            }
        }
        let along = (flange - base).normalize();
        let mut lengths = [0.0; 4];
        for (k, pair) in joints.windows(2).enumerate() {
            let link = pair[1] - pair[0];
            if link.cross(&along).norm() > 1e-9 || link.dot(&normal).abs() > 1e-9 {
                return Err(PlanarIiwaError::Geometry(format!(
                    "planar link {} is not along the upright arm",
                    k + 1
                )));
            }
            lengths[k] = link.norm();
        }
        let side = normal.cross(&along);
        let directory = path.parent().unwrap_or(Path::new("."));
        let mut surfaces = Vec::with_capacity(4);
        for (k, joint) in joints.iter().take(4).enumerate() {
            let mut triangles = Vec::new();
            for link in [2 * k, 2 * k + 1] {
                let name = format!("iiwa_link_{link}");
                append_triangles(&robot, &name, pose(&name)?, directory, &mut triangles)?;
            }
            let points = slice(triangles, joint, &normal, (&along, &side));
            let outline = simplify(convex_hull(points), IIWA_SEGMENTS);
            if outline.len() < 3 {
                return Err(PlanarIiwaError::Geometry(format!(
                    "the meshes of planar link {} do not cross the plane of motion",
                    k + 1
                )));
            }
            surfaces.push(Polyline::closed(outline));
        }
        Ok(PlanarArm::new(&lengths, surfaces, None)?)
    }
}

/// The world pose of every link and the world axis of every joint at q = 0, from the root down.
type PosesAndAxes = (
    HashMap<String, Isometry3<f64>>,
    HashMap<String, Vector3<f64>>,
);

fn poses_at_zero(robot: &urdf_rs::Robot) -> Result<PosesAndAxes, PlanarIiwaError> {
    let mut poses = HashMap::from([("iiwa_link_0".to_string(), Isometry3::identity())]);
    let mut axes = HashMap::new();
    // A chain lists parents first; a few passes cover any order.
    for _ in 0..robot.joints.len() {
        for joint in &robot.joints {
            if let Some(parent) = poses.get(&joint.parent.link).copied() {
                let placed = parent * isometry(&joint.origin);
                axes.insert(
                    joint.name.clone(),
                    placed.rotation * Vector3::from(*joint.axis.xyz),
                );
                poses.insert(joint.child.link.clone(), placed);
            }
        }
    }
    Ok((poses, axes))
}

fn isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [roll, pitch, yaw] = *pose.rpy;
    // URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll), which from_euler_angles builds.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// The world triangles of the visual meshes of link `name` at `pose`.
fn append_triangles(
    robot: &urdf_rs::Robot,
    name: &str,
    pose: Isometry3<f64>,
    directory: &Path,
    triangles: &mut Vec<[Point3<f64>; 3]>,
) -> Result<(), PlanarIiwaError> {
    let Some(link) = robot.links.iter().find(|l| l.name == name) else {
        return Err(PlanarIiwaError::Geometry(format!("no link `{name}`")));
    };
    for visual in &link.visual {
        let urdf_rs::Geometry::Mesh { filename, scale } = &visual.geometry else {
            continue;
        };
        let path = directory.join(filename);
        let bytes = std::fs::read(&path).map_err(|source| PlanarIiwaError::Io {
            path: path.clone(),
            source,
        })?;
        // The parser can panic on malformed data: that is a parse error here.
        let parsed = std::panic::catch_unwind(|| {
            mesh_loader::Loader::default().load_from_slice(&bytes, &path)
        });
        let scene = match parsed {
            Ok(Ok(scene)) => scene,
            Ok(Err(e)) => {
                return Err(PlanarIiwaError::Mesh {
                    path,
                    message: e.to_string(),
                });
            }
            Err(_) => {
                return Err(PlanarIiwaError::Mesh {
                    path,
                    message: "the mesh parser failed on malformed data".into(),
                });
            }
        };
        let scale = scale.as_ref().map_or([1.0; 3], |s| **s);
        let placed = pose * isometry(&visual.origin);
        for mesh in &scene.meshes {
            let vertex = |i: u32| {
                mesh.vertices.get(i as usize).map(|v| {
                    let local = Point3::new(
                        scale[0] * f64::from(v[0]),
                        scale[1] * f64::from(v[1]),
                        scale[2] * f64::from(v[2]),
                    );
                    placed * local
                })
            };
            for face in &mesh.faces {
                if let [Some(a), Some(b), Some(c)] = face.map(vertex) {
                    triangles.push([a, b, c]);
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lengths are the iiwa 14's (SOURCE.md), each outline is as thick as the iiwa's links and spans
    /// most of its link, with at most the thesis's 20 segments.
    #[test]
    fn the_planar_iiwa_has_the_iiwa_14_geometry() {
        let arm = PlanarArm::iiwa().unwrap();
        let expected = [0.36, 0.42, 0.40, 0.126];
        for (l, e) in arm.link_lengths().iter().zip(expected) {
            assert!((l - e).abs() < 1e-12, "{:?}", arm.link_lengths());
        }
        for link in 1..=4 {
            let nodes = arm.surface(link).unwrap().nodes();
            assert!(
                nodes.len() <= IIWA_SEGMENTS && nodes.len() >= 8,
                "link {link}: {}",
                nodes.len()
            );
            let (min_y, max_y) = nodes
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.y), b.max(p.y)));
            let max_x = nodes.iter().map(|p| p.x).fold(f64::MIN, f64::max);
            // The iiwa's links are 0.13–0.26 m thick in side view.
            assert!(min_y < -0.04 && max_y > 0.04, "link {link}: {nodes:?}");
            let min_x = nodes.iter().map(|p| p.x).fold(f64::MAX, f64::min);
            // The housings of the next joint belong to the next iiwa link, so a link's outline stops short
            // of its far joint (by 2–9 cm).
            assert!(
                min_x < 0.01 && max_x > 0.7 * expected[link - 1],
                "link {link}: {nodes:?}"
            );
        }
    }
}
