//! The contact of a rank-3 link that best explains the torques when its action line misses the surface:
//! least squares of the extended system with the point held to the surface Ω_k and the force to the cone.
//!
//! With θ = [F; M_z] about the joints' centroid Ō, the torques' misfit is quadratic around the closed form
//! θ̂ (3.13): ‖τ − Aθ‖² = r₀² + (θ − θ̂)ᵀ H (θ − θ̂), H = AᵀA = diag(S, k) by (3.12), with
//! S = [[S_yy, −S_xy], [−S_xy, S_xx]] and S⁻¹ = [[S_xx, S_xy], [S_xy, S_yy]]/D_F (3.14). A contact at p
//! adds the one constraint that its line passes through p, gᵀθ = 0 with g = (−r_y, r_x, −1), r = p − Ō,
//! and gᵀθ̂ = (p − Ō) × F̂ − M̂ = f(p), the line's side function of `application_points`. The least misfit
//! with the point at p is then
//!
//! ```text
//! r(p)² = r₀² + f(p)²/v(p),   v(p) = gᵀH⁻¹g = (r_y² S_xx − 2 r_x r_y S_xy + r_x² S_yy)/D_F + 1/k,
//! F(p) = F̂ − S⁻¹ g_F f(p)/v(p),
//! ```
//!
//! the squared distance of p from the estimated line in units of its standard deviation v(p)σ² — not the
//! Euclidean distance. On a segment p(t) = s_i + t (s_{i+1} − s_i), f = a + bt is affine and
//! v = v₀ + v₁t + v₂t² quadratic, so f²/v is stationary only where f = 0 (the crossing) or at
//! t* = (a v₁ − 2b v₀)/(b v₁ − 2a v₂); with t = 0 and t = 1 these are all its candidates.
//!
//! When F(p) leaves the cone (1.9), the best force at p is on one of its edges b (the misfit is convex in
//! F). With F = λb and M_z = (p − Ō) × F = λ (r₀ × b) + λt (d × b), θ is linear in (λ, μ = λt): a 2 × 2
//! least-squares problem, whose solution counts when λ ≥ 0 and 0 ≤ μ ≤ λ; otherwise the optimum lies on
//! t = 0 or t = 1, a one-unknown problem for λ ≥ 0. So each segment's optimum is exact, in closed form.
//! Two cheap bounds from below, of f²/v over the segment (from f and v at its nodes, each node's computed
//! once: f is affine and v convex along a segment) and of the force's part of the misfit over the cone,
//! pick the segments to solve: the one of least bound first, then only those whose bound can beat the best
//! so far; the cone's bound is computed only where f²/v's alone does not already lose. Everything runs in
//! the link's frame, the quadratic's matrices rotated once.

use nalgebra::{Point2, Vector2};

use super::application_points::Cone;
use super::arm::{LinkFrame, MAX_SEGMENTS_PER_LINK, SurfaceSegment};
use super::closed_form::{ActionLine, JointScatter, cross};

/// A contact on a link's surface and the misfit it adds to the fit's residual: r(p)² − r₀² \[N²·m²\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SurfaceFit {
    pub point: Point2<f64>,
    pub force: Vector2<f64>,
    pub excess: f64,
}

