//! URDF → serial chain of revolute joints (thesis §1.3.2: "a general n-dof serial manipulator … connected
//! by n revolute joints").
//!
//! Fixed joints are folded into the body they hang from, so the chain only holds moving joints; every URDF
//! link rigidly attached to moving body k contributes its visual meshes to the surface Ω_k (1.14).
//!
//! Without a tip the arm is found: the one chain of moving (revolute or continuous) joints from the base.
//! Branches of fixed or prismatic joints only — frames, fingers, tool points — are not the arm; they fold
//! into the last body at zero displacement, so a gripper stays touchable. Two branches that both hold moving
//! joints are a real choice, which the caller makes ([`ModelError::AmbiguousTip`]).
//!
//! This reads URDF text only: each `<mesh filename>` is located through [`MeshFiles`] (on disk, or among
//! meshes in memory) and read later, when the link surfaces are built.

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::super::ModelError;
use super::super::inertia::Inertia;
use super::mesh_files::MeshFiles;

/// One moving joint of the chain, expressed relative to the previous moving body.
#[derive(Clone, Debug)]
pub(crate) struct ChainJoint {
    pub name: String,
    /// Pose of the joint frame in the frame of the previous moving body (or the base), q = 0.
    pub placement: Isometry3<f64>,
    /// Unit rotation axis in the joint frame.
    pub axis: Vector3<f64>,
    pub lower: f64,
    pub upper: f64,
    /// URDF name of the link this joint moves.
    pub child_link: String,
}

/// A mesh attached to a moving body, already expressed in that body's frame.
#[derive(Clone, Debug)]
pub(crate) struct BodyMesh {
    /// Where [`MeshFiles::locate`] found the mesh: its path on disk, or its URI among meshes in memory.
    pub path: PathBuf,
    pub origin: Isometry3<f64>,
    pub scale: Vector3<f64>,
}

/// Which URDF geometry becomes the touchable surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MeshSource {
    /// `<visual>`: the surface a person sees and touches (default).
    #[default]
    Visual,
    /// `<collision>`: usually coarser.
    Collision,
}

#[derive(Clone, Debug)]
pub(crate) struct Chain {
    pub robot_name: String,
    pub base_link: String,
    pub tip_link: String,
    pub joints: Vec<ChainJoint>,
    /// `meshes[k]` belongs to moving body k+1.
    pub meshes: Vec<Vec<BodyMesh>>,
    /// `inertias[k]`: the inertials of every link rigidly attached to moving body k+1, in its frame.
    pub inertias: Vec<Inertia>,
}

pub(crate) struct ChainRequest<'a> {
    pub base_link: Option<&'a str>,
    pub tip_link: Option<&'a str>,
    /// Where the meshes the URDF names are.
    pub mesh_files: &'a MeshFiles<'a>,
    pub mesh_source: MeshSource,
}

pub(crate) fn pose_to_isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [r, p, yaw] = *pose.rpy;
    // URDF rpy is fixed-axis X-Y-Z, i.e. R = Rz(yaw) · Ry(pitch) · Rx(roll), which is what from_euler_angles builds.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

/// A link's `<inertial>` in the link frame.
pub(crate) fn inertial(i: &urdf_rs::Inertial) -> Inertia {
    let entries = [
        i.inertia.ixx,
        i.inertia.ixy,
        i.inertia.ixz,
        i.inertia.iyy,
        i.inertia.iyz,
        i.inertia.izz,
    ];
    Inertia::from_urdf(i.mass.value, &pose_to_isometry(&i.origin), entries)
}

