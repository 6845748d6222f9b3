//! Mesh bytes → triangles: STL, OBJ or COLLADA (DAE), the format told by the name's extension (as
//! mesh-loader reads it), every sub-mesh merged into one list, still in the mesh's own frame and units.
//! Bytes only: where they come from is [`super::mesh_files`]'s concern.

use std::path::{Path, PathBuf};

use nalgebra::Point3;

use super::super::surface::{MeshInput, SurfaceError};

/// The triangles of one mesh file, its sub-meshes merged, in the mesh frame.
pub(crate) struct DecodedMesh {
    /// The name it was decoded under: its path on disk, or its URI in memory (for error messages).
    pub name: PathBuf,
    pub vertices: Vec<Point3<f64>>,
    /// Counter-clockwise seen from outside, as the file gives them; indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
}

/// The triangles of the mesh file `bytes`, whose format `name`'s extension tells (`.stl`, `.obj`, `.dae`).
pub(crate) fn decode(bytes: &[u8], name: &Path) -> Result<DecodedMesh, SurfaceError> {
    let scene = parse(bytes, name)?;
    merge_sub_meshes(&scene.meshes, name)
}

/// Parse a mesh file with mesh-loader, turning its panics into parse errors.
///
/// Its COLLADA reader indexes without bounds checks (`<p>0 1 7</p>` over three positions panics
/// inside it), and a malformed file must not take the caller down, so the parser runs under
/// `catch_unwind`. This cannot help in a binary built with `panic = "abort"`.
///
/// The files an OBJ names (`mtllib` materials) are not read: a surface needs no material, and the mesh's
/// bytes are then all that decoding touches, whether they came from a file or from memory.
fn parse(bytes: &[u8], path: &Path) -> Result<mesh_loader::Scene, SurfaceError> {
    let no_files =
        |_: &Path| -> std::io::Result<Vec<u8>> { Err(std::io::ErrorKind::Unsupported.into()) };
    let parsed = std::panic::catch_unwind(|| {
        mesh_loader::Loader::default().load_from_slice_with_reader(bytes, path, no_files)
    });
    let message = match parsed {
        Ok(Ok(scene)) => return Ok(scene),
        Ok(Err(err)) => err.to_string(),
        Err(payload) => {
            let detail = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            format!("the mesh parser failed on malformed data ({detail})")
        }
    };
    Err(SurfaceError::Parse {
        path: path.to_path_buf(),
        message,
    })
}

/// Concatenate the sub-meshes of a scene into one vertex and face list.
///
/// Done here rather than with `mesh_loader::Mesh::merge`, which offsets each sub-mesh by its last
/// face's last index instead of its vertex count. Indices are checked per sub-mesh, before
/// offsetting, so a bad index cannot silently land in a neighbouring sub-mesh.
fn merge_sub_meshes(
    meshes: &[mesh_loader::Mesh],
    name: &Path,
) -> Result<DecodedMesh, SurfaceError> {
    let source = MeshInput::File(name.to_path_buf());
    let mut raw = DecodedMesh {
        name: name.to_path_buf(),
        vertices: Vec::with_capacity(meshes.iter().map(|m| m.vertices.len()).sum()),
        faces: Vec::with_capacity(meshes.iter().map(|m| m.faces.len()).sum()),
    };
    for m in meshes {
        let count = raw.vertices.len() + m.vertices.len();
        if count > u32::MAX as usize {
            return Err(SurfaceError::TooLarge {
                mesh: source.clone(),
                what: "vertices",
                count,
            });
        }
        let offset = raw.vertices.len() as u32;
        for f in &m.faces {
            if let Some(&index) = f.iter().find(|&&i| i as usize >= m.vertices.len()) {
                return Err(SurfaceError::IndexOutOfRange {
                    mesh: source.clone(),
                    face: raw.faces.len(),
                    index,
                    vertex_count: m.vertices.len(),
                });
            }
            raw.faces.push(f.map(|i| i + offset));
        }
        let as_f64 = |v: &[f32; 3]| Point3::from(v.map(f64::from));
        raw.vertices.extend(m.vertices.iter().map(as_f64));
    }
    Ok(raw)
}
