//! What the torques say about a contact at one point of one link: the best force there, its residual and the
//! likelihood of the point — the quantity every candidate and every member of a solution set is ranked by.
//!
//! **Model.** A single contact on link k with force F at p gives τ = J_k(p)ᵀF + ε (1.11), ε ~ N(0, Σ_τ)
//! (Table 4.8), with the joints past k feeling nothing. About the link frame's origin the wrench of the
//! contact is W = B(p)F, B(p) = [I; [p]×] (so M = p × F), and τ_i = c_iᵀW with c_i = [o_i × e_i; e_i], the
//! columns of the extended Jacobian (4.3) about that origin. With G = Σ_{i≤k} c_i c_iᵀ/σ_i²,
//! h = Σ_{i≤k} c_i τ_i/σ_i² and t = Σ_{i≤n} τ_i²/σ_i², the weighted residual at (p, F) is
//!
//! ```text
//! r(p, F) = t − 2 b(p)ᵀF + Fᵀ N(p) F,   N(p) = B(p)ᵀ G B(p),   b(p) = B(p)ᵀ h,
//! ```
//!
//! so one 6×6 matrix per link and call serves every point: a point costs a 3×3 solve.
//!
//! **Likelihood.** The force is unknown; it is integrated out under a prior F ~ N(0, σ_F² I) (the scale of
//! the forces people exert on a cobot, [`Config::force_prior_sigma`](super::Config::force_prior_sigma)). That
//! Gaussian integral is exact:
//!
//! ```text
//! ln p(τ | k, p) = −½ [t − bᵀ(N + λI)⁻¹b] − ½ ln det(I + σ_F² N) + const,   λ = 1/σ_F².
//! ```
//!
//! The second term is the Occam factor: a point whose torques fix F tightly (large N) must also explain them
//! tightly. Without it a link near the base, whose points leave F free along the line through the shoulder,
//! would explain any torques with some kilonewton force. The friction cone (1.17) truncates the prior: when
//! the unconstrained force leaves the cone, the force is the best one inside it (on its boundary, found by a
//! one-dimensional search over the boundary's azimuth) and the quadratic is evaluated there.
//!
//! **Normal pushes.** People push mostly along the surface normal; the cone bounds only the tangential part.
//! The prior is therefore a mixture (optional, [`Config::normal_push_probability`](super::Config::normal_push_probability)):
//! with probability w a normal push F ~ N(0, Σ_ν), Σ_ν = σ_F² ννᵀ + σ_t² (I − ννᵀ) for the inward normal ν,
//! else the isotropic N(0, σ_F² I), each truncated to the cone C and normalised over it:
//!
//! ```text
//! π(F) = w N(F; 0, Σ_ν) / P_ν(C) + (1 − w) N(F; 0, σ_F² I) / P_I(C),   F ∈ C,
//! P_I(C) = (1 − cos α)/2,   P_ν(C) = ½ [1 − (1 + μ² σ_F²/σ_t²)^(−½)],
//! ```
//!
//! (P_ν(C) is ∫₀^∞ N(F_n; 0, σ_F²) P(|F_t| ≤ μ F_n) dF_n, a Gaussian integral; σ_t = σ_F gives P_I(C).) Each
//! component's evidence is the Gaussian integral above with its own prior covariance,
//! −½ [t − bᵀ(N + Σ⁻¹)⁻¹b] − ½ ln det(N + Σ⁻¹) − ½ ln det Σ, so the likelihood is their weighted sum. The
//! normal push matters for the k-index ambiguity (§4.3.1): on the iiwa's cylindrical links a normal force
//! passes through the link's own axis, its joint feels nothing, and under the isotropic prior alone the link
//! below (which predicts that zero exactly) wins by the Occam factor of the joint's torque; under the
//! mixture, the normal push predicts it too. The fit's force, residual and penalised residual stay the
//! isotropic component's (the χ² tests of the sets read them); only the likelihood mixes.

use nalgebra::{Matrix3, Matrix6, Point3, SMatrix, SVector, Vector3, Vector6};

use crate::kinematics::Kinematics;
use crate::numerics::Spd3;

/// Azimuths sampled on the cone boundary before the best one is refined: the 16 of `UNIT_CIRCLE`.
const BOUNDARY_SAMPLES: usize = UNIT_CIRCLE.len();
/// Newton steps on the boundary from the best sampled azimuth (each step quadratically convergent, so few).
const BOUNDARY_STEPS: usize = 3;

/// The force prior and the friction cone a [`LinkEvidence`] applies.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ForceModel {
    /// λ = 1/σ_F².
    pub prior_information: f64,
    /// ln σ_F.
    pub ln_prior_sigma: f64,
    /// (cos, sin) of the cone's half-angle atan μ.
    pub cone: (f64, f64),
    /// The normal-push component of the prior (module docs), `None` for the isotropic prior alone.
    pub normal_push: Option<NormalPush>,
}

/// The normal-push component of the force prior, relative to the isotropic one: the likelihood is
/// ln[eᵃ + eᵇ], a = `ln_isotropic` + ln p_I(τ | k, p), b = `ln_normal` − ½ q_ν − ½ ln det(N + Σ_ν⁻¹), so that
/// both components share the isotropic one's additive constant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NormalPush {
    /// 1/σ_t².
    pub tangential_information: f64,
    /// ln w − ln(P_ν(C)/P_I(C)) − ½ ln det Σ_ν + ½ ln det(σ_F² I) = ln w − ln(P_ν/P_I) + 2 ln(σ_F/σ_t) − 3 ln σ_F.
    pub ln_normal: f64,
    /// ln(1 − w).
    pub ln_isotropic: f64,
    /// ln(1 − w) + ln(1 + e^B), B = `ln_normal` − ln(1 − w) + 3 ln σ_F, when σ_t ≤ σ_F: the isotropic
    /// evidence plus this bounds the mixture's from above ([`LinkEvidence::unconstrained_bound`]).
    pub ln_mixture_bound: Option<f64>,
}

impl ForceModel {
    /// The isotropic prior N(0, σ_F² I), `prior_sigma` = σ_F, in the cone of friction coefficient `mu`.
    pub fn new(prior_sigma: f64, mu: f64) -> Self {
        let half_angle = mu.atan();
        Self {
            prior_information: prior_sigma.powi(-2),
            ln_prior_sigma: prior_sigma.ln(),
            cone: (half_angle.cos(), half_angle.sin()),
            normal_push: None,
        }
    }

