//! A robot model's inputs read: URDF text into a serial chain ([`urdf`]), mesh bytes into triangles
//! ([`mesh`]), and the bytes of each mesh a URDF names found ([`mesh_files`]): on disk, or among meshes given
//! in memory, such as the iiwa compiled in from crate `contact-assets`. Parsing works on text and bytes;
//! reading files happens only at the edge, in `mesh_files` (meshes) and `RobotModel::from_urdf` (the URDF).

pub(crate) mod mesh;
pub(crate) mod mesh_files;
pub(crate) mod urdf;

pub use urdf::MeshSource;
