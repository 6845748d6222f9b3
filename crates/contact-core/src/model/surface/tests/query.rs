//! Tests of the line, plane and point queries, against brute force over every face.

use super::super::query::{Line, triangle_plane_segment};
use super::*;

fn hits_of(s: &LinkSurface, origin: Point3<f64>, dir: Vector3<f64>) -> Vec<LineHit> {
    let mut hits = Vec::new();
    let n = s.line_hits(&origin, &dir, |h| hits.push(h));
    assert_eq!(n, hits.len());
    hits
}

/// Distinct line parameters, merging duplicates reported on faces sharing an edge.
fn distinct_t(hits: &[LineHit]) -> Vec<f64> {
    let mut t: Vec<f64> = hits.iter().map(|h| h.t).collect();
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    t
}

#[test]
fn cube_line_hits_entry_and_exit() {
    let s = cube_surface();
    // Through the centre: each ±x hit lies on a quad diagonal, so up to two faces report it.
    let centre = hits_of(&s, Point3::origin(), Vector3::x());
    assert!((2..=4).contains(&centre.len()));
    assert_eq!(distinct_t(&centre), vec![-0.5, 0.5]);
    assert!(centre.iter().all(|h| s.normal(h.face).x.abs() > 0.999));
    // Off the diagonals: exactly one face per side.
    let off = hits_of(&s, Point3::new(0.0, 0.1, 0.3), Vector3::x());
    assert_eq!(off.len(), 2);
    let mut by_t = off.clone();
    by_t.sort_by(|a, b| a.t.total_cmp(&b.t));
    assert!((by_t[0].t + 0.5).abs() < 1e-12 && (by_t[1].t - 0.5).abs() < 1e-12);
    assert!((by_t[0].point - Point3::new(-0.5, 0.1, 0.3)).norm() < 1e-12);
    assert!(s.normal(by_t[0].face).x < -0.999 && s.normal(by_t[1].face).x > 0.999);
    // `t` is in units of `dir`.
    let scaled = hits_of(&s, Point3::new(0.0, 0.1, 0.3), Vector3::new(2.0, 0.0, 0.0));
    assert_eq!(distinct_t(&scaled), vec![-0.25, 0.25]);
    // Lines that miss, and lines that are not lines.
    assert!(hits_of(&s, Point3::new(0.0, 2.0, 0.0), Vector3::x()).is_empty());
    assert!(hits_of(&s, Point3::new(3.0, 3.0, 3.0), Vector3::new(1.0, -1.0, 0.0)).is_empty());
    assert!(hits_of(&s, Point3::origin(), Vector3::zeros()).is_empty());
    assert!(hits_of(&s, Point3::new(f64::NAN, 0.0, 0.0), Vector3::x()).is_empty());
}

#[test]
fn cube_closest_point() {
    let s = cube_surface();
    let (face, point, distance) = s.closest_point(&Point3::new(2.0, 0.1, 0.2));
    assert!((point - Point3::new(0.5, 0.1, 0.2)).norm() < 1e-12);
    assert!((distance - 1.5).abs() < 1e-12);
    assert!(s.normal(face).x > 0.999);
    let (face, point, distance) = s.closest_point(&Point3::new(0.1, -0.45, 0.2));
    assert!((point - Point3::new(0.1, -0.5, 0.2)).norm() < 1e-12);
    assert!((distance - 0.05).abs() < 1e-12);
    assert!(s.normal(face).y < -0.999);
    let (_, corner, distance) = s.closest_point(&Point3::new(1.0, 1.0, 1.0));
    assert!((corner - Point3::new(0.5, 0.5, 0.5)).norm() < 1e-12);
    assert!((distance - 0.75f64.sqrt()).abs() < 1e-12);
    assert!(s.closest_point(&Point3::new(f64::NAN, 0.0, 0.0)).2.is_nan());
}

fn brute_force_faces(s: &LinkSurface, origin: &Point3<f64>, dir: &Vector3<f64>) -> Vec<usize> {
    let line = Line::new(origin, dir, s.box_pad).expect("valid line");
    (0..s.face_count() as u32)
        .filter_map(|k| s.line_face_hit(&line, k))
        .map(|h| h.face)
        .collect()
}

