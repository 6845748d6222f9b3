//! Tests of the link surface: analytic meshes (a cube, tetrahedra) and the bundled assets. Building and
//! sampling here, the queries in `query`.

mod query;

use std::path::Path;

use nalgebra::Isometry3;

use super::*;
use crate::friction::in_friction_cone;

const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets");

fn asset(rel: &str) -> PathBuf {
    Path::new(ASSETS).join(rel)
}

fn load(rel: &str, opts: &SurfaceOptions) -> LinkSurface {
    LinkSurface::load(
        &asset(rel),
        &Isometry3::identity(),
        Vector3::repeat(1.0),
        opts,
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

fn all_faces() -> SurfaceOptions {
    SurfaceOptions { visibility_rays: 0 }
}

/// SplitMix64: deterministic uniforms without depending on a rand API.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn unit_vector(&mut self) -> Vector3<f64> {
        let z = 2.0 * self.uniform() - 1.0;
        let phi = std::f64::consts::TAU * self.uniform();
        let r = (1.0 - z * z).sqrt();
        Vector3::new(r * phi.cos(), r * phi.sin(), z)
    }

    fn in_box(&mut self, (lo, hi): (Point3<f64>, Point3<f64>)) -> Point3<f64> {
        lo + (hi - lo).map(|w| w * self.uniform())
    }
}

/// Unit cube centred at the origin, counter-clockwise from outside, quads split on a–c.
fn cube() -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    let vertices = (0..8)
        .map(|i| {
            let bit = |k: u32| f64::from((i >> k) & 1) - 0.5;
            Point3::new(bit(0), bit(1), bit(2))
        })
        .collect();
    let quads = [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ];
    let faces = quads
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    (vertices, faces)
}

fn cube_surface() -> LinkSurface {
    let (v, f) = cube();
    LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("cube builds")
}

#[test]
fn cube_has_outward_normals_and_area_six() {
    let s = cube_surface();
    assert_eq!(
        (
            s.face_count(),
            s.excluded_face_count(),
            s.degenerate_face_count()
        ),
        (12, 0, 0)
    );
    assert!((s.total_area() - 6.0).abs() < 1e-12);
    for f in 0..12 {
        let n = s.normal(f);
        let c = s.centroid(f).coords;
        assert!((n.norm() - 1.0).abs() < 1e-12);
        assert!(
            (n.dot(&c) - 0.5).abs() < 1e-12,
            "face {f}: normal {n:?} at {c:?}"
        );
        assert!((s.area(f) - 0.5).abs() < 1e-12);
    }
    let (lo, hi) = s.aabb();
    assert_eq!(
        (lo, hi),
        (Point3::new(-0.5, -0.5, -0.5), Point3::new(0.5, 0.5, 0.5))
    );
}

#[test]
fn internal_wall_is_excluded() {
    let (mut v, mut f) = cube();
    v.extend([
        Point3::new(0.1, -0.3, -0.2),
        Point3::new(0.1, 0.35, -0.2),
        Point3::new(0.1, 0.35, 0.3),
        Point3::new(0.1, -0.3, 0.3),
    ]);
    // Both sides of the wall: one quad facing +x, one facing -x.
    f.extend([[8, 9, 10], [8, 10, 11], [8, 10, 9], [8, 11, 10]]);
    let s = LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("builds");
    assert_eq!((s.face_count(), s.excluded_face_count()), (12, 4));
    assert!((s.total_area() - 6.0).abs() < 1e-12);
    let mut kept: Vec<usize> = (0..12).map(|k| s.source_face(k)).collect();
    kept.sort_unstable();
    assert_eq!(kept, (0..12).collect::<Vec<_>>());
    for k in 0..12 {
        assert!(s.centroid(k).coords.abs().max() > 0.499);
    }
    // The wall is real geometry: without the test it is kept.
    let unfiltered = LinkSurface::from_triangles(&v, &f, &all_faces()).expect("builds");
    assert_eq!(
        (unfiltered.face_count(), unfiltered.excluded_face_count()),
        (16, 0)
    );
}

#[test]
fn open_face_stays_touchable() {
    // A cube with one side missing: the inner faces are seen through the opening.
    let (v, mut f) = cube();
    f.drain(2..4);
    let s = LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("builds");
    assert_eq!((s.face_count(), s.excluded_face_count()), (10, 0));
}

