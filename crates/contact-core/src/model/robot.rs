//! `RobotModel`: joints, limits and link surfaces Ω_k (1.14)–(1.15) of an n-dof revolute serial chain.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use super::ModelError;
use super::inertia::Inertia;
use super::io::mesh_files::{Disk, MeshFiles};
use super::io::urdf::{self, ChainRequest, MeshSource};
use super::surface::{LinkSurface, SurfaceOptions};
use crate::error::EstimateError;

/// Upper bound on the number of moving joints; fixed-size workspaces are dimensioned by it.
pub const MAX_JOINTS: usize = 8;

/// A revolute joint in its parent body frame at q = 0.
#[derive(Clone, Debug)]
pub struct Joint {
    /// The URDF name of the joint.
    pub name: String,
    /// Joint frame in the previous moving body (the base for joint 1).
    pub placement: Isometry3<f64>,
    /// Unit axis e_i in the joint frame.
    pub axis: Vector3<f64>,
    /// Lower position limit \[rad\]; −∞ for a continuous joint.
    pub lower: f64,
    /// Upper position limit \[rad\]; +∞ for a continuous joint.
    pub upper: f64,
}

/// How to build a [`RobotModel`] from a URDF.
#[derive(Clone, Debug, Default)]
pub struct ModelOptions {
    /// Root of the chain; default: the URDF's unique root link.
    pub base_link: Option<String>,
    /// End of the chain; default: the end of the one chain of moving joints from the base (see
    /// [`ModelError::AmbiguousTip`] for a URDF with several).
    pub tip_link: Option<String>,
    /// `package://NAME/…` → folder holding package NAME.
    pub package_paths: HashMap<String, PathBuf>,
    /// Which URDF geometry becomes the touchable surface Ω_k (default: `<visual>`).
    pub mesh_source: MeshSource,
    /// How each link's mesh becomes its surface (the visibility test of internal faces).
    pub surface: SurfaceOptions,
}

/// Immutable kinematic and geometric model. Link index k runs 1..=n as in the thesis; body k is moved by joint k.
#[derive(Clone, Debug)]
pub struct RobotModel {
    name: String,
    base_link: String,
    tip_link: String,
    joints: Vec<Joint>,
    link_names: Vec<String>,
    surfaces: Vec<Option<LinkSurface>>,
    /// `inertias[k - 1]`: body k's inertia in its own frame (the frame of joint k).
    inertias: Vec<Inertia>,
}

impl RobotModel {
    /// Parse a URDF file; relative mesh paths resolve against its folder.
    pub fn from_urdf(path: &Path, options: &ModelOptions) -> Result<Self, ModelError> {
        let xml = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base_dir = path.parent().unwrap_or(Path::new("."));
        Self::from_urdf_str(&xml, base_dir, options)
    }

    /// Parse URDF text; relative mesh paths resolve against `base_dir`, and `package://` URIs of packages
    /// `options` does not map through the environment's `ROS_PACKAGE_PATH`, then against `base_dir`.
    pub fn from_urdf_str(
        xml: &str,
        base_dir: &Path,
        options: &ModelOptions,
    ) -> Result<Self, ModelError> {
        let ros_package_path: Vec<PathBuf> = std::env::var_os("ROS_PACKAGE_PATH")
            .map(|folders| std::env::split_paths(&folders).collect())
            .unwrap_or_default();
        let disk = Disk {
            package_paths: &options.package_paths,
            ros_package_path: &ros_package_path,
            base_dir,
        };
        Self::build(xml, &MeshFiles::Disk(disk), options)
    }

    /// Parse URDF text whose meshes are given in memory, no file read: `meshes` holds
    /// `(<mesh filename>, file bytes)`, the filename exactly as the URDF writes it (`"meshes/link_1.stl"`,
    /// `"package://arm/meshes/link_1.stl"`), the format told by its extension as for a file. The model equals
    /// the one [`RobotModel::from_urdf`] builds from the same files. `options.package_paths` is not used; a
    /// mesh the URDF names and `meshes` lacks is an error naming its link and filename.
    pub fn from_urdf_in_memory(
        xml: &str,
        meshes: &[(&str, &[u8])],
        options: &ModelOptions,
    ) -> Result<Self, ModelError> {
        Self::build(xml, &MeshFiles::InMemory(meshes), options)
    }