#[test]
fn line_hits_agree_with_brute_force_on_iiwa() {
    let mut rng = Rng(7);
    for link in 0..8 {
        let s = load(
            &format!("iiwa/meshes_2k/link_{link}.stl"),
            &SurfaceOptions::default(),
        );
        let (lo, hi) = s.aabb();
        let margin = (hi - lo) * 0.1;
        let mut total = 0;
        for _ in 0..1000 {
            let origin = rng.in_box((lo - margin, hi + margin));
            let dir = rng.unit_vector() * (0.1 + 10.0 * rng.uniform());
            let mut hits = hits_of(&s, origin, dir);
            for h in &hits {
                let on_line = origin + dir * h.t;
                assert!((on_line - h.point).norm() < 1e-12, "{h:?} off the line");
            }
            let mut got: Vec<usize> = hits.drain(..).map(|h| h.face).collect();
            got.sort_unstable();
            let mut want = brute_force_faces(&s, &origin, &dir);
            want.sort_unstable();
            assert_eq!(got, want, "link_{link}: line {origin:?} + t {dir:?}");
            total += got.len();
        }
        assert!(
            total > 500,
            "link_{link}: only {total} hits, lines too sparse"
        );
    }
}

#[test]
fn plane_slices_match_brute_force() {
    let s = cube_surface();
    // z = 0.1 cuts the four side faces (two triangles each) in a square of perimeter 4.
    let mut length = 0.0;
    let n = s.plane_slice(&Point3::new(0.0, 0.0, 0.1), &Vector3::z(), |_, a, b| {
        assert!((a.z - 0.1).abs() < 1e-12 && (b.z - 0.1).abs() < 1e-12);
        length += (b - a).norm();
    });
    assert_eq!(n, 8);
    assert!((length - 4.0).abs() < 1e-12);
    assert_eq!(
        s.plane_slice(&Point3::new(0.0, 0.0, 2.0), &Vector3::z(), |_, _, _| {}),
        0
    );
    let mut rng = Rng(13);
    for link in [4, 5, 7] {
        let s = load(
            &format!("iiwa/meshes_2k/link_{link}.stl"),
            &SurfaceOptions::default(),
        );
        let (lo, hi) = s.aabb();
        for _ in 0..100 {
            let p = rng.in_box((lo, hi));
            let normal = rng.unit_vector();
            let mut got = Vec::new();
            s.plane_slice(&p, &normal, |f, _, _| got.push(f));
            got.sort_unstable();
            let mut want: Vec<usize> = (0..s.face_count())
                .filter(|&f| {
                    triangle_plane_segment(
                        &s.triangle(f),
                        to_glam(&p),
                        GVec::new(normal.x, normal.y, normal.z),
                    )
                    .is_some()
                })
                .collect();
            want.sort_unstable();
            assert_eq!(got, want, "link_{link}");
        }
    }
}

#[test]
fn cube_closest_to_line() {
    let s = cube_surface();
    let along_x = Vector3::x();
    // A line 0.2 above the +y face, parallel to it.
    let (_, p, d) = s
        .closest_to_line(&Point3::new(0.0, 0.7, 0.0), &along_x, |_| true)
        .unwrap();
    assert!(
        (d - 0.2).abs() < 1e-12 && (p.y - 0.5).abs() < 1e-12,
        "{p:?} {d}"
    );
    // Only the faces looking along −y are admitted: the far side, 1.2 away.
    let (face, p, d) = s
        .closest_to_line(&Point3::new(0.0, 0.7, 0.0), &along_x, |f| {
            s.normal(f).y < -0.5
        })
        .unwrap();
    assert!((d - 1.2).abs() < 1e-12 && (p.y + 0.5).abs() < 1e-12);
    assert!(s.normal(face).y < -0.5);
    // A piercing line is at distance 0, at its hit.
    let (_, p, d) = s
        .closest_to_line(&Point3::new(0.1, 0.2, 3.0), &Vector3::z(), |f| {
            s.normal(f).z > 0.5
        })
        .unwrap();
    assert!(d == 0.0 && (p - Point3::new(0.1, 0.2, 0.5)).norm() < 1e-12);
    assert!(
        s.closest_to_line(&Point3::origin(), &along_x, |_| false)
            .is_none()
    );
    assert!(
        s.closest_to_line(&Point3::origin(), &Vector3::zeros(), |_| true)
            .is_none()
    );
}