    /// The mixture with a normal push of probability `probability` (w) and tangential σ_t =
    /// `tangential_sigma`; w = 0 leaves the isotropic prior alone. With `mu` the cone's μ (as in
    /// [`new`](Self::new)).
    pub fn with_normal_push(self, mu: f64, probability: f64, tangential_sigma: f64) -> Self {
        if probability <= 0.0 {
            return self;
        }
        let sigma = self.ln_prior_sigma.exp();
        // P_ν(C)/P_I(C) with 1 − 1/s = (s² − 1)/(s(1 + s)): the μ² of s² − 1 cancels, so a cone of μ = 0
        // (both masses 0) has its limit; a half-space (μ = ∞) has both masses ½.
        let ln_mass_ratio = if mu.is_finite() {
            let spread = (1.0 + (mu * sigma / tangential_sigma).powi(2)).sqrt();
            let isotropic = (1.0 + mu * mu).sqrt();
            2.0 * (sigma / tangential_sigma).ln() - (spread * (1.0 + spread)).ln()
                + (isotropic * (1.0 + isotropic)).ln()
        } else {
            0.0
        };
        let ln_normal = probability.ln() - ln_mass_ratio + 2.0 * (sigma / tangential_sigma).ln()
            - 3.0 * self.ln_prior_sigma;
        let ln_isotropic = (-probability).ln_1p();
        let excess = ln_normal - ln_isotropic + 3.0 * self.ln_prior_sigma;
        Self {
            normal_push: Some(NormalPush {
                tangential_information: tangential_sigma.powi(-2),
                ln_normal,
                ln_isotropic,
                ln_mixture_bound: (tangential_sigma <= sigma)
                    .then(|| ln_isotropic + excess.exp().ln_1p()),
            }),
            ..self
        }
    }
}

/// The torque evidence for contacts on one link, in that link's frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LinkEvidence {
    pub k: usize,
    /// G (see the module docs), in the link frame.
    information: Matrix6<f64>,
    /// h.
    rhs: Vector6<f64>,
    /// t: the weighted squared torques of all n joints.
    total: f64,
    model: ForceModel,
}

/// The unconstrained fit at a point: the posterior mode of F ignoring the cone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Unconstrained {
    pub force: Vector3<f64>,
    pub penalised: f64,
    pub log_likelihood: f64,
}

/// The normal equations at a point, regularised by the prior and factored.
struct System {
    regularised: Matrix3<f64>,
    rhs: Vector3<f64>,
    cholesky: Spd3,
    force: Vector3<f64>,
}

/// The best force at one point and what it says about the point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PointFit {
    /// The force (link frame) that maximises the posterior at the point, inside the cone.
    pub force: Vector3<f64>,
    /// Σ_i (τ_i − [J_kᵀF]_i)²/σ_i² over all n joints at that force.
    pub residual: f64,
    /// The residual plus the prior's (|F|/σ_F)²: what the χ² test of a set member reads, so that a point
    /// explained only by a force far beyond σ_F is no member.
    pub penalised: f64,
    /// ln p(τ | k, p) up to a constant shared by every point of every link.
    pub log_likelihood: f64,
}

impl LinkEvidence {
    /// The evidence for link k (1 ≤ k ≤ n) at the configuration `kin` holds. `tau` and `weights` (1/σ_i²)
    /// have one entry per joint.
    pub fn new(
        kin: &Kinematics,
        tau: &[f64],
        weights: &[f64],
        k: usize,
        model: ForceModel,
    ) -> Self {
        let pose = kin.link_pose(k);
        let (mut information, mut rhs) = (Matrix6::zeros(), Vector6::zeros());
        for i in 1..=k {
            let axis = pose.inverse_transform_vector(&kin.joint_axis(i));
            let origin = pose.inverse_transform_point(&kin.joint_origin(i));
            let linear = origin.coords.cross(&axis);
            let c = Vector6::new(linear.x, linear.y, linear.z, axis.x, axis.y, axis.z);
            let w = weights[i - 1];
            information.ger(w, &c, &c, 1.0);
            rhs.axpy(w * tau[i - 1], &c, 1.0);
        }
        let total = tau.iter().zip(weights).map(|(t, w)| w * t * t).sum();
        Self {
            k,
            information,
            rhs,
            total,
            model,
        }
    }

    /// Adds `other`'s calls (the same link, in its frame): G, h and t are sums over the joints, so their
    /// sums over calls give the residual Σ_s r_s(p, F) of one point and one force fixed in the link frame
    /// over every call summed, and the fit and likelihood of that batch with the prior counted once.
    pub fn add(&mut self, other: &Self) {
        self.information += other.information;
        self.rhs += other.rhs;
        self.total += other.total;
    }