/// The contact on the surface `segments` of the link at `frame` that best explains the torques of the
/// fit (`line`, `scatter`), with its force inside `cone`, base frame. `None` when no finite one exists.
pub(crate) fn surface_fit(
    segments: &[SurfaceSegment],
    frame: &LinkFrame,
    line: &ActionLine,
    scatter: &JointScatter,
    cone: &Cone,
) -> Option<SurfaceFit> {
    let quadratic = Quadratic::new(line, scatter, frame)?;
    let segments = &segments[..segments.len().min(MAX_SEGMENTS_PER_LINK)];
    let magnitude = quadratic.force.norm();
    let with_cone = |partial: f64, segment: &SurfaceSegment| {
        partial.max(quadratic.cone_bound(&segment.inward, magnitude, cone))
    };
    // Each segment's bound, and whether it has its cone part (a bit per segment): the profile's part
    // alone, the cheaper one, where that already loses (it only grows with the cone's part). f and v at
    // every node once: a node ends one segment and starts the next. Every segment's bound is written before
    // it is read, so the array's initial zeros are never used.
    let mut bounds = [0.0; MAX_SEGMENTS_PER_LINK];
    let mut complete = 0_u64;
    let mut first: Option<(usize, f64)> = None;
    let mut start = quadratic.at_node(&segments.first()?.start);
    for (i, segment) in segments.iter().enumerate() {
        let end = quadratic.at_node(&segment.end);
        let partial = profile_bound(std::mem::replace(&mut start, end), end);
        if first.is_some_and(|(_, least)| partial >= least) {
            bounds[i] = partial;
            continue;
        }
        let full = with_cone(partial, segment);
        bounds[i] = full;
        complete |= 1 << i;
        if first.is_none_or(|(_, least)| full < least) {
            first = Some((i, full));
        }
    }
    // The segment of the least bound first: its fit usually bounds every other from above.
    let (first, _) = first?;
    let mut best = quadratic.on_segment(&segments[first], cone);
    // `known` is the bound, or its profile part alone where it is not `complete`.
    for (i, (segment, &known)) in segments.iter().zip(&bounds).enumerate() {
        let least = best.map_or(f64::INFINITY, |b| b.excess);
        if i == first || known >= least {
            continue;
        }
        if complete & 1 << i == 0 && with_cone(known, segment) >= least {
            continue;
        }
        if let Some(fit) = quadratic.on_segment(segment, cone)
            && fit.excess < least
        {
            best = Some(fit);
        }
    }
    best.map(|fit| SurfaceFit {
        point: frame.to_world(&(quadratic.centroid + fit.point.coords)),
        force: frame.rotate(&fit.force),
        excess: fit.excess,
    })
}

/// The misfit around θ̂ in the link's frame: F̂, M̂ about Ō, S⁻¹ (the force's covariance per unit torque
/// variance), S and k.
struct Quadratic {
    centroid: Point2<f64>,
    force: Vector2<f64>,
    moment: f64,
    covariance: Symmetric,
    precision: Symmetric,
    /// F̂ᵀ S F̂: the force part of the excess of F = 0, the most [`Quadratic::cone_bound`] can be.
    zero_force_excess: f64,
    count: f64,
    /// 1/k, M̂'s variance per unit torque variance.
    moment_variance: f64,
}

/// A symmetric 2 × 2 matrix [[xx, xy], [xy, yy]].
#[derive(Clone, Copy)]
struct Symmetric {
    xx: f64,
    xy: f64,
    yy: f64,
}

impl Symmetric {
    /// Rᵀ M R: the matrix of the same form in the frame.
    fn in_frame(&self, frame: &LinkFrame) -> Self {
        let (c, s) = (frame.cos, frame.sin);
        let (cc, cs, ss) = (c * c, c * s, s * s);
        Self {
            xx: self.xx * cc + 2.0 * self.xy * cs + self.yy * ss,
            xy: (self.yy - self.xx) * cs + self.xy * (cc - ss),
            yy: self.xx * ss - 2.0 * self.xy * cs + self.yy * cc,
        }
    }

    /// xᵀ M y.
    fn form(&self, x: &Vector2<f64>, y: &Vector2<f64>) -> f64 {
        x.x * y.x * self.xx + (x.x * y.y + x.y * y.x) * self.xy + x.y * y.y * self.yy
    }

    fn apply(&self, x: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.xx * x.x + self.xy * x.y, self.xy * x.x + self.yy * x.y)
    }
}

/// g_F = (−r_y, r_x), the force part of the constraint of a contact at r.
fn constraint(r: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-r.y, r.x)
}

/// A bound from below of f²/v on a segment from f and v at its ends, `(f, v)` each, in one division: 0 if
/// f changes sign, else the least f² (f is affine) over the largest v, at an end (v is convex: S⁻¹ is
/// positive definite). Infinite where v is not finite, as the segment has no profile then.
fn profile_bound(start: (f64, f64), end: (f64, f64)) -> f64 {
    let ((f_start, v_start), (f_end, v_end)) = (start, end);
    if !(v_start.is_finite() && v_end.is_finite()) {
        return f64::INFINITY;
    }
    if f_start * f_end <= 0.0 {
        return 0.0;
    }
    (f_start * f_start).min(f_end * f_end) / v_start.max(v_end)
}

/// f(t) = a + bt and v(t) = v₀ + v₁t + v₂t² on one segment, r(t) = `start` + t `along` relative to Ō.
struct Profile {
    start: Vector2<f64>,
    along: Vector2<f64>,
    a: f64,
    b: f64,
    v: [f64; 3],
}