#[test]
fn closest_feasible_to_line_agrees_with_the_filtered_search() {
    let mut rng = Rng(12);
    for link in [5, 6, 7] {
        let s = load(
            &format!("iiwa/meshes_2k/link_{link}.stl"),
            &SurfaceOptions::default(),
        );
        let (lo, hi) = s.aabb();
        let margin = (hi - lo) * 0.5;
        for mu in [0.3, 0.6, f64::INFINITY] {
            for _ in 0..200 {
                let origin = rng.in_box((lo - margin, hi + margin));
                let dir = rng.unit_vector();
                let force = rng.unit_vector() * 80.0;
                let want = s.closest_to_line(&origin, &dir, |f| {
                    in_friction_cone(&-s.normal(f), &force, mu)
                });
                let got = s.closest_feasible_to_line(&origin, &dir, &force, mu);
                match (want, got) {
                    (None, None) => {}
                    (Some((_, _, a)), Some((face, _, b))) => {
                        assert!((a - b).abs() < 1e-12, "link_{link} μ {mu}: {a} vs {b}");
                        assert!(in_friction_cone(&-s.normal(face), &force, mu));
                    }
                    other => panic!("link_{link} μ {mu}: {other:?}"),
                }
            }
        }
    }
}

#[test]
fn closest_to_line_agrees_with_brute_force_on_iiwa() {
    let mut rng = Rng(11);
    for link in [5, 7] {
        let s = load(
            &format!("iiwa/meshes_2k/link_{link}.stl"),
            &SurfaceOptions::default(),
        );
        let (lo, hi) = s.aabb();
        let margin = (hi - lo) * 0.5;
        for _ in 0..200 {
            let origin = rng.in_box((lo - margin, hi + margin));
            let dir = rng.unit_vector();
            let admit = |f: usize| s.normal(f).dot(&dir) < -0.3;
            let line = Line::new(&origin, &dir, s.box_pad).unwrap();
            let want = (0..s.face_count())
                .filter(|&f| admit(f))
                .map(|f| s.line_face_nearest(&line, f as u32).distance)
                .fold(f64::INFINITY, f64::min);
            let (face, point, got) = s.closest_to_line(&origin, &dir, admit).unwrap();
            assert!((got - want).abs() < 1e-12, "link_{link}: {got} vs {want}");
            assert!(admit(face));
            let [a, b, c] = s.vertices(face);
            let n = (b - a).cross(&(c - a)).normalize();
            assert!(
                n.dot(&(point - a)).abs() < 1e-12,
                "point off its face plane"
            );
        }
    }
}

#[test]
fn line_through_edge_or_vertex_is_never_missed() {
    let mut rng = Rng(11);
    let s = load("iiwa/meshes_2k/link_7.stl", &SurfaceOptions::default());
    for _ in 0..2000 {
        let face = ((rng.uniform() * s.face_count() as f64) as usize).min(s.face_count() - 1);
        let [a, b, c] = s.vertices(face);
        let targets = [a, nalgebra::center(&a, &b), nalgebra::center(&b, &c), c];
        let target = targets[(rng.uniform() * 4.0) as usize % 4];
        let mut dir = rng.unit_vector();
        if dir.dot(&s.normal(face)).abs() < 0.05 {
            dir = s.normal(face);
        }
        let origin = target - dir * (0.3 * rng.uniform());
        let hits = hits_of(&s, origin, dir);
        assert!(
            hits.iter().any(|h| (h.point - target).norm() < 1e-9),
            "missed {target:?} from {origin:?} along {dir:?}"
        );
    }
}