    fn build(
        xml: &str,
        mesh_files: &MeshFiles,
        options: &ModelOptions,
    ) -> Result<Self, ModelError> {
        let chain = urdf::parse_chain(
            xml,
            &ChainRequest {
                base_link: options.base_link.as_deref(),
                tip_link: options.tip_link.as_deref(),
                mesh_files,
                mesh_source: options.mesh_source,
            },
        )?;
        if chain.joints.len() > MAX_JOINTS {
            return Err(ModelError::TooManyJoints {
                found: chain.joints.len(),
                max: MAX_JOINTS,
            });
        }
        // Links are independent, and their surfaces (the visibility test's rays) are most of the load time.
        let surfaces = chain
            .joints
            .par_iter()
            .zip(&chain.meshes)
            .map(|(joint, meshes)| match meshes.as_slice() {
                [] => Ok(None),
                parts => LinkSurface::from_decoded_parts(
                    parts
                        .iter()
                        .map(|m| Ok((mesh_files.decode(&m.path)?, &m.origin, m.scale))),
                    &options.surface,
                )
                .map(Some)
                .map_err(|source| ModelError::Surface {
                    link: joint.child_link.clone(),
                    source,
                }),
            })
            .collect::<Vec<_>>()
            // The first failing link in chain order, whichever thread finished first.
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            name: chain.robot_name,
            base_link: chain.base_link,
            tip_link: chain.tip_link,
            link_names: chain.joints.iter().map(|j| j.child_link.clone()).collect(),
            joints: chain
                .joints
                .into_iter()
                .map(|j| Joint {
                    name: j.name,
                    placement: j.placement,
                    axis: j.axis,
                    lower: j.lower,
                    upper: j.upper,
                })
                .collect(),
            surfaces,
            inertias: chain.inertias,
        })
    }

    /// The KUKA LBR iiwa 14 R820 with its full-resolution visual meshes (~110 000 triangles), compiled in
    /// (crate `contact-assets`): no file is read, so it works wherever the crate is built. Equal to
    /// [`RobotModel::from_urdf`] of `assets/iiwa/iiwa14.urdf`.
    pub fn iiwa14() -> Result<Self, ModelError> {
        let iiwa = &contact_assets::iiwa14::MESHES;
        Self::from_urdf_in_memory(contact_assets::iiwa14::URDF, iiwa, &ModelOptions::default())
    }

    /// The iiwa 14 with the ~2000-triangle meshes (p99 deviation ≤ 1 mm from the full ones), compiled in as
    /// [`RobotModel::iiwa14`] is. Equal to [`RobotModel::from_urdf`] of `assets/iiwa/iiwa14_2k.urdf`.
    pub fn iiwa14_2k() -> Result<Self, ModelError> {
        let iiwa = &contact_assets::iiwa14::MESHES_2K;
        Self::from_urdf_in_memory(
            contact_assets::iiwa14::URDF_2K,
            iiwa,
            &ModelOptions::default(),
        )
    }

    /// The URDF's robot name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The URDF name of the chain's root link (the base, body 0).
    pub fn base_link(&self) -> &str {
        &self.base_link
    }
    /// The URDF name of the chain's last link (fixed links after the last moving joint included).
    pub fn tip_link(&self) -> &str {
        &self.tip_link
    }
    /// Number of moving joints n.
    pub fn n_joints(&self) -> usize {
        self.joints.len()
    }
    /// The moving joints 1..=n in chain order (index 0 is joint 1).
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// URDF names of moving links 1..=n (index 0 is link 1).
    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }
    /// Surface Ω_k of link k (1-based); `None` if k is out of range or the link has no mesh.
    pub fn surface(&self, k: usize) -> Option<&LinkSurface> {
        self.surfaces.get(k.checked_sub(1)?)?.as_ref()
    }

    /// Inertia of body k (1-based) in its own frame; `None` if k is out of range.
    pub fn inertia(&self, k: usize) -> Option<&Inertia> {
        self.inertias.get(k.checked_sub(1)?)
    }

    /// Replaces body k's inertia (URDF inertials are often rough; identified parameters go here).
    pub fn set_inertia(&mut self, k: usize, inertia: Inertia) -> Result<(), ModelError> {
        let n = self.inertias.len();
        let link = self.link_names.get(k.wrapping_sub(1)).cloned();
        let (Some(link), Some(slot)) = (link, self.inertias.get_mut(k.wrapping_sub(1))) else {
            return Err(ModelError::Urdf(format!("no body {k}: the chain has {n}")));
        };
        inertia
            .validate()
            .map_err(|source| ModelError::Inertia { link, source })?;
        *slot = inertia;
        Ok(())
    }

    /// Replaces the inertias of the bodies named in `xml`, a URDF fragment whose `<link name="…">` elements
    /// carry `<inertial>` only, bare or inside a `<robot>`: each names a moving link of the chain and gives
    /// the whole body's inertia (everything rigidly attached to it) in that link's frame. Unknown link
    /// names, non-physical inertias and a fragment that changes no inertia (no link, or each the model's
    /// own already) are errors; bodies not named keep their inertia. On error the model is unchanged.
    pub fn override_inertias(&mut self, xml: &str) -> Result<(), ModelError> {
        let robot = urdf_rs::read_from_string(&as_robot(xml))
            .map_err(|e| ModelError::Urdf(e.to_string()))?;
        // All checked before any is set, so that an error leaves the model as it was.
        let mut updates = Vec::with_capacity(robot.links.len());
        for link in &robot.links {
            let k = self
                .link_names
                .iter()
                .position(|name| *name == link.name)
                .ok_or_else(|| {
                    ModelError::InertiaFragment(format!(
                        "'{}' is not a moving link of the chain",
                        link.name
                    ))
                })?;
            let inertia = urdf::inertial(&link.inertial);
            inertia.validate().map_err(|source| ModelError::Inertia {
                link: link.name.clone(),
                source,
            })?;
            updates.push((k, inertia));
        }
        if updates
            .iter()
            .all(|&(k, inertia)| self.inertias[k] == inertia)
        {
            return Err(ModelError::InertiaFragment(match updates.len() {
                0 => "it names no link: give <link name=\"…\"><inertial>…</inertial></link> elements, \
                      bare or inside <robot>"
                    .to_string(),
                _ => "it changes nothing: every inertia it gives is the model's already".to_string(),
            }));
        }
        for (k, inertia) in updates {
            self.inertias[k] = inertia;
        }
        Ok(())
    }

    /// Checks that q has n finite entries inside the joint limits widened by `limit_tolerance` \[rad\]
    /// (`f64::INFINITY` checks length and finiteness only).
    pub fn check_configuration(
        &self,
        q: &[f64],
        limit_tolerance: f64,
    ) -> Result<(), EstimateError> {
        let n = self.joints.len();
        if q.len() != n {
            return Err(EstimateError::QLength {
                expected: n,
                got: q.len(),
            });
        }
        if let Some((index, &value)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EstimateError::QNotFinite { index, value });
        }
        for (index, (&value, j)) in q.iter().zip(&self.joints).enumerate() {
            if value < j.lower - limit_tolerance || value > j.upper + limit_tolerance {
                return Err(EstimateError::JointLimit {
                    index,
                    value,
                    lower: j.lower,
                    upper: j.upper,
                });
            }
        }
        Ok(())
    }
}

/// `xml` with a `<robot>` root: bare `<link>` elements (the fragment `--inertias` documents, one or several)
/// are wrapped in one, which the URDF reader needs to see them; a `<robot>` document is left as it is.
fn as_robot(xml: &str) -> std::borrow::Cow<'_, str> {
    let mut rest = xml.trim_start();
    // Past the XML declaration and comments to the first element.
    loop {
        let skipped = [("<?", "?>"), ("<!--", "-->")]
            .iter()
            .find_map(|(open, close)| {
                rest.strip_prefix(open)
                    .and_then(|r| r.find(close).map(|end| &r[end + close.len()..]))
            });
        match skipped {
            Some(after) => rest = after.trim_start(),
            None => break,
        }
    }
    if rest.starts_with("<robot") {
        std::borrow::Cow::Borrowed(xml)
    } else {
        std::borrow::Cow::Owned(format!("<robot name=\"inertias\">{rest}</robot>"))
    }
}