    /// N(p), b(p) and t at a point of the link frame: r(p, F) = t − 2 b(p)ᵀF + Fᵀ N(p) F.
    pub fn quadratic(&self, p: &Point3<f64>) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let (normal, rhs) = self.normal_equations(p);
        (normal, rhs, self.total)
    }

    /// N(p) and b(p) at a point of the link frame.
    ///
    /// With P = [p]× (Pᵀ = −P) and G = [A K; Kᵀ C]: N = A + KP + (KP)ᵀ − PCP and b = h_F − p × h_M. Column j
    /// of P is p × e_j, so KP and PCP take a few cross products per column.
    fn normal_equations(&self, p: &Point3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
        let g = &self.information;
        let (x, y, z) = (p.x, p.y, p.z);
        // Row `row` of G's right-hand 6×3 block times P (P's columns are (0, z, −y), (−z, 0, x), (y, −x, 0)):
        // rows 0–2 are K·P, rows 3–5 C·P. Written out: 203 instructions a call against 271 for nalgebra's
        // products of views (a tenth of the estimator's instructions went to this function), with the order
        // of their sums, so the result is the same to the bit.
        let times_p = |row: usize| {
            let m = |j: usize| g[(row, 3 + j)];
            [
                m(1) * z + m(2) * -y,
                m(0) * -z + m(2) * x,
                m(0) * y + m(1) * -x,
            ]
        };
        let coupled = [times_p(0), times_p(1), times_p(2)];
        let moment = [times_p(3), times_p(4), times_p(5)];
        // Column j of Pᵀ(CP) = −p × (CP)ⱼ.
        let curvature = |i: usize, j: usize| {
            let (mx, my, mz) = (moment[0][j], moment[1][j], moment[2][j]);
            -[y * mz - z * my, z * mx - x * mz, x * my - y * mx][i]
        };
        let entry =
            |i: usize, j: usize| (coupled[i][j] + curvature(i, j) + coupled[j][i]) + g[(i, j)];
        let normal = Matrix3::new(
            entry(0, 0),
            entry(0, 1),
            entry(0, 2),
            entry(1, 0),
            entry(1, 1),
            entry(1, 2),
            entry(2, 0),
            entry(2, 1),
            entry(2, 2),
        );
        let rhs = self.rhs.fixed_rows::<3>(0) - p.coords.cross(&self.rhs.fixed_rows::<3>(3));
        (normal, rhs)
    }

    /// The fit at point `p` of the link frame whose face has the inward unit normal `inward` (link frame).
    /// `None` only for non-finite input.
    pub fn fit(&self, p: &Point3<f64>, inward: &Vector3<f64>) -> Option<PointFit> {
        self.fit_within(p, inward, f64::NEG_INFINITY, |_| true)
    }

    /// [`fit`](Self::fit) for a membership test. `worth(penalised)` of the unconstrained force — a lower
    /// bound of the fit's penalised residual — says whether the point can matter at all (`None` if not,
    /// without the cone's boundary search nor the likelihood's determinant), and is asked again of the
    /// fit. Where the unconstrained force leaves the cone, the force turned into the cone (its
    /// nearest direction there, at its best magnitude) is tried first and kept when its penalised residual
    /// is within `enough`: a feasible force that explains the torques that well decides the test, and the
    /// boundary is not searched for the best one. Otherwise `worth` is asked of a tighter lower bound first
    /// (the unconstrained least plus [`cone_separation`](Self::cone_separation)), so that a point the
    /// search could not save is not searched (6.7 % of the estimator's instructions on the protocol's mix,
    /// its output unchanged).
    pub fn fit_within(
        &self,
        p: &Point3<f64>,
        inward: &Vector3<f64>,
        enough: f64,
        worth: impl Fn(f64) -> bool,
    ) -> Option<PointFit> {
        let System {
            regularised,
            rhs,
            cholesky,
            force: unconstrained,
        } = self.system(p)?;
        let lambda = self.model.prior_information;
        let quadratic_at =
            |f: &Vector3<f64>| (self.total - 2.0 * rhs.dot(f) + f.dot(&(regularised * f))).max(0.0);
        let force = if self.admits(inward, &unconstrained) {
            unconstrained
        } else {
            let least = self.total - rhs.dot(&unconstrained);
            if !worth(least) {
                return None;
            }
            let turned = self.turned_into_cone(&regularised, &rhs, inward, &unconstrained);
            if quadratic_at(&turned) <= enough {
                turned
            } else {
                let floor = least + self.cone_separation(&cholesky, inward, &unconstrained);
                if !worth(floor) {
                    return None;
                }
                self.best_on_cone(&regularised, &rhs, inward)
            }
        };
        let quadratic = quadratic_at(&force);
        if !worth(quadratic) {
            return None;
        }
        let isotropic = self.log_likelihood(&cholesky)(quadratic);
        let fit = PointFit {
            force,
            residual: (quadratic - lambda * force.norm_squared()).max(0.0),
            penalised: quadratic,
            log_likelihood: self.mixed(isotropic, &regularised, &rhs, inward, Some(&force)),
        };
        fit.log_likelihood.is_finite().then_some(fit)
    }

    /// The fit at `p` without the cone, for a face of inward normal `inward` (the normal push's): its
    /// penalised residual and likelihood are a lower and an upper bound of those of [`fit`](Self::fit) there.
    pub fn unconstrained(&self, p: &Point3<f64>, inward: &Vector3<f64>) -> Option<Unconstrained> {
        self.unconstrained_bound(p, inward, f64::INFINITY)
    }

    /// [`unconstrained`](Self::unconstrained), but where its penalised residual exceeds `exact_within` the
    /// likelihood is only an upper bound of the mixture's, without the normal push's own factor: with
    /// σ_t ≤ σ_F, N + Σ_ν⁻¹ ⪰ N + λI, so the normal push's quadratic t − bᵀ(N + Σ_ν⁻¹)⁻¹b and determinant
    /// are at least the isotropic component's, and its evidence is at most e^B times the isotropic one,
    /// B = ln_normal − ln(1 − w) + 3 ln σ_F (module docs): ln p ≤ a + ln(1 + e^B) for the isotropic
    /// component's a. A ranking that only asks such points whether they can beat others loses nothing.
    pub fn unconstrained_bound(
        &self,
        p: &Point3<f64>,
        inward: &Vector3<f64>,
        exact_within: f64,
    ) -> Option<Unconstrained> {
        let bound = self.model.normal_push.map(|push| push.ln_mixture_bound);
        let System {
            regularised,
            rhs,
            cholesky,
            force,
        } = self.system(p)?;
        let penalised = (self.total - rhs.dot(&force)).max(0.0);
        let isotropic = self.log_likelihood(&cholesky)(penalised);
        let log_likelihood = match bound {
            Some(Some(offset)) if penalised > exact_within => isotropic + offset,
            _ => self.mixed(isotropic, &regularised, &rhs, inward, None),
        };
        log_likelihood.is_finite().then_some(Unconstrained {
            force,
            penalised,
            log_likelihood,
        })
    }

    /// N(p) + λI factored, b(p) and the posterior mode (N + λI)⁻¹b of F at `p`.
    fn system(&self, p: &Point3<f64>) -> Option<System> {
        let (normal, rhs) = self.normal_equations(p);
        let regularised = normal + Matrix3::from_diagonal_element(self.model.prior_information);
        let cholesky = Spd3::factor(&regularised, 0.0)?;
        let force = cholesky.solve(&rhs);
        Some(System {
            regularised,
            rhs,
            cholesky,
            force,
        })
    }

    /// The mixture's ln p(τ | k, p) (module docs) from the isotropic component's, `isotropic`, and its
    /// N + λI (`regularised`) and b at the point. The normal push's quadratic is evaluated at its mode
    /// (N + Σ_ν⁻¹)⁻¹b when the cone admits it, else at the `feasible` force (the isotropic fit's, inside the
    /// cone) — the same truncation as the isotropic component's; without `feasible`, at the mode always (an
    /// upper bound).
    fn mixed(
        &self,
        isotropic: f64,
        regularised: &Matrix3<f64>,
        rhs: &Vector3<f64>,
        inward: &Vector3<f64>,
        feasible: Option<&Vector3<f64>>,
    ) -> f64 {
        let Some(push) = self.model.normal_push else {
            return isotropic;
        };
        // N + Σ_ν⁻¹ = (N + λI) + (1/σ_t² − λ)(I − ννᵀ).
        let extra = push.tangential_information - self.model.prior_information;
        let information = regularised + (Matrix3::identity() - inward * inward.transpose()) * extra;
        let Some(cholesky) = Spd3::factor(&information, 0.0) else {
            return isotropic;
        };
        let mode = cholesky.solve(rhs);
        let quadratic = match feasible {
            Some(force) if !self.admits(inward, &mode) => {
                self.total - 2.0 * rhs.dot(force) + force.dot(&(information * force))
            }
            _ => self.total - rhs.dot(&mode),
        };
        let normal = push.ln_normal - 0.5 * quadratic.max(0.0) - 0.5 * cholesky.log_det();
        let isotropic = push.ln_isotropic + isotropic;
        let (high, low) = if normal > isotropic {
            (normal, isotropic)
        } else {
            (isotropic, normal)
        };
        if low == f64::NEG_INFINITY {
            high
        } else {
            high + (low - high).exp().ln_1p()
        }
    }

    /// ln p(τ | k, p) as a function of the penalised residual, given the factor of N + λI.
    fn log_likelihood(&self, cholesky: &Spd3) -> impl Fn(f64) -> f64 + use<> {
        let constant = -0.5 * cholesky.log_det() - 3.0 * self.model.ln_prior_sigma;
        move |quadratic: f64| -0.5 * quadratic.max(0.0) + constant
    }

    /// Fᵀ(N + λI)F − 2bᵀF + t at (p, F), link frame: the residual plus the prior's (|F|/σ_F)².
    pub fn penalised(&self, p: &Point3<f64>, force: &Vector3<f64>) -> f64 {
        self.residual(p, force) + self.model.prior_information * force.norm_squared()
    }

    /// The Gauss–Newton system of the penalised residual at (p, F): [`linearised`](Self::linearised) with
    /// the prior's λ diag(1,1,1,0,0) on the matrix and −λ[F; 0] on the right-hand side.
    pub fn gauss_newton(
        &self,
        p: &Point3<f64>,
        force: &Vector3<f64>,
        tangents: &[Vector3<f64>; 2],
    ) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
        let (mut normal, mut rhs) = self.linearised(p, force, tangents);
        let lambda = self.model.prior_information;
        for j in 0..3 {
            normal[(j, j)] += lambda;
            rhs[j] -= lambda * force[j];
        }
        (normal, rhs)
    }

    /// The residual linearised at (p, F) in the unknowns (δF, δu), δp = T δu for the columns of `tangents`
    /// (link frame): δW = [δF; p × δF + δp × F] is linear in them, so with the 6×5 Jacobian J the residual is
    /// r(p, F) − 2 gᵀδ + δᵀHδ to second order in δ, H = JᵀGJ and g = Jᵀ(h − GW). Returns (H, g).
    pub fn linearised(
        &self,
        p: &Point3<f64>,
        force: &Vector3<f64>,
        tangents: &[Vector3<f64>; 2],
    ) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
        // J = [I 0; P L] with P = [p]× and L = [t₁ × F, t₂ × F], G = [A K; Kᵀ C]: by blocks,
        // H = [N(p), KL + PᵀCL; ·, LᵀCL] and g = [r_F + Pᵀr_M; Lᵀr_M] for r = h − GW, N(p) the normal
        // equations' (`normal_equations`), without the products of J's identity and zero blocks; Pᵀx is
        // −p × x.
        let g = &self.information;
        let (force_force, _) = self.normal_equations(p);
        let lever = [tangents[0].cross(force), tangents[1].cross(force)];
        let mut normal = SMatrix::<f64, 5, 5>::zeros();
        normal.fixed_view_mut::<3, 3>(0, 0).copy_from(&force_force);
        for (j, l) in lever.iter().enumerate() {
            let c_l = g.fixed_view::<3, 3>(3, 3) * l;
            let coupling = g.fixed_view::<3, 3>(0, 3) * l - p.coords.cross(&c_l);
            for i in 0..3 {
                normal[(i, 3 + j)] = coupling[i];
                normal[(3 + j, i)] = coupling[i];
            }
            for (i, m) in lever.iter().enumerate() {
                normal[(3 + i, 3 + j)] = m.dot(&c_l);
            }
        }
        let r = self.rhs - g * wrench_of(p, force);
        let r_moment = Vector3::new(r[3], r[4], r[5]);
        let rhs_force = Vector3::new(r[0], r[1], r[2]) - p.coords.cross(&r_moment);
        let rhs = SVector::<f64, 5>::new(
            rhs_force.x,
            rhs_force.y,
            rhs_force.z,
            lever[0].dot(&r_moment),
            lever[1].dot(&r_moment),
        );
        (normal, rhs)
    }

    /// Σ_i (τ_i − [J_kᵀF]_i)²/σ_i² over all n joints at (p, F), link frame.
    pub fn residual(&self, p: &Point3<f64>, force: &Vector3<f64>) -> f64 {
        let wrench = wrench_of(p, force);
        (self.total - 2.0 * self.rhs.dot(&wrench) + wrench.dot(&(self.information * wrench)))
            .max(0.0)
    }

    /// The force of the friction cone about `inward` nearest to `force` (Euclidean projection): `force`
    /// itself inside, the origin inside the polar cone, else its projection on the nearest boundary ray.
    pub fn nearest_in_cone(&self, inward: &Vector3<f64>, force: &Vector3<f64>) -> Vector3<f64> {
        if self.admits(inward, force) {
            return *force;
        }
        self.boundary_ray(inward, force)
            .map_or(Vector3::zeros(), |ray| ray * ray.dot(force).max(0.0))
    }

    /// The unit direction of the cone's boundary in the plane of `force` and `inward`, on `force`'s side;
    /// `None` for a force along the normal.
    fn boundary_ray(&self, inward: &Vector3<f64>, force: &Vector3<f64>) -> Option<Vector3<f64>> {
        let (cos, sin) = self.model.cone;
        let tangential = force - inward * inward.dot(force);
        let across = tangential.try_normalize(1e-12)?;
        Some(inward * cos + across * sin)
    }

    /// A lower bound of min over the cone of (F − F*)ᵀA(F − F*) for a force F* outside it, A = N + λI
    /// given by its factor: the cone lies in the half-space nᵀF ≤ 0 of its supporting plane along the
    /// boundary ray nearest F* (n = cos α u − sin α ν, u the unit tangential part of F*; n = −ν for F*
    /// along −ν), and over that half-space the least is (nᵀF*)₊² / nᵀA⁻¹n. With the unconstrained
    /// quadratic's least q*, q* plus this bounds the cone-constrained fit's penalised residual from below,
    /// exactly where its optimum lies on that plane; a face it already rejects needs no boundary search.
    fn cone_separation(&self, a: &Spd3, inward: &Vector3<f64>, force: &Vector3<f64>) -> f64 {
        let (cos, sin) = self.model.cone;
        let tangential = force - inward * inward.dot(force);
        let outward = tangential
            .try_normalize(1e-12)
            .map_or(-inward, |across| across * cos - inward * sin);
        let gap = outward.dot(force).max(0.0);
        let spread = outward.dot(&a.solve(&outward));
        if spread > 0.0 {
            gap * gap / spread
        } else {
            0.0
        }
    }

    /// cos of the friction cone's half-angle.
    pub fn cone_cos(&self) -> f64 {
        self.model.cone.0
    }

    /// Whether F lies in the friction cone about `inward`.
    pub fn admits(&self, inward: &Vector3<f64>, force: &Vector3<f64>) -> bool {
        inward.dot(force) >= self.model.cone.0 * force.norm()
    }

    /// The direction of the cone nearest to `force` (on its boundary, in the plane of `force` and the
    /// normal), at the magnitude that minimises Fᵀ A F − 2bᵀF along it: a feasible force, not the best.
    fn turned_into_cone(
        &self,
        a: &Matrix3<f64>,
        b: &Vector3<f64>,
        inward: &Vector3<f64>,
        force: &Vector3<f64>,
    ) -> Vector3<f64> {
        let Some(d) = self.boundary_ray(inward, force) else {
            return Vector3::zeros();
        };
        d * (b.dot(&d) / d.dot(&(a * d))).max(0.0)
    }

    /// argmin over the cone of Fᵀ A F − 2bᵀF when the unconstrained minimum lies outside: on the boundary
    /// F = s·d(φ), d(φ) = cos α ν + sin α (cos φ t₁ + sin φ t₂), the best s ≥ 0 is bᵀd/dᵀAd and leaves
    /// −(bᵀd)₊²/dᵀAd. Its maximiser over φ: the best of [`BOUNDARY_SAMPLES`] azimuths, then Newton steps on
    /// ln g(φ) = 2 ln N(φ) − ln D(φ), N = bᵀd and D = dᵀAd being trigonometric polynomials of degree 1 and
    /// 2 whose derivatives are written out. F = 0 when no boundary direction reduces the quadratic.
    fn best_on_cone(
        &self,
        a: &Matrix3<f64>,
        b: &Vector3<f64>,
        inward: &Vector3<f64>,
    ) -> Vector3<f64> {
        let (cos, sin) = self.model.cone;
        let helper = if inward.x.abs() < 0.6 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let t1 = inward.cross(&helper).normalize();
        let t2 = inward.cross(&t1);
        // In the basis (ν, t₁, t₂): N = n₀ + n₁c + n₂s, D = d₀ + 2(e₁c + e₂s) + m₁₁c² + 2m₁₂cs + m₂₂s²,
        // from A's products with the basis vectors (A is symmetric: three products give its six entries).
        let (a_inward, a_t1, a_t2) = (a * inward, a * t1, a * t2);
        let (n0, n1, n2) = (cos * b.dot(inward), sin * b.dot(&t1), sin * b.dot(&t2));
        let d0 = cos * cos * inward.dot(&a_inward);
        let (e1, e2) = (cos * sin * t1.dot(&a_inward), cos * sin * t2.dot(&a_inward));
        let (m11, m12, m22) = (
            sin * sin * t1.dot(&a_t1),
            sin * sin * t2.dot(&a_t1),
            sin * sin * t2.dot(&a_t2),
        );
        let numerator = |(c, s): (f64, f64)| n0 + n1 * c + n2 * s;
        let denominator = |(c, s): (f64, f64)| {
            d0 + 2.0 * (e1 * c + e2 * s) + m11 * c * c + 2.0 * m12 * c * s + m22 * s * s
        };
        let gain = |along: f64, spread: f64| {
            if along <= 0.0 {
                0.0
            } else {
                along * along / spread
            }
        };
        // The azimuths in antipodal pairs u, −u: the terms odd in u change sign only, so each pair costs
        // the products of one azimuth.
        let (mut at, mut best) = ((1.0, 0.0), f64::NEG_INFINITY);
        for &(c, s) in &UNIT_CIRCLE[..BOUNDARY_SAMPLES / 2] {
            let (odd_along, odd_spread) = (n1 * c + n2 * s, 2.0 * (e1 * c + e2 * s));
            let even_spread = d0 + m11 * c * c + 2.0 * m12 * c * s + m22 * s * s;
            for (sign, u) in [(1.0, (c, s)), (-1.0, (-c, -s))] {
                let g = gain(n0 + sign * odd_along, even_spread + sign * odd_spread);
                if g > best {
                    (at, best) = (u, g);
                }
            }
        }
        if best <= 0.0 {
            return Vector3::zeros();
        }
        for _ in 0..BOUNDARY_STEPS {
            let (c, s) = at;
            let (n, d) = (numerator(at), denominator(at));
            let (dn, ddn) = (-n1 * s + n2 * c, n0 - n);
            let cc_ss = c * c - s * s;
            let dd = 2.0 * (-e1 * s + e2 * c) + 2.0 * (m22 - m11) * c * s + 2.0 * m12 * cc_ss;
            let ddd = -2.0 * (e1 * c + e2 * s) + 2.0 * (m22 - m11) * cc_ss - 8.0 * m12 * c * s;
            let slope = 2.0 * dn / n - dd / d;
            let curvature = 2.0 * (ddn * n - dn * dn) / (n * n) - (ddd * d - dd * dd) / (d * d);
            let limit = std::f64::consts::FRAC_PI_8;
            let step = if curvature < 0.0 {
                (-slope / curvature).clamp(-limit, limit)
            } else {
                limit.copysign(slope)
            };
            let next = rotate(at, step);
            let g = gain(numerator(next), denominator(next));
            // A step that does not gain (or a NaN gain) ends the search.
            if g.partial_cmp(&best) != Some(std::cmp::Ordering::Greater) {
                break;
            }
            (at, best) = (next, g);
            if step.abs() < 1e-10 {
                break;
            }
        }
        // The series rotations leave the direction off unit length by rounding only; renormalise once.
        let length = at.0.hypot(at.1);
        let d = inward * cos + (t1 * (at.0 / length) + t2 * (at.1 / length)) * sin;
        d * (b.dot(&d) / d.dot(&(a * d))).max(0.0)
    }
}