impl Profile {
    fn at(&self, t: f64) -> f64 {
        let f = self.a + self.b * t;
        f * f / (self.v[0] + t * (self.v[1] + t * self.v[2]))
    }

    /// Where f²/v can be least on [0, 1]: the ends, the crossing f = 0 and the stationary point t*.
    fn candidates(&self) -> [f64; 4] {
        let [v0, v1, v2] = self.v;
        let (a, b) = (self.a, self.b);
        [
            0.0,
            1.0,
            -a / b,
            (a * v1 - 2.0 * b * v0) / (b * v1 - 2.0 * a * v2),
        ]
    }

    /// (t, f²/v) at its least on [0, 1] (infinite when nothing is finite).
    fn least(&self) -> (f64, f64) {
        let mut least = (0.0, f64::INFINITY);
        for t in self.candidates() {
            if (0.0..=1.0).contains(&t) {
                let value = self.at(t);
                if value.is_finite() && value < least.1 {
                    least = (t, value);
                }
            }
        }
        least
    }
}

impl Quadratic {
    fn new(line: &ActionLine, scatter: &JointScatter, frame: &LinkFrame) -> Option<Self> {
        let (sxx, syy, sxy) = (scatter.sxx, scatter.syy, scatter.sxy);
        let determinant = sxx * syy - sxy * sxy;
        let moment = line.constant - cross(&scatter.centroid.coords, &line.force);
        let finite = [moment, determinant, sxx, syy, sxy]
            .iter()
            .chain(line.force.iter())
            .all(|v| v.is_finite());
        if !(finite && determinant > 0.0 && scatter.count > 0.0) {
            return None;
        }
        let covariance = Symmetric {
            xx: sxx / determinant,
            xy: sxy / determinant,
            yy: syy / determinant,
        };
        let precision = Symmetric {
            xx: syy,
            xy: -sxy,
            yy: sxx,
        };
        let force = frame.unrotate(&line.force);
        let precision = precision.in_frame(frame);
        Some(Self {
            centroid: frame.to_local(&scatter.centroid),
            force,
            moment,
            covariance: covariance.in_frame(frame),
            precision,
            zero_force_excess: precision.form(&force, &force),
            count: scatter.count,
            moment_variance: 1.0 / scatter.count,
        })
    }

    /// A bound from below of the misfit of any contact on a segment of inward normal `inward`: the force
    /// part of the excess alone, min over the cone of (F − F̂)ᵀ S (F − F̂), 0 when F̂ is inside, else at F̂'s
    /// projection (in S) on the nearer edge. It keeps the segments the force would have to turn round to
    /// push into from being solved. `magnitude` is |F̂|.
    fn cone_bound(&self, inward: &Vector2<f64>, magnitude: f64, cone: &Cone) -> f64 {
        if cone.admits(&self.force, magnitude, inward) {
            return 0.0;
        }
        let total = self.zero_force_excess;
        cone.edges(inward)
            .iter()
            .map(|edge| {
                let projection = self.precision.form(edge, &self.force).max(0.0);
                total - projection * projection / self.precision.form(edge, edge)
            })
            .fold(total, f64::min)
            .max(0.0)
    }

    /// v's bilinear form: g_F(u)ᵀ S⁻¹ g_F(w).
    fn spread(&self, u: &Vector2<f64>, w: &Vector2<f64>) -> f64 {
        self.covariance.form(&constraint(u), &constraint(w))
    }

    /// (θ − θ̂)ᵀ H (θ − θ̂) for θ = [F; M].
    fn excess(&self, force: &Vector2<f64>, moment: f64) -> f64 {
        let df = force - self.force;
        let dm = moment - self.moment;
        self.precision.form(&df, &df) + self.count * dm * dm
    }

    /// (f, v) at a node `p` of the surface (link frame).
    fn at_node(&self, p: &Point2<f64>) -> (f64, f64) {
        let r = p - self.centroid;
        (
            cross(&r, &self.force) - self.moment,
            self.spread(&r, &r) + self.moment_variance,
        )
    }

    fn profile(&self, segment: &SurfaceSegment) -> Option<Profile> {
        let start = segment.start - self.centroid;
        let along = segment.end - segment.start;
        let profile = Profile {
            start,
            along,
            a: cross(&start, &self.force) - self.moment,
            b: cross(&along, &self.force),
            v: [
                self.spread(&start, &start) + self.moment_variance,
                2.0 * self.spread(&start, &along),
                self.spread(&along, &along),
            ],
        };
        profile.v.iter().all(|v| v.is_finite()).then_some(profile)
    }

