//! Where the bytes of the meshes a URDF names come from: files on disk, found as ROS users and pybullet
//! expect, or meshes given in memory (the bundled iiwa's, compiled in). This is the one place a robot
//! model's meshes are read from the file system; parsing works on the bytes ([`super::mesh`]).
//!
//! `package://NAME/…` URIs resolve through the caller's map, then through `ROS_PACKAGE_PATH`, then relative
//! to the URDF's folder; urdf-rs's own resolver shells out to ROS.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::super::ModelError;
use super::super::surface::SurfaceError;
use super::mesh::{DecodedMesh, decode};

/// Where the meshes of one URDF are.
pub(crate) enum MeshFiles<'a> {
    /// On disk.
    Disk(Disk<'a>),
    /// In memory: `(<mesh filename> as the URDF writes it, file bytes)`.
    InMemory(&'a [(&'a str, &'a [u8])]),
}

/// How mesh URIs map to files on disk.
pub(crate) struct Disk<'a> {
    /// `package://NAME/…` → the folder holding package NAME.
    pub package_paths: &'a HashMap<String, PathBuf>,
    /// The folders of `ROS_PACKAGE_PATH`, searched for a package the map does not name.
    pub ros_package_path: &'a [PathBuf],
    /// The URDF's folder: relative paths are taken against it.
    pub base_dir: &'a Path,
}

impl MeshFiles<'_> {
    /// Where the mesh `uri` (a `<mesh filename>`) is: its path on disk (see [`locate_on_disk`]), or for
    /// meshes in memory the URI itself, looked up when it is read.
    pub(crate) fn locate(&self, uri: &str) -> Result<PathBuf, ModelError> {
        match self {
            Self::Disk(disk) => locate_on_disk(uri, disk),
            Self::InMemory(_) => Ok(PathBuf::from(uri)),
        }
    }

    /// The triangles of the mesh at `located` (from [`MeshFiles::locate`]), read and decoded.
    pub(crate) fn decode(&self, located: &Path) -> Result<DecodedMesh, SurfaceError> {
        match self {
            Self::Disk(_) => decode_file(located),
            Self::InMemory(meshes) => {
                let bytes = meshes
                    .iter()
                    .find(|(uri, _)| Path::new(uri).as_os_str() == located.as_os_str())
                    .map(|(_, bytes)| *bytes)
                    .ok_or_else(|| SurfaceError::Io {
                        path: located.to_path_buf(),
                        source: std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            format!(
                                "not among the meshes given in memory ({})",
                                meshes
                                    .iter()
                                    .map(|(uri, _)| format!("'{uri}'"))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        ),
                    })?;
                decode(bytes, located)
            }
        }
    }
}

/// The triangles of a mesh file on disk.
pub(crate) fn decode_file(path: &Path) -> Result<DecodedMesh, SurfaceError> {
    let bytes = std::fs::read(path).map_err(|source| SurfaceError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode(&bytes, path)
}

/// Where a mesh URI points. `package://NAME/rest` is `<package_paths[NAME]>/rest` when the caller names the
/// package; else the first that exists of `<dir>/NAME/rest` (or `<dir>/rest` for a `dir` that is the package
/// itself) over the `ROS_PACKAGE_PATH` folders, then `NAME/rest` and `rest` in the URDF's folder (pybullet's
/// and MuJoCo's reading). `file://` URIs (percent-encoded) and plain paths are taken against the URDF's
/// folder when relative.
fn locate_on_disk(filename: &str, disk: &Disk) -> Result<PathBuf, ModelError> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, inner) = rest.split_once('/').ok_or_else(|| {
            ModelError::Urdf(format!(
                "mesh URI '{filename}' has no path after the package"
            ))
        })?;
        if let Some(root) = disk.package_paths.get(package) {
            return Ok(root.join(inner));
        }
        let mut tried = Vec::new();
        for dir in disk.ros_package_path {
            tried.push(dir.join(package).join(inner));
            if dir.file_name() == Some(std::ffi::OsStr::new(package)) {
                tried.push(dir.join(inner));
            }
        }
        tried.push(disk.base_dir.join(rest));
        tried.push(disk.base_dir.join(inner));
        return match tried.iter().position(|p| p.is_file()) {
            Some(found) => Ok(tried.swap_remove(found)),
            None => Err(ModelError::UnknownPackage {
                package: package.to_owned(),
                uri: filename.to_owned(),
                tried,
            }),
        };
    }
    let plain = match filename.strip_prefix("file://") {
        Some(uri) => percent_decoded(uri.strip_prefix("localhost").unwrap_or(uri)),
        None => filename.to_owned(),
    };
    let path = Path::new(&plain);
    Ok(if path.is_absolute() {
        path.to_path_buf()
    } else {
        disk.base_dir.join(path)
    })
}

/// `%XX` escapes of a URI path decoded (`%20` → space); a malformed escape is kept as written.
fn percent_decoded(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let escaped = (bytes[i] == b'%')
            .then(|| uri.get(i + 1..i + 3))
            .flatten()
            .and_then(|hex| u8::from_str_radix(hex, 16).ok());
        match escaped {
            Some(byte) => {
                out.push(byte);
                i += 3;
            }
            None => {
                out.push(bytes[i]);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packages_resolve_through_the_map_then_ros_package_path_then_the_urdf_folder() {
        let root = std::env::temp_dir().join(format!("contactid-packages-{}", std::process::id()));
        let share = root.join("share");
        let mesh = share.join("arm_description/meshes/link.stl");
        std::fs::create_dir_all(mesh.parent().unwrap()).unwrap();
        std::fs::write(&mesh, b"").unwrap();
        let urdf_dir = root.join("urdf");
        let uri = "package://arm_description/meshes/link.stl";
        let resolve = |map: &HashMap<String, PathBuf>, ros: &[PathBuf]| {
            MeshFiles::Disk(Disk {
                package_paths: map,
                ros_package_path: ros,
                base_dir: &urdf_dir,
            })
            .locate(uri)
        };
        let none = HashMap::new();
        // A folder of packages, or the package's own folder, on ROS_PACKAGE_PATH.
        assert_eq!(
            resolve(&none, &[root.join("x"), share.clone()]).unwrap(),
            mesh
        );
        assert_eq!(
            resolve(&none, &[share.join("arm_description")]).unwrap(),
            mesh
        );
        // The caller's map wins, and is taken as given.
        let map = HashMap::from([("arm_description".to_owned(), root.join("mine"))]);
        assert_eq!(
            resolve(&map, std::slice::from_ref(&share)).unwrap(),
            root.join("mine/meshes/link.stl")
        );
        // Nowhere: every path tried is named, in order.
        match resolve(&none, &[root.join("x")]) {
            Err(ModelError::UnknownPackage { package, tried, .. }) => {
                assert_eq!(package, "arm_description");
                assert_eq!(
                    tried,
                    [
                        root.join("x/arm_description/meshes/link.stl"),
                        urdf_dir.join("arm_description/meshes/link.stl"),
                        urdf_dir.join("meshes/link.stl"),
                    ]
                );
            }
            other => panic!("expected UnknownPackage, got {other:?}"),
        }
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn percent_escapes_decode_and_malformed_ones_stay() {
        assert_eq!(percent_decoded("/a%20b/c%2Fd"), "/a b/c/d");
        assert_eq!(percent_decoded("/100%/x%zz%4"), "/100%/x%zz%4");
        assert_eq!(percent_decoded("/é%C3%A9"), "/éé");
    }
}