/// The wrench [F; p × F] of a force F at p about the frame's origin.
fn wrench_of(p: &Point3<f64>, force: &Vector3<f64>) -> Vector6<f64> {
    let moment = p.coords.cross(force);
    Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
}

/// The unit vector (cos φ, sin φ) turned by an angle |x| ≤ π/8, by the Taylor series of cos x and sin x to
/// x⁶ and x⁷ (error below 3e-9 there): no trigonometric call in the boundary search.
fn rotate((c, s): (f64, f64), x: f64) -> (f64, f64) {
    let x2 = x * x;
    let cos = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0));
    let sin = x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0)));
    (c * cos - s * sin, s * cos + c * sin)
}

/// (cos, sin) of the sampled azimuths 2πj/16.
const UNIT_CIRCLE: [(f64, f64); 16] = {
    // cos(π/8), sin(π/8), cos(π/4).
    const C1: f64 = 0.923_879_532_511_286_7;
    const S1: f64 = 0.382_683_432_365_089_8;
    const H: f64 = std::f64::consts::FRAC_1_SQRT_2;
    [
        (1.0, 0.0),
        (C1, S1),
        (H, H),
        (S1, C1),
        (0.0, 1.0),
        (-S1, C1),
        (-H, H),
        (-C1, S1),
        (-1.0, 0.0),
        (-C1, -S1),
        (-H, -H),
        (-S1, -C1),
        (0.0, -1.0),
        (S1, -C1),
        (H, -H),
        (C1, -S1),
    ]
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Contact, ForceDirection, Simulator};
    use crate::{IIWA_TORQUE_SIGMA, RobotModel};
    use nalgebra::DMatrix;

    fn weights() -> [f64; 7] {
        IIWA_TORQUE_SIGMA.map(|s| 1.0 / (s * s))
    }

    /// A 100 N push along the normal on link k at a random configuration, which `kin` is set to, and its
    /// torques with Table 4.8 noise.
    fn noisy_normal_push(
        sim: &mut Simulator,
        model: &RobotModel,
        kin: &mut Kinematics,
        link: usize,
    ) -> (Contact, Vec<f64>) {
        let q = sim.random_configuration(0.0);
        let c = sim
            .contact(&q, link, 100.0, ForceDirection::Normal)
            .unwrap();
        let mut tau = sim.torques(&q, &c);
        sim.add_noise(&mut tau, &IIWA_TORQUE_SIGMA);
        kin.update(model, &q);
        (c, tau)
    }

    /// ln p(τ | k, p) computed directly as the Gaussian density of τ ~ N(0, Σ_τ + A Σ_F Aᵀ), A = J_k(p)ᵀ,
    /// for the force prior N(0, Σ_F) (`prior`, world frame), up to the constant −(n/2) ln 2π − ½ ln det Σ_τ
    /// shared by all points.
    fn direct_log_likelihood(
        kin: &Kinematics,
        k: usize,
        p: &Point3<f64>,
        tau: &[f64],
        prior: &Matrix3<f64>,
    ) -> f64 {
        let n = tau.len();
        let sigma = IIWA_TORQUE_SIGMA;
        let mut a = DMatrix::zeros(n, 3);
        for i in 1..=k {
            let c = kin.point_jacobian_column(i, p);
            for j in 0..3 {
                a[(i - 1, j)] = c[j];
            }
        }
        let prior = DMatrix::from_fn(3, 3, |i, j| prior[(i, j)]);
        let mut cov = &a * prior * a.transpose();
        for i in 0..n {
            cov[(i, i)] += sigma[i] * sigma[i];
        }
        let t = nalgebra::DVector::from_column_slice(tau);
        let inv = cov.clone().try_inverse().unwrap();
        let log_det_sigma: f64 = sigma.iter().map(|s| 2.0 * s.ln()).sum();
        -0.5 * (t.dot(&(&inv * &t))) - 0.5 * (cov.determinant().ln() - log_det_sigma)
    }

    /// The Gauss–Newton system by blocks equals the dense JᵀGJ and Jᵀ(h − GW) of the 6×5 Jacobian
    /// J = [I 0; [p]× (t₁ × F, t₂ × F)], built column by column.
    #[test]
    fn the_linearised_system_is_the_dense_product() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut kin = Kinematics::new(&model);
        kin.update(&model, &[0.3, -0.7, 0.4, 1.1, -0.5, 0.9, 0.2]);
        let tau = [3.0, -7.5, 1.2, 4.4, -0.6, 0.9, 0.3];
        for k in 3..=7 {
            let evidence =
                LinkEvidence::new(&kin, &tau, &weights(), k, ForceModel::new(100.0, 0.6));
            let p = Point3::new(0.03, -0.05, 0.11 * k as f64);
            let force = Vector3::new(12.0, -30.0, 44.0);
            let tangents = [Vector3::new(0.6, 0.8, 0.0), Vector3::new(0.0, 0.0, 1.0)];
            let mut jacobian = SMatrix::<f64, 6, 5>::zeros();
            for i in 0..3 {
                let unit = Vector3::ith(i, 1.0);
                let column = [unit, p.coords.cross(&unit)];
                jacobian.fixed_view_mut::<3, 1>(0, i).copy_from(&column[0]);
                jacobian.fixed_view_mut::<3, 1>(3, i).copy_from(&column[1]);
            }
            for (j, t) in tangents.iter().enumerate() {
                jacobian
                    .fixed_view_mut::<3, 1>(3, 3 + j)
                    .copy_from(&t.cross(&force));
            }
            let g = evidence.information;
            let dense_normal = jacobian.transpose() * g * jacobian;
            let dense_rhs = jacobian.transpose() * (evidence.rhs - g * wrench_of(&p, &force));
            let (normal, rhs) = evidence.linearised(&p, &force, &tangents);
            assert!(
                (normal - dense_normal).norm() <= 1e-10 * dense_normal.norm(),
                "link {k}"
            );
            assert!(
                (rhs - dense_rhs).norm() <= 1e-10 * dense_rhs.norm(),
                "link {k}"
            );
        }
    }

    #[test]
    fn the_likelihood_is_the_gaussian_marginal_and_the_force_the_posterior_mode() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 5);
        let mut kin = Kinematics::new(&model);
        // A cone that admits every force (half-angle π): no truncation, so the closed form must equal the
        // direct marginal exactly.
        let forces = ForceModel {
            cone: (-1.0, 0.0),
            ..ForceModel::new(150.0, 0.5)
        };
        for case in 0..40 {
            let link = 3 + case % 5;
            let (c, tau) = noisy_normal_push(&mut sim, &model, &mut kin, link);
            for k in link.max(3)..=7 {
                let evidence = LinkEvidence::new(&kin, &tau, &weights(), k, forces);
                // Any point: the truth, and one 5 cm away in the link frame.
                let pose = kin.link_pose(k);
                let local = pose.inverse_transform_point(&c.point) + Vector3::new(0.05, 0.0, 0.0);
                let fit = evidence.fit(&local, &Vector3::z()).unwrap();
                let world = pose * local;
                let isotropic = Matrix3::from_diagonal_element(150.0 * 150.0);
                let direct = direct_log_likelihood(&kin, k, &world, &tau, &isotropic);
                assert!(
                    (fit.log_likelihood - direct).abs() < 1e-6 * direct.abs().max(1.0),
                    "case {case} k {k}: {} vs {direct}",
                    fit.log_likelihood
                );
                // The force is the ridge solution (N + λI)⁻¹b, checked through the torques.
                let force = pose * fit.force;
                let mut predicted = [0.0; 7];
                kin.joint_torques(k, &world, &force, &mut predicted);
                let residual: f64 = (0..7)
                    .map(|i| weights()[i] * (tau[i] - predicted[i]).powi(2))
                    .sum();
                assert!((residual - fit.residual).abs() < 1e-6 * residual.max(1.0));
            }
        }
    }

    /// With a cone that admits every force both components' masses over it are 1, and the mixture's
    /// likelihood must be the log of w N(τ; 0, Σ_τ + A Σ_ν Aᵀ) + (1 − w) N(τ; 0, Σ_τ + σ_F² A Aᵀ) exactly.
    #[test]
    fn the_normal_push_likelihood_is_the_mixture_of_the_two_marginals() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 6);
        let mut kin = Kinematics::new(&model);
        let (sigma, tangential, w) = (100.0f64, 10.0f64, 0.3f64);
        let forces = ForceModel {
            cone: (-1.0, 0.0),
            normal_push: Some(NormalPush {
                tangential_information: tangential.powi(-2),
                ln_normal: w.ln() + 2.0 * (sigma / tangential).ln() - 3.0 * sigma.ln(),
                ln_isotropic: (1.0 - w).ln(),
                ln_mixture_bound: None,
            }),
            ..ForceModel::new(sigma, 0.5)
        };
        let mut normal_wins = 0;
        for case in 0..40 {
            let link = 3 + case % 5;
            let (c, tau) = noisy_normal_push(&mut sim, &model, &mut kin, link);
            let evidence = LinkEvidence::new(&kin, &tau, &weights(), link, forces);
            let pose = kin.link_pose(link);
            let local = pose.inverse_transform_point(&c.point);
            let inward = pose.inverse_transform_vector(&c.inward_normal);
            let fit = evidence.fit(&local, &inward).unwrap();
            let nu = c.inward_normal;
            let along = nu * nu.transpose();
            let push = along * sigma.powi(2) + (Matrix3::identity() - along) * tangential.powi(2);
            let isotropic = Matrix3::from_diagonal_element(sigma.powi(2));
            let direct_push = direct_log_likelihood(&kin, link, &c.point, &tau, &push);
            let direct_isotropic = direct_log_likelihood(&kin, link, &c.point, &tau, &isotropic);
            let (a, b) = (w.ln() + direct_push, (1.0 - w).ln() + direct_isotropic);
            let direct = a.max(b) + (-(a - b).abs()).exp().ln_1p();
            assert!(
                (fit.log_likelihood - direct).abs() < 1e-6 * direct.abs().max(1.0),
                "case {case}: {} vs {direct}",
                fit.log_likelihood
            );
            normal_wins += usize::from(a > b);
        }
        // A push along the normal is what the normal component predicts best.
        assert!(normal_wins > 30, "{normal_wins}");
    }

    /// The seeds' likelihood bound: exactly the mixture's within `exact_within`, above it beyond — over
    /// pushes along the normal (where the normal push's component dominates, the bound is tightest) and
    /// at points far from them (where the isotropic component does), on every link 3–7; and the prior's
    /// σ_t > σ_F, where the bound does not hold, falls back to the exact mixture.
    #[test]
    fn the_seeds_likelihood_bound_holds_and_is_exact_within_its_threshold() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 8);
        let mut kin = Kinematics::new(&model);
        let mixture = ForceModel::new(100.0, 0.6).with_normal_push(0.6, 0.5, 10.0);
        let wide = ForceModel::new(100.0, 0.6).with_normal_push(0.6, 0.5, 300.0);
        let (mut looser, mut cases) = (0.0f64, 0);
        for case in 0..40 {
            let link = 3 + case % 5;
            let (c, tau) = noisy_normal_push(&mut sim, &model, &mut kin, link);
            let surface = model.surface(link).unwrap();
            for face in [c.face, (c.face * 7 + 13) % surface.face_count()] {
                let (p, inward) = (surface.centroid(face), -surface.normal(face));
                for forces in [mixture, wide] {
                    let evidence = LinkEvidence::new(&kin, &tau, &weights(), link, forces);
                    let exact = evidence.unconstrained(&p, &inward).unwrap();
                    let within = evidence
                        .unconstrained_bound(&p, &inward, f64::INFINITY)
                        .unwrap();
                    assert_eq!(within, exact, "case {case} face {face}");
                    let bound = evidence.unconstrained_bound(&p, &inward, -1.0).unwrap();
                    assert_eq!(
                        (bound.force, bound.penalised),
                        (exact.force, exact.penalised)
                    );
                    if forces.normal_push.unwrap().ln_mixture_bound.is_none() {
                        assert_eq!(bound, exact, "σ_t > σ_F: case {case} face {face}");
                        continue;
                    }
                    assert!(
                        bound.log_likelihood >= exact.log_likelihood - 1e-9,
                        "case {case} face {face}: {} < {}",
                        bound.log_likelihood,
                        exact.log_likelihood
                    );
                    looser = looser.max(bound.log_likelihood - exact.log_likelihood);
                    cases += 1;
                }
            }
        }
        // Never looser than ln(1 + e^B) over the isotropic component alone, which is what B says.
        let push = mixture.normal_push.unwrap();
        assert!(cases == 80 && looser <= push.ln_mixture_bound.unwrap() - push.ln_isotropic + 1e-9);
    }

    /// The masses of the two components over the cone, ln(P_ν(C)/P_I(C)) in the normal push's weight, are
    /// those of ∫₀^∞ N(F_n; 0, σ_F²) P(|F_t| ≤ μ F_n) dF_n by quadrature; μ = 0 and μ = ∞ have their limits.
    #[test]
    fn the_normal_push_is_normalised_over_the_cone() {
        let (sigma, tangential, w) = (100.0f64, 10.0f64, 0.5f64);
        let mass = |mu: f64, st: f64| {
            let steps = 200_000;
            let dx = 10.0 * sigma / steps as f64;
            (0..steps)
                .map(|i| {
                    let x = (i as f64 + 0.5) * dx;
                    let density =
                        (-0.5 * (x / sigma).powi(2)).exp() / (sigma * std::f64::consts::TAU.sqrt());
                    density * (1.0 - (-0.5 * (mu * x / st).powi(2)).exp()) * dx
                })
                .sum::<f64>()
        };
        let offset = w.ln() + 2.0 * (sigma / tangential).ln() - 3.0 * sigma.ln();
        let ln_ratio = |mu: f64| {
            let push = ForceModel::new(sigma, mu).with_normal_push(mu, w, tangential);
            offset - push.normal_push.unwrap().ln_normal
        };
        for mu in [0.1, 0.5, 0.6, 2.0] {
            let expected = (mass(mu, tangential) / mass(mu, sigma)).ln();
            assert!(
                (ln_ratio(mu) - expected).abs() < 1e-6,
                "μ {mu}: {} vs {expected}",
                ln_ratio(mu)
            );
            // P_I(C) is the isotropic cap's (1 − cos α)/2.
            let cap = 0.5 * (1.0 - mu.atan().cos());
            assert!((mass(mu, sigma) - cap).abs() < 1e-6, "μ {mu}");
        }
        // μ → 0: both masses vanish as μ², P_ν/P_I → (σ_F/σ_t)².
        assert!((ln_ratio(0.0) - 2.0 * (sigma / tangential).ln()).abs() < 1e-12);
        assert_eq!(ln_ratio(f64::INFINITY), 0.0);
        assert!(
            ForceModel::new(sigma, 0.5)
                .with_normal_push(0.5, 0.0, tangential)
                .normal_push
                .is_none()
        );
    }

    #[test]
    fn a_force_outside_the_cone_is_the_best_on_its_boundary() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 8);
        let mut kin = Kinematics::new(&model);
        let forces = ForceModel::new(150.0, 0.5);
        let mut boundary = 0;
        for case in 0..60 {
            let link = 5 + case % 3;
            let q = sim.random_configuration(0.0);
            let c = sim
                .contact(&q, link, 100.0, ForceDirection::Normal)
                .unwrap();
            let tau = sim.torques(&q, &c);
            kin.update(&model, &q);
            let evidence = LinkEvidence::new(&kin, &tau, &weights(), link, forces);
            let pose = kin.link_pose(link);
            let local = pose.inverse_transform_point(&c.point);
            // A normal tilted 60° from the true force: the true force is outside this cone.
            let inward = pose.inverse_transform_vector(&c.inward_normal);
            let side = inward.cross(&Vector3::x()).normalize();
            let tilted = (inward * 0.5 + side * 0.75f64.sqrt()).normalize();
            let fit = evidence.fit(&local, &tilted).unwrap();
            let cos = forces.cone.0;
            assert!(
                tilted.dot(&fit.force) >= (cos - 1e-9) * fit.force.norm(),
                "case {case}"
            );
            // No force of the cone does better: compare with a dense grid over the cone.
            let value = |f: &Vector3<f64>| {
                let world = pose * f;
                let mut predicted = [0.0; 7];
                kin.joint_torques(link, &c.point, &world, &mut predicted);
                (0..7)
                    .map(|i| weights()[i] * (tau[i] - predicted[i]).powi(2))
                    .sum::<f64>()
                    + forces.prior_information * f.norm_squared()
            };
            let best = value(&fit.force);
            let t1 = side;
            let t2 = tilted.cross(&t1);
            let sin = forces.cone.1;
            for a in 0..90 {
                let phi = a as f64 / 90.0 * std::f64::consts::TAU;
                let d = tilted * cos + (t1 * phi.cos() + t2 * phi.sin()) * sin;
                for s in 1..60 {
                    let f = d * (s as f64 * 5.0);
                    assert!(value(&f) >= best - 1e-6 * best.max(1.0), "case {case}");
                }
            }
            boundary += usize::from(fit.force.norm() > 0.0);
        }
        assert!(boundary > 30, "{boundary}");
    }

    /// The floor that spares the thick set the boundary search is a lower bound of the cone-constrained
    /// fit, and no empty one: the unconstrained least plus the half-space separation never exceeds the
    /// fit's penalised residual, and it closes most of the gap between them.
    #[test]
    fn the_cone_separation_bounds_the_cone_fit_from_below() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let mut sim = Simulator::new(&model, 11);
        let mut kin = Kinematics::new(&model);
        let forces = ForceModel::new(150.0, 0.5);
        let (mut outside, mut closed) = (0, 0);
        for case in 0..200 {
            let link = 3 + case % 5;
            let q = sim.random_configuration(0.0);
            let c = sim
                .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.5 })
                .unwrap();
            let mut tau = sim.torques(&q, &c);
            sim.add_noise(&mut tau, &IIWA_TORQUE_SIGMA);
            kin.update(&model, &q);
            let evidence = LinkEvidence::new(&kin, &tau, &weights(), link, forces);
            let pose = kin.link_pose(link);
            // Points up to 5 cm off the truth, normals in every direction.
            let shift = Vector3::new(
                (case % 7) as f64 - 3.0,
                (case % 11) as f64 - 5.0,
                (case % 3) as f64 - 1.0,
            ) * 0.01;
            let local = pose.inverse_transform_point(&c.point) + shift;
            let inward =
                Vector3::new((case as f64).sin(), (case as f64 * 1.7).cos(), 0.3).normalize();
            let system = evidence.system(&local).unwrap();
            if evidence.admits(&inward, &system.force) {
                continue;
            }
            outside += 1;
            let least = evidence.unconstrained(&local, &inward).unwrap().penalised;
            let floor = least + evidence.cone_separation(&system.cholesky, &inward, &system.force);
            let fit = evidence.fit(&local, &inward).unwrap();
            assert!(
                floor <= fit.penalised * (1.0 + 1e-9) + 1e-9,
                "case {case}: floor {floor} above the fit's {}",
                fit.penalised
            );
            closed += usize::from(floor - least >= 0.5 * (fit.penalised - least));
        }
        assert!(outside > 100, "{outside}");
        assert!(2 * closed > outside, "{closed} of {outside}");
    }
}