pub(crate) fn parse_chain(xml: &str, req: &ChainRequest) -> Result<Chain, ModelError> {
    let robot = urdf_rs::read_from_string(xml).map_err(|e| ModelError::Urdf(e.to_string()))?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        // A tree: the walks below rely on one parent per link.
        if let Some(other) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(ModelError::Urdf(format!(
                "link '{}' is the child of two joints, '{}' and '{}'",
                j.child.link, other.name, j.name
            )));
        }
    }
    for j in &robot.joints {
        for end in [&j.parent.link, &j.child.link] {
            if !links.contains_key(end.as_str()) {
                return Err(ModelError::Urdf(format!(
                    "joint '{}' refers to unknown link '{}'",
                    j.name, end
                )));
            }
        }
    }

    let base = match req.base_link {
        Some(b) => known_link(&links, b)?,
        None => {
            let roots: Vec<&str> = robot
                .links
                .iter()
                .map(|l| l.name.as_str())
                .filter(|n| !parent_joint.contains_key(n))
                .collect();
            match roots.as_slice() {
                [root] => *root,
                _ => {
                    return Err(ModelError::Urdf(format!(
                        "expected one root link, found {roots:?}; choose the base link"
                    )));
                }
            }
        }
    };
    let tip = match req.tip_link {
        Some(t) => known_link(&links, t)?,
        None => JointTree::new(&robot).arm_tip(base)?,
    };

    // Walk tip → base through parents, then reverse.
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    let mut cursor = tip;
    while cursor != base {
        let j = parent_joint.get(cursor).ok_or_else(|| {
            ModelError::Urdf(format!("link '{tip}' is not below base link '{base}'"))
        })?;
        path.push(j);
        cursor = j.parent.link.as_str();
        if path.len() > robot.joints.len() {
            return Err(ModelError::Urdf("the joint graph has a cycle".into()));
        }
    }
    path.reverse();
    let on_path: std::collections::HashSet<&str> = path.iter().map(|j| j.name.as_str()).collect();

    let mut joints = Vec::new();
    let mut meshes: Vec<Vec<BodyMesh>> = Vec::new();
    let mut inertias: Vec<Inertia> = Vec::new();
    let mut accumulated = Isometry3::identity();
    for j in &path {
        let placement = accumulated * pose_to_isometry(&j.origin);
        match &j.joint_type {
            urdf_rs::JointType::Fixed => accumulated = placement,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let axis = Vector3::from(*j.axis.xyz);
                let norm = axis.norm();
                if !(norm.is_finite() && norm > 1e-9) {
                    return Err(ModelError::Urdf(format!(
                        "joint '{}' has a zero axis",
                        j.name
                    )));
                }
                let (lower, upper) = if j.joint_type == urdf_rs::JointType::Continuous {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (j.limit.lower, j.limit.upper)
                };
                if lower.is_nan() || upper.is_nan() || lower > upper {
                    return Err(ModelError::Urdf(format!(
                        "joint '{}' has limits lower {lower} > upper {upper}",
                        j.name
                    )));
                }
                joints.push(ChainJoint {
                    name: j.name.clone(),
                    placement,
                    axis: axis / norm,
                    lower,
                    upper,
                    child_link: j.child.link.clone(),
                });
                meshes.push(Vec::new());
                inertias.push(Inertia::ZERO);
                accumulated = Isometry3::identity();
            }
            other => {
                return Err(ModelError::Urdf(format!(
                    "joint '{}' is {other:?}; only revolute, continuous and fixed joints are supported",
                    j.name
                )));
            }
        }
        if let (Some(body), Some(inertia)) = (meshes.last_mut(), inertias.last_mut()) {
            // The child link of this joint sits at `accumulated` in the current moving body.
            let link = &j.child.link;
            let parts = RigidParts {
                robot: &robot,
                links: &links,
                on_path: &on_path,
                req,
            };
            parts.collect(link, &accumulated, body, inertia)?;
        }
    }
    if joints.is_empty() {
        return Err(ModelError::Urdf(format!(
            "no revolute joint between '{base}' and '{tip}'"
        )));
    }
    Ok(Chain {
        robot_name: robot.name.clone(),
        base_link: base.to_owned(),
        tip_link: tip.to_owned(),
        joints,
        meshes,
        inertias,
    })
}

fn known_link<'a>(
    links: &HashMap<&'a str, &urdf_rs::Link>,
    name: &str,
) -> Result<&'a str, ModelError> {
    links
        .get_key_value(name)
        .map(|(k, _)| *k)
        .ok_or_else(|| ModelError::Urdf(format!("no link named '{name}'")))
}

fn moves(joint: &urdf_rs::Joint) -> bool {
    matches!(
        joint.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
    )
}

/// The joints hanging below each link. Walks are bounded by the joint count, so that a cyclic joint graph
/// stays finite (the walk from the tip then reports the cycle).
struct JointTree<'a> {
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    depth: usize,
}