#[test]
fn degenerate_faces_are_dropped_and_counted() {
    let (mut v, mut f) = cube();
    v.push(Point3::new(0.0, -0.5, -0.5)); // midpoint of edge 0–1
    f.extend([[0, 8, 1], [3, 3, 5], [2, 2, 2]]);
    let s = LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("builds");
    assert_eq!(
        (
            s.face_count(),
            s.degenerate_face_count(),
            s.excluded_face_count()
        ),
        (12, 3, 0)
    );
    assert!((s.total_area() - 6.0).abs() < 1e-12);
}

/// `area_frac_enclosed` of one mesh entry in a robot's mesh_report.json.
fn report_enclosed(robot: &str, link: &str, entry: &str) -> f64 {
    let text = std::fs::read_to_string(asset(&format!("{robot}/mesh_report.json")))
        .expect("mesh_report.json");
    let after = |from: usize, key: &str| {
        from + text[from..]
            .find(key)
            .unwrap_or_else(|| panic!("{key} missing"))
            + key.len()
    };
    let at = after(
        after(
            after(0, &format!("\"{link}\"")),
            &format!("\"{entry}\": {{"),
        ),
        "\"area_frac_enclosed\":",
    );
    let number = text[at..].split([',', '\n', '}']).next().expect("value");
    number.trim().parse().expect("number")
}

fn excluded_area_fraction(rel: &str) -> f64 {
    let kept = load(rel, &SurfaceOptions::default());
    let all = load(rel, &all_faces());
    1.0 - kept.total_area() / all.total_area()
}

#[test]
fn iiwa_excluded_area_matches_mesh_report() {
    for link in [5, 7] {
        for (dir, entry) in [("meshes_2k", "visual_2k"), ("meshes", "visual")] {
            let measured = excluded_area_fraction(&format!("iiwa/{dir}/link_{link}.stl"));
            let expected = report_enclosed("iiwa", &format!("iiwa_link_{link}"), entry);
            assert!(
                (measured - expected).abs() < 0.03,
                "link_{link} {dir}: excluded {measured:.4}, report {expected:.4}"
            );
        }
    }
}

#[test]
fn exclusion_is_stable_as_rays_are_added() {
    // More rays must not open slits: the excluded share may only drift slowly toward the
    // "any line of sight" limit (uniform-in-solid-angle rays fall to 4 % on link_5 here).
    let many = SurfaceOptions {
        visibility_rays: 128,
    };
    for link in [5, 7] {
        let rel = format!("iiwa/meshes_2k/link_{link}.stl");
        let all = load(&rel, &all_faces());
        let measured = 1.0 - load(&rel, &many).total_area() / all.total_area();
        let expected = report_enclosed("iiwa", &format!("iiwa_link_{link}"), "visual_2k");
        assert!(
            (measured - expected).abs() < 0.03,
            "link_{link}, 128 rays: excluded {measured:.4}, report {expected:.4}"
        );
    }
}

#[test]
fn iiwa_link5_internal_wall_is_not_kept() {
    let on_wall = |s: &LinkSurface, f: usize| {
        let c = s.centroid(f);
        s.normal(f).z.abs() > 0.99
            && s.vertices(f).iter().all(|v| (v.z - 0.033).abs() < 1e-3)
            && c.x > 0.0
            && c.x.hypot(c.y) < 0.054
    };
    let all = load("iiwa/meshes_2k/link_5.stl", &all_faces());
    let wall_area: f64 = (0..all.face_count())
        .filter(|&f| on_wall(&all, f))
        .map(|f| all.area(f))
        .sum();
    assert!(
        wall_area > 0.05 * all.total_area(),
        "wall not found: {wall_area}"
    );
    let kept = load("iiwa/meshes_2k/link_5.stl", &SurfaceOptions::default());
    let bad: Vec<usize> = (0..kept.face_count())
        .filter(|&f| on_wall(&kept, f))
        .collect();
    assert!(bad.is_empty(), "wall faces kept: {bad:?}");
}

