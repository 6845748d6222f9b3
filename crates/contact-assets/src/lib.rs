//! # contact-assets
//!
//! The robot data [`contact-core`](https://docs.rs/contact-core) needs to run without any file: the KUKA LBR
//! iiwa 14 R820 (URDF and visual meshes) and the Soft/Hard networks trained for it, compiled into the binary
//! with `include_bytes!`/`include_str!`. `contact_core::RobotModel::iiwa14_2k()`, `RobotModel::iiwa14()`
//! and `NatureNetwork::iiwa14()` build from these bytes, so they work in a crate built from crates.io, where
//! the repository's `assets/` folder does not exist. The bytes are the files of the repository's
//! `assets/iiwa`, unchanged: a model built from them equals the one read from those files.
//!
//! ## What is bundled, and why
//!
//! | data | size | why |
//! |---|---|---|
//! | [`iiwa14::URDF_2K`], [`iiwa14::MESHES_2K`] | 0.8 MB | the model of the README's example and of every default (~2000 triangles a link) |
//! | [`iiwa14::URDF`], [`iiwa14::MESHES`] | 5.3 MB | the full-resolution surface (~110 000 triangles), the truth the 2k model is scored against |
//! | [`iiwa14::SOFT_HARD_NETWORK`], [`iiwa14::SOFT_HARD_NETWORK_OBSERVER`] | 2 × 0.3 MB | the Soft/Hard classifier on sensor and on observer torques |
//!
//! Together they compress to about 3 MB, well inside crates.io's 10 MB limit of a package. Left out: the
//! iiwa's collision meshes (`meshes_collision/`, which the URDF's `<collision>` elements name; no model of
//! this crate reads them), and the Panda and UR10e (7 and 8 MB more, which would break the limit); load
//! those from their files with `RobotModel::from_urdf`. A binary carries only the data it uses: each set is
//! its own static, so the linker drops the full-resolution meshes of a program that builds the 2k model only.
//!
//! ## Licences
//!
//! The URDF and meshes are from `IFL-CAMP/iiwa_stack` under the BSD 2-Clause licence ([`iiwa14::LICENSE`],
//! shipped in the package as `iiwa/LICENSE`; their provenance and edits in `iiwa/SOURCE.md`). The networks
//! are contactid's own, MIT OR Apache-2.0.
//!
//! ## Where the files live
//!
//! The package's `iiwa` folder is a link to `python/contactid/data/iiwa`, the one copy of the data in the
//! repository (the Python wheel ships it; `assets/iiwa` links there too); `cargo package` follows the link
//! and ships the files themselves.

#![no_std]

/// The KUKA LBR iiwa 14 R820: `assets/iiwa` of the repository.
pub mod iiwa14 {
    /// The eight link meshes of a folder of binary STL files (meters), keyed by the `<mesh filename>` the
    /// URDFs give them: `"<folder>/link_<k>.stl"`, k = 0…7, relative to the URDF.
    macro_rules! link_meshes {
        ($folder:literal) => {
            [
                link_meshes!(@one $folder, "link_0.stl"),
                link_meshes!(@one $folder, "link_1.stl"),
                link_meshes!(@one $folder, "link_2.stl"),
                link_meshes!(@one $folder, "link_3.stl"),
                link_meshes!(@one $folder, "link_4.stl"),
                link_meshes!(@one $folder, "link_5.stl"),
                link_meshes!(@one $folder, "link_6.stl"),
                link_meshes!(@one $folder, "link_7.stl"),
            ]
        };
        (@one $folder:literal, $file:literal) => {
            (
                concat!($folder, "/", $file),
                include_bytes!(concat!("../iiwa/", $folder, "/", $file)).as_slice(),
            )
        };
    }

    /// `iiwa14.urdf`: the chain `iiwa_link_0` → `iiwa_link_ee`, visual meshes [`MESHES`], collision meshes
    /// `meshes_collision/…` (not bundled).
    pub const URDF: &str = include_str!("../iiwa/iiwa14.urdf");

    /// `iiwa14_2k.urdf`: [`URDF`] with the visual meshes [`MESHES_2K`].
    pub const URDF_2K: &str = include_str!("../iiwa/iiwa14_2k.urdf");

    /// The full-resolution visual meshes of [`URDF`] (upstream's, byte for byte), as
    /// `(<mesh filename>, file bytes)`.
    pub static MESHES: [(&str, &[u8]); 8] = link_meshes!("meshes");

    /// The visual meshes of [`URDF_2K`] (cleaned and decimated to ~2000 triangles a link, surface deviation
    /// p99 ≤ 1 mm), as `(<mesh filename>, file bytes)`.
    pub static MESHES_2K: [(&str, &[u8]); 8] = link_meshes!("meshes_2k");

    /// The Soft/Hard network (`contact_core::handling::NatureNetwork`'s text form) trained at 1 kHz on the
    /// torques the iiwa's joint torque sensors report, on simulated contacts: `soft_hard_network.txt`.
    pub const SOFT_HARD_NETWORK: &str = include_str!("../iiwa/soft_hard_network.txt");

    /// The Soft/Hard network trained on the momentum observer's torques (K_O = 50/s) instead:
    /// `soft_hard_network_observer.txt`.
    pub const SOFT_HARD_NETWORK_OBSERVER: &str =
        include_str!("../iiwa/soft_hard_network_observer.txt");

    /// The licence of the URDF and meshes (BSD 2-Clause, upstream's text verbatim).
    pub const LICENSE: &str = include_str!("../iiwa/LICENSE");
}
