//! Algorithm 9 on the solved action lines: every intersection with the link mesh whose face admits the force
//! in its friction cone, refined by Algorithm 13 for the enhanced method, and the no-intersection fallback
//! of Fig. 4.12 where no line meets a feasible point; and on a link whose torques leave a two-dimensional
//! family of wrenches, the faces where that family's exact action lines meet the link (the curve of exact
//! solutions), from which the enhanced method's thick set grows.

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};

use super::{Estimator, LineOnLink, MAX_SET_FORCE, Method, SolvedLine};
use crate::estimate::MAX_CANDIDATES;
use crate::friction::{in_friction_cone, turn_into_friction_cone};
use crate::model::{LineHit, LinkSurface};
use crate::refine::FaceContact;
use crate::wrench::{ActionLine, WrenchFamily};

/// Angles over the half-turn at which the pure-force conic of a two-dimensional family is first sampled
/// ([`WrenchFamily::pure_forces_at`]), and the most samples within a step whose lines met the link at one
/// end only or at points farther apart than [`CURVE_SPACING`].
const CURVE_RAYS: usize = 32;
const CURVE_REFINEMENT: usize = 8;
/// Angles the finer sampling may add in all.
const CURVE_REFINED_BUDGET: usize = 32;
/// Spacing of the curve's starts along the link \[m\]: finer than the band a noisy sample leaves about it.
const CURVE_SPACING: f64 = 0.01;
/// Faces of the curve kept per call, over every region link.
const MAX_CURVE_STARTS: usize = 96;
/// Action lines cast per call, over every region link (the stretched arm has four): the work bound.
const MAX_CURVE_CASTS: usize = 160;

/// The faces (link, face) where the exact action lines of the region links' families met their surfaces
/// inside the friction cone this call.
#[derive(Clone, Copy, Debug)]
pub(super) struct CurveStarts {
    pub faces: [(usize, usize); MAX_CURVE_STARTS],
    pub len: usize,
    /// Action lines cast for them.
    casts: usize,
}

impl CurveStarts {
    pub fn clear(&mut self) {
        self.len = 0;
        self.casts = 0;
    }
}

impl Default for CurveStarts {
    fn default() -> Self {
        Self {
            faces: [(0, 0); MAX_CURVE_STARTS],
            len: 0,
            casts: 0,
        }
    }
}

/// The face nearest `hit` (by centroid) that admits the line's force `dir` in its friction cone: the face hit,
/// or where that one's normal does not, one of its patch or the patches around it. The curve of exact
/// solutions crosses the mesh's facets, and the cone may admit its force on a facet the sampled lines step
/// over (a force near the cone's edge, whose in-cone part of the curve is one facet long); `None` where no
/// face there admits it.
fn admitting_face(
    surface: &LinkSurface,
    hit: &LineHit,
    dir: &Vector3<f64>,
    mu: f64,
) -> Option<usize> {
    let admits = |face: usize| in_friction_cone(&-surface.normal(face), dir, mu);
    if admits(hit.face) {
        return Some(hit.face);
    }
    let patch = surface.patch_of(hit.face);
    std::iter::once(patch)
        .chain(surface.patch_neighbours(patch).iter().map(|&p| p as usize))
        .flat_map(|p| surface.patch_faces(p))
        .map(|&f| f as usize)
        .filter(|&f| admits(f))
        .map(|f| ((surface.centroid(f) - hit.point).norm_squared(), f))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, f)| f)
}