impl<'a> JointTree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Self {
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        Self {
            children,
            depth: robot.joints.len(),
        }
    }

    fn below(&self, link: &str) -> &[&'a urdf_rs::Joint] {
        self.children.get(link).map_or(&[], Vec::as_slice)
    }

    /// The joint moves, or a moving joint hangs below it.
    fn leads_to_moving(&self, joint: &urdf_rs::Joint, depth: usize) -> bool {
        moves(joint)
            || (depth > 0
                && self
                    .below(&joint.child.link)
                    .iter()
                    .any(|j| self.leads_to_moving(j, depth - 1)))
    }

    /// The tip of the one chain of moving joints from `base`: where the arm's last moving joint leaves
    /// its link, followed down any unbranched fixed links after it (flange, tool frame), so that the iiwa
    /// ends at `iiwa_link_ee` and a Panda with its hand at `panda_hand`.
    fn arm_tip(&self, base: &'a str) -> Result<&'a str, ModelError> {
        let mut cursor = base;
        for _ in 0..=self.depth {
            let branches: Vec<&urdf_rs::Joint> = self
                .below(cursor)
                .iter()
                .copied()
                .filter(|j| self.leads_to_moving(j, self.depth))
                .collect();
            match branches.as_slice() {
                [only] => cursor = only.child.link.as_str(),
                [] => {
                    for _ in 0..self.depth {
                        match self.below(cursor) {
                            [only] if only.joint_type == urdf_rs::JointType::Fixed => {
                                cursor = only.child.link.as_str();
                            }
                            _ => break,
                        }
                    }
                    return Ok(cursor);
                }
                many => {
                    let mut tips = Vec::new();
                    for j in many {
                        self.last_moving_links(j, self.depth, &mut tips);
                    }
                    return Err(ModelError::AmbiguousTip {
                        link: cursor.to_owned(),
                        tips,
                    });
                }
            }
        }
        Err(ModelError::Urdf("the joint graph has a cycle".into()))
    }

    /// The links where a chain of moving joints through `joint` ends: the candidate tips of its branch.
    fn last_moving_links(&self, joint: &urdf_rs::Joint, depth: usize, tips: &mut Vec<String>) {
        let before = tips.len();
        if depth > 0 {
            for j in self.below(&joint.child.link) {
                self.last_moving_links(j, depth - 1, tips);
            }
        }
        if tips.len() == before && moves(joint) {
            tips.push(joint.child.link.clone());
        }
    }
}

/// What rigidly belongs to a moving body: a link and every link hanging from it through fixed joints that
/// are not on the chain path, and through prismatic ones at zero displacement (a gripper's fingers).
struct RigidParts<'a> {
    robot: &'a urdf_rs::Robot,
    links: &'a HashMap<&'a str, &'a urdf_rs::Link>,
    on_path: &'a std::collections::HashSet<&'a str>,
    req: &'a ChainRequest<'a>,
}

impl RigidParts<'_> {
    /// Adds the meshes of `link` and its fixed descendants to `meshes` and their inertials to `inertia`,
    /// `link` having pose `link_in_body` in the body frame.
    fn collect(
        &self,
        link: &str,
        link_in_body: &Isometry3<f64>,
        meshes: &mut Vec<BodyMesh>,
        inertia: &mut Inertia,
    ) -> Result<(), ModelError> {
        let l = self.links[link];
        let geometries: Vec<(&urdf_rs::Pose, &urdf_rs::Geometry)> = match self.req.mesh_source {
            MeshSource::Visual => l.visual.iter().map(|v| (&v.origin, &v.geometry)).collect(),
            MeshSource::Collision => l
                .collision
                .iter()
                .map(|c| (&c.origin, &c.geometry))
                .collect(),
        };
        for (origin, geometry) in geometries {
            if let urdf_rs::Geometry::Mesh { filename, scale } = geometry {
                meshes.push(BodyMesh {
                    path: self.req.mesh_files.locate(filename)?,
                    origin: link_in_body * pose_to_isometry(origin),
                    scale: scale
                        .as_ref()
                        .map_or(Vector3::repeat(1.0), |s| Vector3::from(s.0)),
                });
            }
            // Primitive shapes (box, cylinder, sphere) are not link surfaces of the robots we model;
            // they are skipped rather than triangulated.
        }
        let own = inertial(&l.inertial);
        own.validate().map_err(|source| ModelError::Inertia {
            link: link.to_string(),
            source,
        })?;
        *inertia = inertia.combined(&own.transformed(link_in_body));
        for j in self.robot.joints.iter().filter(|j| {
            j.parent.link == link
                && matches!(
                    j.joint_type,
                    urdf_rs::JointType::Fixed | urdf_rs::JointType::Prismatic
                )
                && !self.on_path.contains(j.name.as_str())
        }) {
            let child_in_body = link_in_body * pose_to_isometry(&j.origin);
            self.collect(&j.child.link, &child_in_body, meshes, inertia)?;
        }
        Ok(())
    }
}