    /// The contact at t with the force of least misfit there, without the cone: F(p) = F̂ − S⁻¹ g_F f/v.
    fn unconstrained(&self, profile: &Profile, t: f64) -> SurfaceFit {
        let r = profile.start + t * profile.along;
        let f = profile.a + profile.b * t;
        let v = profile.v[0] + t * (profile.v[1] + t * profile.v[2]);
        SurfaceFit {
            point: Point2::from(r),
            force: self.force - self.covariance.apply(&constraint(&r)) * (f / v),
            excess: f * f / v,
        }
    }

    /// The best contact on `segment` (relative to Ō, link frame) with its force in the cone.
    fn on_segment(&self, segment: &SurfaceSegment, cone: &Cone) -> Option<SurfaceFit> {
        let profile = self.profile(segment)?;
        let inward = &segment.inward;
        let admits = |fit: &SurfaceFit| {
            fit.excess.is_finite() && cone.admits(&fit.force, fit.force.norm(), inward)
        };
        let (t, _) = profile.least();
        let unconstrained = self.unconstrained(&profile, t);
        if admits(&unconstrained) {
            return Some(unconstrained);
        }
        // The unconstrained best leaves the cone: the best point inside it has its force on an edge, or is
        // one of the other candidates whose force is inside.
        let mut best: Option<SurfaceFit> = None;
        for other in profile.candidates() {
            // t itself (the same bits, the same fit) is out.
            if other.to_bits() == t.to_bits() || !(0.0..=1.0).contains(&other) {
                continue;
            }
            let fit = self.unconstrained(&profile, other);
            // The first of equal excesses.
            if admits(&fit) && best.is_none_or(|b| fit.excess.total_cmp(&b.excess).is_lt()) {
                best = Some(fit);
            }
        }
        for edge in cone.edges(inward) {
            if let Some(fit) = self.on_edge(&profile, &edge)
                && best.is_none_or(|b| fit.excess < b.excess)
            {
                best = Some(fit);
            }
        }
        best
    }

    /// The best contact on the segment with F = λ `edge`, λ ≥ 0.
    fn on_edge(&self, profile: &Profile, edge: &Vector2<f64>) -> Option<SurfaceFit> {
        let (start, along) = (&profile.start, &profile.along);
        // θ = λ u + μ w: u = [b; r₀ × b], w = [0; d × b].
        let alpha = cross(start, edge);
        let beta = cross(along, edge);
        let k = self.count;
        let edge_edge = self.precision.form(edge, edge);
        let edge_force = self.precision.form(edge, &self.force);
        let uu = edge_edge + k * alpha * alpha;
        let uw = k * alpha * beta;
        let ww = k * beta * beta;
        let u_hat = edge_force + k * alpha * self.moment;
        let w_hat = k * beta * self.moment;
        let determinant = uu * ww - uw * uw;
        let lambda = (u_hat * ww - w_hat * uw) / determinant;
        let mu = (uu * w_hat - uw * u_hat) / determinant;
        let at = |t: f64, lambda: f64| {
            let r = start + t * along;
            let force = lambda * edge;
            SurfaceFit {
                point: Point2::from(r),
                force,
                excess: self.excess(&force, cross(&r, &force)),
            }
        };
        if determinant > 0.0 && lambda > 0.0 && (0.0..=lambda).contains(&mu) {
            let fit = at(mu / lambda, lambda);
            if fit.excess.is_finite() {
                return Some(fit);
            }
        }
        // The optimum is on a face of λ ≥ 0, 0 ≤ μ ≤ λ: an end of the segment.
        let mut best: Option<SurfaceFit> = None;
        for t in [0.0, 1.0] {
            let moment_arm = cross(&(start + t * along), edge);
            let norm = edge_edge + k * moment_arm * moment_arm;
            let projection = edge_force + k * moment_arm * self.moment;
            let fit = at(t, (projection / norm).max(0.0));
            // The first of equal excesses.
            if fit.excess.is_finite()
                && best.is_none_or(|b| fit.excess.total_cmp(&b.excess).is_lt())
            {
                best = Some(fit);
            }
        }
        best
    }
}