impl<'m> Estimator<'m> {
    /// Link k's torques leave the two-dimensional family `family` of wrenches about `p0` and no line: each
    /// pure force of it ([`WrenchFamily::pure_forces_at`]) has an action line that explains the torques
    /// exactly, and where the lines meet the link inside the friction cone lies the curve of exact solutions
    /// (on the facet the line meets, or the nearest beside it that admits the force: [`admitting_face`]).
    /// Seed faces spread over the surface may all miss a curve that is narrower than their spacing, and the
    /// thick set grown from them then misses its pieces (issue 17: link 4 of the six-joint arms); these faces
    /// start it on the curve itself. The lines sweep through space and meet the link over a small part of
    /// the half-turn only (a few of the [`CURVE_RAYS`] first angles), so a step whose lines met it at one end
    /// only, or at points more than [`CURVE_SPACING`] apart, is sampled finer, up to [`CURVE_REFINEMENT`]
    /// times and [`CURVE_REFINED_BUDGET`] angles in all: at most 2 × 64 line casts per link, and
    /// [`MAX_CURVE_CASTS`] per call.
    pub(super) fn curve_starts(&mut self, k: usize, p0: &Point3<f64>, family: &WrenchFamily) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let pose = *self.kin.link_pose(k);
        let mu = self.config.friction;
        let starts = &mut self.curve_starts;
        // Where the lines at `angle` first meet the link, if they do; their hits inside the cone are kept.
        let mut cast = |angle: f64| {
            if starts.len == MAX_CURVE_STARTS || starts.casts + 2 > MAX_CURVE_CASTS {
                return None;
            }
            let (wrenches, count) = family.pure_forces_at(angle);
            let mut met = None;
            for wrench in &wrenches[..count] {
                let Some(line) = ActionLine::from_wrench(p0, wrench)
                    .filter(|line| line.force.norm() <= MAX_SET_FORCE)
                else {
                    continue;
                };
                let (origin, dir) = (
                    pose.inverse_transform_point(&line.point),
                    pose.inverse_transform_vector(&line.force),
                );
                starts.casts += 1;
                surface.line_hits(&origin, &dir, |hit| {
                    met = met.or(Some(hit.point));
                    if starts.len < MAX_CURVE_STARTS
                        && let Some(face) = admitting_face(surface, &hit, &dir, mu)
                    {
                        starts.faces[starts.len] = (k, face);
                        starts.len += 1;
                    }
                });
            }
            met
        };
        let step = std::f64::consts::PI / CURVE_RAYS as f64;
        let mut met = [None; CURVE_RAYS];
        for (i, m) in met.iter_mut().enumerate() {
            *m = cast(step * i as f64);
        }
        // The step from angle i to i + 1 (the last wraps to the first: a half-turn on, the same lines), cut in
        // `samples[i]` parts; all of them scaled down alike when they would exceed the budget.
        let mut samples = [0usize; CURVE_RAYS];
        for (i, s) in samples.iter_mut().enumerate() {
            *s = match (met[i], met[(i + 1) % CURVE_RAYS]) {
                (None, None) => 0,
                (Some(a), Some(b)) => ((a - b).norm() / CURVE_SPACING) as usize,
                _ => CURVE_REFINEMENT,
            }
            .min(CURVE_REFINEMENT);
        }
        let wanted: usize = samples.iter().map(|s| s.saturating_sub(1)).sum();
        for (i, &s) in samples.iter().enumerate() {
            let s = if wanted > CURVE_REFINED_BUDGET {
                1 + (s.saturating_sub(1) * CURVE_REFINED_BUDGET) / wanted
            } else {
                s
            };
            for j in 1..s {
                cast(step * (i as f64 + j as f64 / s as f64));
            }
        }
    }

    /// Link k's surface and pose, and the action line (point, force direction) in the link frame, where the
    /// mesh queries run.
    pub(super) fn line_on_link(&self, solved: &SolvedLine) -> Option<LineOnLink<'m>> {
        let surface = self.model.surface(solved.k)?;
        let pose = *self.kin.link_pose(solved.k);
        let origin = pose.inverse_transform_point(&solved.line.point);
        let dir = pose.inverse_transform_vector(&solved.line.force);
        Some((surface, pose, origin, dir))
    }

    /// Algorithm 9 on one action line: every intersection with Ω_k whose face admits the force in its cone.
    pub(super) fn exact_hits(&mut self, solved: &SolvedLine, tau: &[f64]) {
        let Some((surface, pose, origin, dir)) = self.line_on_link(solved) else {
            return;
        };
        let mu = self.config.friction;
        let mut hits = [(0usize, Point3::origin()); MAX_CANDIDATES];
        let mut n_hits = 0;
        let mut dropped = 0;
        surface.line_hits(&origin, &dir, |hit| {
            if in_friction_cone(&-surface.normal(hit.face), &dir, mu) {
                if n_hits < hits.len() {
                    hits[n_hits] = (hit.face, hit.point);
                    n_hits += 1;
                } else {
                    dropped += 1;
                }
            }
        });
        self.estimate.dropped += dropped;
        for &(face, local) in &hits[..n_hits] {
            let point = pose * local;
            let normal = pose.rotation * surface.normal(face);
            // Only the conventional candidate keeps this covariance; the enhanced one gets (4.42).
            let covariance = solved
                .covariance
                .filter(|_| self.config.method == Method::Conventional)
                .map(|c| conventional_covariance(&solved.p0, &solved.wrench, &c, &point, &normal));
            let start = FaceContact {
                point,
                force: solved.line.force,
                face,
            };
            self.add_candidate(solved.k, surface, start, covariance, false, tau);
        }
    }

    /// No feasible intersection anywhere (noise pushed the line off the surface, or out of every cone it
    /// meets): the feasible point of Ω_k nearest to the line stands in (Fig. 4.12c). If the force direction
    /// fits no face of the link at all, the nearest surface point (Fig. 4.12b) with the force turned into its
    /// cone. Either is flagged approximate and carries no conventional covariance: (4.34) describes a point
    /// on the line, which this point is not.
    pub(super) fn fallback(&mut self, solved: &SolvedLine, tau: &[f64]) {
        let Some((surface, pose, origin, dir)) = self.line_on_link(solved) else {
            return;
        };
        let mu = self.config.friction;
        let nearest = surface
            .closest_feasible_to_line(&origin, &dir, &dir, mu)
            .or_else(|| surface.closest_to_line(&origin, &dir, |_| true));
        if let Some((face, local, _)) = nearest {
            let inward = -(pose.rotation * surface.normal(face));
            let start = FaceContact {
                point: pose * local,
                force: turn_into_friction_cone(&inward, &solved.line.force, mu),
                face,
            };
            self.add_candidate(solved.k, surface, start, None, true, tau);
        }
    }
}