#[test]
fn samples_lie_on_their_face_with_area_density() {
    let s = load("iiwa/meshes_2k/link_1.stl", &SurfaceOptions::default());
    let mut rng = Rng(3);
    const BINS: usize = 10;
    let n = 20_000;
    let bin_of = |face: usize| {
        let before = s.cumulative_area[face] - 0.5 * s.area(face);
        ((before / s.total_area() * BINS as f64) as usize).min(BINS - 1)
    };
    let mut expected = [0.0; BINS];
    for f in 0..s.face_count() {
        expected[bin_of(f)] += s.area(f) / s.total_area() * n as f64;
    }
    let mut observed = [0.0; BINS];
    for _ in 0..n {
        let (face, p) = s.sample([rng.uniform(), rng.uniform(), rng.uniform()]);
        let [a, b, c] = s.vertices(face);
        let normal = s.normal(face);
        assert!(
            (p - a).dot(&normal).abs() < 1e-12,
            "sample off the plane of {face}"
        );
        for (u, v) in [(a, b), (b, c), (c, a)] {
            assert!(
                (v - u).cross(&(p - u)).dot(&normal) >= -1e-15,
                "sample outside {face}"
            );
        }
        observed[bin_of(face)] += 1.0;
    }
    for (o, e) in observed.iter().zip(expected) {
        assert!(
            (o - e).abs() < 5.0 * e.sqrt(),
            "observed {observed:?}, expected {expected:?}"
        );
    }
}

