//! The solution sets of the geometric stage (§4.3): the linearised d = 2 plane of an ill-conditioned link
//! (Algorithm 12 on (4.21)–(4.23)), the surface region of an exactly singular family (the stretched arm) and
//! the shoulder-point sets of links 3–5 (4.24)–(4.25), each cut with the link mesh. They set the kind of the
//! answer and give the evidence stages their members as starting points.

use nalgebra::{Point3, Vector3};

use super::{
    Estimator, FACE_GRID, GRID_CONE_MARGIN, GRID_ISOTROPY, MAX_SET_FORCE, NEAR_SET, PointForce,
    SolvedLine,
};
use crate::estimate::{FaceMember, Origin, Segment};
use crate::friction::in_friction_cone;
use crate::linearised::{Linearised, PointSystem, force_at_point};
use crate::refine::FaceContact;
use crate::solution_set::{ForceSet, ShoulderSet, cone_pieces};
use crate::wrench::chi2_bound;

impl Estimator<'_> {
    /// D_k (4.16) at the solved line's point nearest the link (Algorithm 15, lines 6–18): the noise-aware rank
    /// says whether the torques fix the line (d = 1) or only a plane of lines (d = 2). The closed-form line
    /// stands for the thesis's Gauss–Newton partial solution from the joint origin: it is the weighted
    /// least-squares solution already (for k = 5 both roots of the quadric), so `iterations` is 0 for it;
    /// the least wrench W₀ of a family is not a pure force and gets the Gauss–Newton steps.
    pub(super) fn linearise(
        &self,
        solved: &SolvedLine,
        tau: &[f64],
        iterations: usize,
    ) -> Option<Linearised> {
        let (surface, pose, origin, dir) = self.line_on_link(solved)?;
        let (lo, hi) = surface.aabb();
        let centre = nalgebra::center(&lo, &hi);
        let along = (centre - origin).dot(&dir) / dir.norm_squared();
        let point = pose * (origin + dir * along);
        let n = self.model.n_joints();
        Linearised::solve(
            &self.kin,
            tau,
            &self.weights[..n],
            solved.k,
            (solved.line.force, point),
            0.5 * (hi - lo).norm(),
            iterations,
        )
    }

    /// The d = 2 set of an ill-conditioned link (§4.4.2, Algorithm 12 case d = 2 on the linearised plane
    /// (4.21)–(4.23)): the plane through the partial solution spanned by F and the line's free displacement,
    /// cut with Ω_k through the BVH. Each cut carries the weighted least-squares force at its centre;
    /// the cut belongs to the set when that force lies in its face's friction cone and explains the first k
    /// torques within the χ² bound (k − 3 degrees of freedom) — the noise, not the linearisation, limits how
    /// far the set reaches, and the slice only visits the band of the plane where the bound can hold. Its
    /// member with the least residual becomes a candidate: unlike an exact pencil, the residual varies over
    /// this set, and the least is the likeliest.
    ///
    /// With `promoted` false the line itself is fixed (d = 1) but meets no feasible point: the band is then
    /// the noise's alternatives to it, its segments carry d = 1 and its member is flagged approximate.
    pub(super) fn linearised_set(
        &mut self,
        k: usize,
        lin: &Linearised,
        normal: &Vector3<f64>,
        promoted: bool,
        tau: &[f64],
    ) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let n = self.model.n_joints();
        let pose = *self.kin.link_pose(k);
        let (plane_point, plane_normal) = (
            pose.inverse_transform_point(&lin.point),
            pose.inverse_transform_vector(normal),
        );
        let (kin, weights, mu) = (&self.kin, &self.weights[..n], self.config.friction);
        let bound = chi2_bound(k.saturating_sub(3));
        let mut best: Option<(f64, FaceContact)> = None;
        let estimate = &mut self.estimate;
        let line_dir = pose.inverse_transform_vector(&lin.force);
        let f_hat = lin.force.normalize();
        let beyond_band = |x: &Point3<f64>| {
            let r = x - lin.point;
            (r - f_hat * f_hat.dot(&r)).norm() > lin.band
        };
        // Faces turned too far from the force for any member's force to enter their cone (the far side
        // of the link, mostly) are rejected before the force solve; 0.05 rad covers the linearisation.
        let widest_angle = mu.atan() + lin.max_turn + 0.05;
        let facing = |inward: &Vector3<f64>| {
            widest_angle >= std::f64::consts::PI || inward.dot(&f_hat) >= widest_angle.cos()
        };
        let visit = |face, a, b| {
            let (a, b) = (pose * a, pose * b);
            let inward = -(pose.rotation * surface.normal(face));
            let centre = nalgebra::center(&a, &b);
            if beyond_band(&centre) || !facing(&inward) {
                return;
            }
            let Some((force, residual)) = force_at_point(kin, tau, weights, k, &centre) else {
                return;
            };
            if residual > bound
                || force.norm() > MAX_SET_FORCE
                || !in_friction_cone(&inward, &force, mu)
            {
                return;
            }
            // One force per cut, at its centre, as Algorithm 12 does: the cuts are a face wide.
            estimate.push_segment(Segment {
                link: k,
                face,
                a,
                b,
                force_a: force,
                force_b: force,
                rank_deficiency: if promoted { 2 } else { 1 },
            });
            if best.as_ref().is_none_or(|(r, _)| residual < *r) {
                let member = FaceContact {
                    point: centre,
                    force,
                    face,
                };
                best = Some((residual, member));
            }
        };
        surface.plane_slice_near_line(
            &plane_point,
            &plane_normal,
            (&plane_point, &line_dir, lin.band),
            visit,
        );
        if let Some((_, member)) = best {
            self.push_candidate(k, member, None, Origin::SolutionSet, !promoted, tau);
        }
    }

    /// The surface-region set of link k ([`Kind::SurfaceRegion`]): the faces holding a point where the
    /// Σ_τ⁻²-weighted least-squares force explains the first k torques within χ²(k − 3) and lies in the
    /// face's friction cone. The exact solutions form curves on the surface (four independent torques for the
    /// five parameters of a contact) or regions (k = 4: three independent torques fix F at almost every
    /// point); the noise widens them. Each face is tested at its centroid and, when the centroid is within
    /// `NEAR_SET` × the bound, on a barycentric grid of `FACE_GRID` steps per edge: near the common axis the
    /// force changes fast across one face.
    /// Its member whose force is closest to the surface normal (Hypothesis 6) becomes a candidate. Every
    /// face of the link is visited — one least-squares solve each and up to 15 more near the set, far more
    /// work than any other call, but only in these exactly singular poses.
    pub(super) fn surface_set(&mut self, k: usize, tau: &[f64]) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let n = self.model.n_joints();
        let pose = *self.kin.link_pose(k);
        let (kin, weights, mu) = (&self.kin, &self.weights[..n], self.config.friction);
        let bound = chi2_bound(k.saturating_sub(3));
        let mut best: Option<(f64, FaceContact)> = None;
        for face in 0..surface.face_count() {
            let inward = -(pose.rotation * surface.normal(face));
            let [a, b, c] = surface.vertices(face).map(|v| pose * v).map(|v| v.coords);
            let centroid = (a + b + c) / 3.0;
            let admits = |x: &Point3<f64>, force: &Vector3<f64>, residual: f64| {
                residual <= bound
                    && force.norm() <= MAX_SET_FORCE
                    && in_friction_cone(&inward, force, mu)
                    && force.iter().chain(x.coords.iter()).all(|v| v.is_finite())
            };
            let sample = |x: Vector3<f64>| {
                let x = Point3::from(x);
                force_at_point(kin, tau, weights, k, &x)
                    .map(|(f, r)| (x, f, r))
                    .filter(|(x, f, r)| admits(x, f, *r))
            };
            // The centroid decides whether the face is near the set at all: far from it every point's residual
            // is large. A near face whose centroid fails is tested on a barycentric grid (vertices, edge
            // points, interior) unless the force there is well determined, explains the torques and lies
            // far outside the cone (most faces of a k = 4 region): across one face it then turns too little
            // to enter the cone.
            let system = PointSystem::at(kin, tau, weights, k, &Point3::from(centroid));
            let at_centroid = system.solve();
            let near = at_centroid.is_some_and(|(_, r)| r <= NEAR_SET * bound);
            let settled = |force: &Vector3<f64>, residual: f64| {
                residual <= bound
                    && system.isotropy() >= GRID_ISOTROPY
                    && force.angle(&inward) >= mu.atan() + GRID_CONE_MARGIN
            };
            let admitted = at_centroid
                .map(|(f, r)| (Point3::from(centroid), f, r))
                .filter(|(x, f, r)| admits(x, f, *r))
                .or_else(|| {
                    let (force, residual) = at_centroid.filter(|_| near)?;
                    if settled(&force, residual) {
                        return None;
                    }
                    (0..=FACE_GRID).find_map(|i| {
                        (0..=FACE_GRID - i).find_map(|j| {
                            let (u, v) = (i as f64 / FACE_GRID as f64, j as f64 / FACE_GRID as f64);
                            sample(a + (b - a) * u + (c - a) * v)
                        })
                    })
                });
            let Some((point, force, residual)) = admitted else {
                continue;
            };
            self.estimate.push_face(FaceMember {
                link: k,
                face,
                patch: None,
                point,
                force,
                residual,
                probability: 0.0,
            });
            let angle = force.angle(&inward);
            if best.as_ref().is_none_or(|(b, _)| angle < *b) {
                best = Some((angle, FaceContact { point, force, face }));
            }
        }
        if let Some((_, member)) = best {
            self.push_candidate(k, member, None, Origin::SolutionSet, false, tau);
        }
    }

    /// The solution set of link k (§4.3.1): the plane Π of its action lines cut with Ω_k through the BVH,
    /// each cut clipped to where the friction cone admits the set's force — for the pencil (d = 2) the force
    /// of the line through the point, for d = 3 some force of the range (4.24)–(4.25). Its representative
    /// member becomes a candidate (Hypotheses 6–7): the segment centre whose force is closest to the surface
    /// normal, searched over the force range for d = 3.
    pub(super) fn solution_set(&mut self, k: usize, set: &ShoulderSet, tau: &[f64]) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let pose = *self.kin.link_pose(k);
        let normal = set.plane_normal();
        let (plane_point, plane_normal) = (
            pose.inverse_transform_point(&set.shoulder),
            pose.inverse_transform_vector(&normal),
        );
        let mu = self.config.friction;
        let first = self.estimate.n_segments;
        let estimate = &mut self.estimate;
        // A pencil's forces lie in its plane, and no force in a plane is nearer to a face's normal than the
        // plane itself: faces tilted out of it by more than the cone's half-angle hold no member.
        let pencil = matches!(set.forces, ForceSet::Pencil { .. });
        let tilt_limit = mu.atan().sin() * plane_normal.norm();
        surface.plane_slice(&plane_point, &plane_normal, |face, a, b| {
            if pencil && surface.normal(face).dot(&plane_normal).abs() > tilt_limit {
                return;
            }
            let (a, b) = (pose * a, pose * b);
            let inward = -(pose.rotation * surface.normal(face));
            match set.forces {
                ForceSet::Pencil { vertex } => {
                    // Force direction ∥ s(u)·(x(u) − V), s the sign of M_S·((x − S) × (S − V)), linear in u.
                    let along = (a - vertex, b - a);
                    let c0 = (a - set.shoulder).cross(&(set.shoulder - vertex));
                    let c1 = (b - a).cross(&(set.shoulder - vertex));
                    let sign = (set.moment.dot(&c0), set.moment.dot(&c1));
                    cone_pieces(
                        &inward,
                        &along.0,
                        &along.1,
                        sign,
                        mu,
                        (0.0, 1.0),
                        |u0, u1| {
                            let (pa, pb) = (a + (b - a) * u0, a + (b - a) * u1);
                            // Near the line S–V the pencil's force grows without bound (its line passes
                            // close to S with the moment M_S). A piece whose ends exceed MAX_SET_FORCE is
                            // sampled at PARTS + 1 points and only its runs of bounded samples are kept:
                            // beyond the bound it is no physical contact.
                            const PARTS: usize = 8;
                            let force_at = |w: f64| {
                                let x = pa + (pb - pa) * w;
                                set.pencil_force(&vertex, &x)
                                    .filter(|f| f.norm() <= MAX_SET_FORCE)
                                    .map(|f| (x, f))
                            };
                            let mut push = |(xa, fa): PointForce, (xb, fb): PointForce| {
                                estimate.push_segment(Segment {
                                    link: k,
                                    face,
                                    a: xa,
                                    b: xb,
                                    force_a: fa,
                                    force_b: fb,
                                    rank_deficiency: 2,
                                });
                            };
                            if let (Some(ea), Some(eb)) = (force_at(0.0), force_at(1.0)) {
                                push(ea, eb);
                                return;
                            }
                            let mut run: Option<(PointForce, PointForce)> = None;
                            for part in 0..=PARTS {
                                match (force_at(part as f64 / PARTS as f64), run) {
                                    (Some(end), Some((start, _))) => run = Some((start, end)),
                                    (Some(end), None) => run = Some((end, end)),
                                    (None, Some((start, last))) => {
                                        push(start, last);
                                        run = None;
                                    }
                                    (None, None) => {}
                                }
                            }
                            if let Some((start, last)) = run {
                                push(start, last);
                            }
                        },
                    );
                }
                ForceSet::Plane => {
                    let centre = nalgebra::center(&a, &b);
                    let Some((least, r)) = set.force_line(&centre) else {
                        return;
                    };
                    // Along r = x − S the torques bound no magnitude: the range is capped at MAX_SET_FORCE.
                    let reach = MAX_SET_FORCE / r.norm();
                    let mut range = None;
                    cone_pieces(
                        &inward,
                        &least,
                        &r,
                        (1.0, 0.0),
                        mu,
                        (-reach, reach),
                        |t0, t1| {
                            range.get_or_insert((t0, t1));
                        },
                    );
                    if let Some((t0, t1)) = range {
                        estimate.push_segment(Segment {
                            link: k,
                            face,
                            a,
                            b,
                            force_a: least + r * t0,
                            force_b: least + r * t1,
                            rank_deficiency: 3,
                        });
                    }
                }
                ForceSet::Unique => {}
            }
        });
        if self.estimate.n_segments == first {
            self.empty_set_links |= 1 << k;
            self.empty_set_planes[k] = (set.shoulder, normal);
        }
        let mut best: Option<(f64, Point3<f64>, Vector3<f64>, usize)> = None;
        for seg in &self.estimate.segments()[first..] {
            let inward = -(pose.rotation * surface.normal(seg.face));
            let centre = nalgebra::center(&seg.a, &seg.b);
            let mut consider = |force: Vector3<f64>| {
                let angle = force.angle(&inward);
                if best.as_ref().is_none_or(|b| angle < b.0) {
                    best = Some((angle, centre, force, seg.face));
                }
            };
            match set.forces {
                ForceSet::Pencil { vertex } => {
                    if let Some(f) = set.pencil_force(&vertex, &centre) {
                        consider(f);
                    }
                }
                _ => {
                    for w in [0.0, 0.25, 0.5, 0.75, 1.0] {
                        consider(seg.force_a * (1.0 - w) + seg.force_b * w);
                    }
                }
            }
        }
        if let Some((_, point, force, face)) = best {
            let member = FaceContact { point, force, face };
            self.push_candidate(k, member, None, Origin::SolutionSet, false, tau);
        }
    }
}