/// cov(F, p) of a conventional candidate: cov(F) is the force block of cov(Ŵ) (4.32); cov(p) propagates
/// cov(Ŵ) through the line–plane intersection of (4.12). The thesis's (4.34) keeps only the moment block;
/// here the full first-order propagation is used (the force direction moves the point too), by central
/// differences of the closed-form intersection.
fn conventional_covariance(
    p0: &Point3<f64>,
    w: &Vector6<f64>,
    cov_w: &Matrix6<f64>,
    point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Matrix6<f64> {
    let plane_offset = normal.dot(&point.coords);
    let intersect = |w: &Vector6<f64>| -> Vector3<f64> {
        let f = Vector3::new(w[0], w[1], w[2]);
        let m = Vector3::new(w[3], w[4], w[5]);
        let base = p0.coords + f.cross(&m) / f.norm_squared();
        let beta = (plane_offset - normal.dot(&base)) / normal.dot(&f);
        base + f * beta
    };
    let mut jac = nalgebra::Matrix3x6::zeros();
    for j in 0..6 {
        let h = 1e-6 * (1.0 + w[j].abs());
        let mut plus = *w;
        let mut minus = *w;
        plus[j] += h;
        minus[j] -= h;
        jac.set_column(j, &((intersect(&plus) - intersect(&minus)) / (2.0 * h)));
    }
    let cov_p: Matrix3<f64> = jac * cov_w * jac.transpose();
    let mut full = Matrix6::zeros();
    full.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&cov_w.fixed_view::<3, 3>(0, 0));
    full.fixed_view_mut::<3, 3>(3, 3).copy_from(&cov_p);
    let cross = cov_w.fixed_view::<3, 6>(0, 0) * jac.transpose();
    full.fixed_view_mut::<3, 3>(0, 3).copy_from(&cross);
    full.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&cross.transpose());
    full
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point3, Vector3};

    use super::admitting_face;
    use crate::model::{LinkSurface, SurfaceOptions};

    /// The cube [−1, 1]³, two triangles a side, outward normals.
    fn cube() -> LinkSurface {
        let v: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                let s = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
                Point3::new(s(1), s(2), s(4))
            })
            .collect();
        let quads = [
            [0u32, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let f: Vec<[u32; 3]> = quads
            .iter()
            .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
            .collect();
        LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("cube builds")
    }

    /// The face the line through `at` along `dir` hits at `at`, and the face `admitting_face` gives there.
    fn admitted_at(
        surface: &LinkSurface,
        at: Point3<f64>,
        dir: Vector3<f64>,
    ) -> (usize, Option<usize>) {
        let mut found = None;
        surface.line_hits(&at, &dir, |hit| {
            if (hit.point - at).norm() < 1e-9 {
                found = Some((hit.face, admitting_face(surface, &hit, &dir, 0.6)));
            }
        });
        found.expect("the line meets the cube at `at`")
    }

    #[test]
    fn a_force_outside_the_hit_face_s_cone_starts_on_the_neighbour_that_admits_it() {
        let surface = cube();
        let at = Point3::new(0.95, 0.1, 1.0);
        // Pushing into the top face: its own face admits it.
        let (top, face) = admitted_at(&surface, at, -Vector3::z());
        assert_eq!(face, Some(top));
        assert!(surface.normal(top).z > 0.99);
        // 68° from the top's inward normal, 22° from the +x side's: outside the top's cone of μ = 0.6
        // (31°), inside the side's, whose face across the edge is the one given.
        let (hit, face) = admitted_at(&surface, at, Vector3::new(-1.0, 0.0, -0.4));
        assert_eq!(hit, top);
        let side = face.expect("the side admits the force");
        assert!(surface.normal(side).x > 0.99, "{:?}", surface.normal(side));
        // 55° from every face's inward normal: no face about the hit admits it.
        assert_eq!(
            admitted_at(&surface, at, Vector3::new(-1.0, -1.0, -1.0)).1,
            None
        );
    }
}