#[test]
fn samples_are_uniform_within_a_triangle() {
    let v = [
        Point3::origin(),
        Point3::new(2.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let s = LinkSurface::from_triangles(&v, &[[0, 1, 2]], &all_faces()).expect("builds");
    let mut rng = Rng(5);
    let n = 20_000;
    let mut near_a = 0;
    let mut mean = Vector3::zeros();
    for _ in 0..n {
        let (_, p) = s.sample([rng.uniform(), rng.uniform(), rng.uniform()]);
        // The corner triangle at `a` cut by the midline has a quarter of the area.
        near_a += usize::from(p.x / 2.0 + p.y < 0.5);
        mean += p.coords / n as f64;
    }
    let quarter = n as f64 / 4.0;
    assert!((near_a as f64 - quarter).abs() < 5.0 * (quarter * 0.75).sqrt());
    assert!((mean - s.centroid(0).coords).norm() < 0.02);
    for u in [[0.0; 3], [1.0; 3], [-1.0, 2.0, 0.5]] {
        let (face, p) = s.sample(u);
        assert_eq!(face, 0);
        assert!(p.x >= 0.0 && p.y >= 0.0 && p.x / 2.0 + p.y <= 1.0 + 1e-12);
    }
}

#[test]
fn malformed_triangles_are_errors() {
    let (mut v, f) = cube();
    let opts = SurfaceOptions::default();
    assert!(matches!(
        LinkSurface::from_triangles(&v, &[], &opts),
        Err(SurfaceError::Empty {
            mesh: MeshInput::Triangles
        })
    ));
    assert!(matches!(
        LinkSurface::from_triangles(&[], &f, &opts),
        Err(SurfaceError::IndexOutOfRange {
            face: 0,
            index: 0,
            vertex_count: 0,
            ..
        })
    ));
    let mut bad = f.clone();
    bad[5] = [1, 2, 8];
    assert!(matches!(
        LinkSurface::from_triangles(&v, &bad, &opts),
        Err(SurfaceError::IndexOutOfRange {
            face: 5,
            index: 8,
            vertex_count: 8,
            ..
        })
    ));
    assert!(matches!(
        LinkSurface::from_triangles(&v, &[[0, 0, 1], [2, 3, 3]], &opts),
        Err(SurfaceError::AllDegenerate { faces: 2, .. })
    ));
    v[3].y = f64::NAN;
    let err = LinkSurface::from_triangles(&v, &f, &opts).expect_err("NaN vertex");
    assert!(
        matches!(err, SurfaceError::NonFinite { vertex: 3, .. }),
        "{err}"
    );
    v[3].y = f64::INFINITY;
    assert!(LinkSurface::from_triangles(&v, &f, &opts).is_err());
}

fn temp_file(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("contact-core-surface-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("temp file");
    path
}

fn load_path(path: &Path) -> Result<LinkSurface, SurfaceError> {
    LinkSurface::load(
        path,
        &Isometry3::identity(),
        Vector3::repeat(1.0),
        &SurfaceOptions::default(),
    )
}

#[test]
fn malformed_files_are_errors_naming_the_file() {
    let stl = std::fs::read(asset("iiwa/meshes_2k/link_0.stl")).expect("stl");
    let bad_dae = collada_triangle("0 1 7");
    let cases: [(&str, &[u8]); 8] = [
        ("truncated.stl", &stl[..1000]),
        ("header_only.stl", &stl[..84]),
        ("empty.stl", b""),
        (
            "ascii_cut.stl",
            b"solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0",
        ),
        ("bad_index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
        ("nan.obj", b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"),
        ("unknown.xyz", b"1 2 3\n"),
        ("bad_index.dae", bad_dae.as_bytes()),
    ];
    for (name, bytes) in cases {
        let path = temp_file(name, bytes);
        let err = load_path(&path).expect_err(name);
        assert!(err.to_string().contains(name), "{name}: {err}");
    }
    let missing = load_path(Path::new("/nonexistent/link.stl")).expect_err("missing");
    assert!(matches!(missing, SurfaceError::Io { .. }), "{missing}");
    let nan_origin = Isometry3::translation(f64::NAN, 0.0, 0.0);
    let err = LinkSurface::load(
        &asset("iiwa/meshes_2k/link_0.stl"),
        &nan_origin,
        Vector3::repeat(1.0),
        &SurfaceOptions::default(),
    );
    assert!(matches!(err, Err(SurfaceError::NonFinite { .. })));
}

#[test]
fn obj_file_loads() {
    let tetra = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    let s = load_path(&temp_file("tetra.obj", tetra)).expect("tetrahedron");
    assert_eq!((s.face_count(), s.excluded_face_count()), (4, 0));
    assert!((s.total_area() - (1.5 + 0.75f64.sqrt())).abs() < 1e-6);
}

/// A COLLADA document with one triangle over three positions, indexed by `indices`.
fn collada_triangle(indices: &str) -> String {
    format!(
        r##"<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
 <asset><unit meter="1"/></asset>
 <library_geometries><geometry id="g"><mesh>
  <source id="p"><float_array id="pa" count="9">0 0 0 1 0 0 0 1 0</float_array>
   <technique_common><accessor source="#pa" count="3" stride="3">
<param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
   </accessor></technique_common></source>
  <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
  <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>{indices}</p></triangles>
 </mesh></geometry></library_geometries>
 <library_visual_scenes><visual_scene id="s"><node><instance_geometry url="#g"/></node>
 </visual_scene></library_visual_scenes>
 <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>"##
    )
}

#[test]
fn collada_file_loads() {
    let s = load_path(&temp_file(
        "triangle.dae",
        collada_triangle("0 1 2").as_bytes(),
    ))
    .expect("triangle");
    assert_eq!((s.face_count(), s.excluded_face_count()), (1, 0));
    assert!((s.total_area() - 0.5).abs() < 1e-6);
    assert!((s.normal(0) - Vector3::z()).norm() < 1e-12);
}

/// Signed volume `Σ_k (c_k · n_k) A_k / 3` (divergence theorem): positive iff normals point out.
fn signed_volume(s: &LinkSurface) -> f64 {
    (0..s.face_count())
        .map(|f| s.centroid(f).coords.dot(&s.normal(f)) * s.area(f) / 3.0)
        .sum()
}

#[test]
fn load_applies_origin_and_mirroring_scale() {
    let rel = "iiwa/meshes_2k/link_0.stl";
    let plain = load(rel, &SurfaceOptions::default());
    let origin = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, -0.5, 0.7));
    let scale = Vector3::new(-2.0, 1.0, 0.5);
    let moved =
        LinkSurface::load(&asset(rel), &origin, scale, &SurfaceOptions::default()).expect("loads");
    assert_eq!(moved.face_count(), plain.face_count());
    assert_eq!(moved.excluded_face_count(), plain.excluded_face_count());
    let volume = signed_volume(&plain);
    assert!(volume > 0.005, "{volume}");
    assert!((signed_volume(&moved) - volume).abs() < 1e-9 * volume.abs().max(1.0) + 1e-9);
    let [a, ..] = plain.vertices(7);
    let [moved_a, ..] = moved.vertices(7);
    let expected = origin * Point3::from(a.coords.component_mul(&scale));
    assert!((moved_a - expected).norm() < 1e-12);
}

#[test]
fn bvh_depth_fits_the_allocation_free_traversal_stack() {
    // parry's traversals keep pending nodes in a 32-slot inline stack, one per level at most.
    for link in 0..8 {
        for dir in ["meshes", "meshes_2k"] {
            let s = load(&format!("iiwa/{dir}/link_{link}.stl"), &all_faces());
            let depth = s.trimesh().bvh().subtree_depth(0);
            assert!(depth <= 32, "iiwa {dir}/link_{link}: BVH depth {depth}");
        }
    }
}

#[test]
fn surface_is_shareable_and_debug_is_short() {
    fn shareable<T: Clone + Send + Sync + 'static>() {}
    shareable::<LinkSurface>();
    let text = format!("{:?}", cube_surface());
    assert!(
        text.starts_with("LinkSurface") && text.contains("faces: 12") && text.len() < 200,
        "{text}"
    );
}
