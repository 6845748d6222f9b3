//! The χ²-thick solution set: every face of the k-range's links holding a point whose best force explains
//! the torques within the noise, grown over the face graph from the modes and from the spread seed faces.
//!
//! A face belongs to the set when, at its centroid, the residual of its best force (inside the friction
//! cone, see `evidence`) plus the force prior's (|F|/σ_F)² passes the χ² test at 99.9 % with n − 3 degrees
//! of freedom — the distribution of that residual at the true point, where only F is fitted. A face whose
//! centroid fails narrowly may still hold such a point: near a mode narrower than the faces, the mode's
//! quadratic model decides at the face's point nearest the mode (a centroid several millimetres from a
//! contact the torques fix to one millimetre would fail although the face holds the truth); where a mode is
//! narrower than the face in one direction only (a curve of solutions), the face's own best point decides.
//! Each member carries the likelihood of its centroid times its area: the Riemann sum of the posterior over
//! the surface (uniform prior by area).
//!
//! **Patches.** The walk's unit is a patch of the surface (`model::surface_patches`), tested at its
//! representative face with the patch's area: one face on a surface of at most 2048 faces, several on a finer
//! mesh, so that the set's work and what its budget covers follow the area of the set, not the mesh's
//! resolution. Below, "face" is the patch's representative where the two differ.
//!
//! Growth is a best-first walk over the faces that share an edge, entered only through members, so the work
//! follows the size of the set, not of the mesh. Every start is tested first; then the member of least
//! penalised residual is expanded next, whichever start it grew from. It stops after [`FACE_BUDGET`] face
//! tests, and the estimate then says it was truncated. A truncated set is then the most likely part of the
//! set around all its starts. A walk that drained the first start's piece before the next one's (breadth
//! first, start after start) could spend the whole budget of a broad set there and never reach the other
//! starts' pieces, the touched link's among them (issue 14: the truth within 5 mm of the set in 95.7 % and
//! 97.0 % of the link-3 and link-4 cases of `contactid eval`, 98.9 % and 99.0 % best first).
//!
//! **Bridges.** The friction cone cuts the torques' own set — the points whose unconstrained best force
//! passes the test — into pieces, and a piece that holds no start is reached by no walk through members
//! alone: on links 5–7 most of the truths the set missed lay in such a piece, a blob a few millimetres from
//! a member across faces whose force leaves the cone. A face that fails only by its cone (the unconstrained
//! force at its centroid passes) is therefore a bridge: it is no member, but the walk goes on through it,
//! after every member in the queue (its key is the bound plus its unconstrained residual) and for at most
//! [`BRIDGE_BUDGET`] tests, so that a broad set's bridges cannot starve its members. A member found beyond
//! a bridge is recorded after the member the bridge was reached from, which stays its parent. The set is
//! truncated only when the budget ran out with members left to expand (issue 14: the truth within 5 mm of
//! the set in 97.0 / 97.0 / 94.5 % of `contactid eval`'s link-5 / 6 / 7 cases without bridges, 99.0 / 99.0
//! / 98.5 % with them).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use nalgebra::Point3;

use super::Stage;
use super::surface_fit::Mode;
use crate::estimate::{Estimate, FaceMember};
use crate::model::{MAX_JOINTS, RobotModel};

/// Face tests one call may spend on the thick set.
pub(crate) const FACE_BUDGET: usize = 1500;
/// Of those, the tests that expanding bridges may spend.
const BRIDGE_BUDGET: usize = 300;
/// A face whose centroid fails the bound by less than this factor is tested at its best point; one that fails
/// by more is rejected (without the cone's boundary search where the unconstrained force fails already).
const NEAR_SET: f64 = 4.0;
/// Gauss–Newton steps of a face's best point.
const FACE_STEPS: usize = 3;
/// Modes farther than this from a face are not asked for their quadratic model \[m\].
const MODEL_REACH: f64 = 0.03;

/// Visit marks and the walk's frontier, allocated once per estimator.
pub(crate) struct ThickSetWorkspace {
    /// Per link (index k), the generation in which each patch was last visited.
    visited: Vec<Vec<u32>>,
    generation: u32,
    /// Members and bridges still to expand, the least penalised on top: (the penalised residual's bits,
    /// which order as the residual does since it is never negative, and the member's index, or
    /// [`BRIDGE`] plus the bridge's).
    queue: BinaryHeap<Reverse<(u64, u16)>>,
    /// Patches the walk crosses without taking them in (see [`grow`]): (link, patch, the member they were
    /// reached through).
    bridges: Vec<(usize, usize, u16)>,
    /// ln(likelihood × area) of each member of the estimate's face list.
    pub log_mass: Vec<f64>,
    /// The member through which each member was reached ([`NO_PARENT`] for a start): a member is recorded
    /// when its parent is expanded, so its parent always comes before it.
    pub parent: Vec<u16>,
}

/// The parent of a member the walk started from.
pub(crate) const NO_PARENT: u16 = u16::MAX;
/// Queue entries from here on are bridges (bridge j is `BRIDGE + j`); below, members.
const BRIDGE: u16 = crate::estimate::MAX_FACES as u16;

impl ThickSetWorkspace {
    pub fn new(model: &RobotModel) -> Self {
        let visited = (0..=MAX_JOINTS)
            .map(|k| {
                let patches = model.surface(k).map_or(0, |s| s.patch_count());
                vec![0; patches]
            })
            .collect();
        Self {
            visited,
            generation: 0,
            queue: BinaryHeap::with_capacity(crate::estimate::MAX_FACES + FACE_BUDGET),
            bridges: Vec::with_capacity(FACE_BUDGET),
            log_mass: vec![0.0; crate::estimate::MAX_FACES],
            parent: vec![NO_PARENT; crate::estimate::MAX_FACES],
        }
    }

    /// Forgets every visit mark (one increment per call; the marks are rewritten when it wraps).
    fn next_generation(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.visited.iter_mut().for_each(|v| v.fill(0));
            self.generation = 1;
        }
    }
}

/// What growing the set needs.
pub(crate) struct SetContext<'a> {
    pub stage: &'a Stage<'a>,
    pub modes: &'a [Mode],
    /// The χ² bound a member's residual must pass.
    pub bound: f64,
    /// Per link (index k), the least width of its modes across their narrowest direction (∞ without one).
    narrowest: [f64; MAX_JOINTS + 1],
}

impl<'a> SetContext<'a> {
    pub fn new(stage: &'a Stage<'a>, modes: &'a [Mode], bound: f64) -> Self {
        let mut narrowest = [f64::INFINITY; MAX_JOINTS + 1];
        for m in modes {
            if let Some(n) = narrowest.get_mut(m.link) {
                *n = n.min(m.narrowest);
            }
        }
        Self {
            stage,
            modes,
            bound,
            narrowest,
        }
    }
}

/// A face to start the walk from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Start {
    pub link: usize,
    pub face: usize,
    /// A mode's own face belongs to the set whatever its centroid says.
    pub forced: bool,
}

/// Grows the thick set from `starts` into the estimate's face list (replacing what it held). Returns
/// whether the face budget ran out with members left to expand.
pub(crate) fn grow(
    ctx: &SetContext,
    starts: impl Iterator<Item = Start>,
    work: &mut ThickSetWorkspace,
    estimate: &mut Estimate,
) -> bool {
    work.next_generation();
    estimate.n_faces = 0;
    work.queue.clear();
    work.bridges.clear();
    let mut tests = 0;
    for start in starts {
        if tests >= FACE_BUDGET {
            return true;
        }
        enter(ctx, work, estimate, (start, NO_PARENT), &mut tests);
    }
    let mut bridge_tests = 0;
    while let Some(Reverse((_, entry))) = work.queue.pop() {
        // A bridge's neighbours are reached through the member the bridge was.
        let (link, patch, member) = match entry.checked_sub(BRIDGE) {
            Some(_) if bridge_tests >= BRIDGE_BUDGET => continue,
            Some(j) => work.bridges[j as usize],
            None => match estimate.faces[entry as usize] {
                FaceMember {
                    link,
                    patch: Some(patch),
                    ..
                } => (link, patch, entry),
                _ => continue,
            },
        };
        let Some(surface) = ctx.stage.model.surface(link) else {
            continue;
        };
        for &next in surface.patch_neighbours(patch) {
            if tests >= FACE_BUDGET {
                // Cut short where members are left to expand; bridges left are the search beyond the set.
                return entry < BRIDGE || work.queue.iter().any(|&Reverse((_, e))| e < BRIDGE);
            }
            let Some(&representative) = surface.patch_faces(next as usize).first() else {
                continue;
            };
            let next = Start {
                link,
                face: representative as usize,
                forced: false,
            };
            let before = tests;
            enter(ctx, work, estimate, (next, member), &mut tests);
            if entry >= BRIDGE {
                bridge_tests += tests - before;
            }
        }
    }
    false
}

/// Tests the unvisited patch of a face at its representative face; a member is recorded and joins the
/// frontier, a patch only the friction cone keeps out joins it as a bridge.
fn enter(
    ctx: &SetContext,
    work: &mut ThickSetWorkspace,
    estimate: &mut Estimate,
    (start, parent): (Start, u16),
    tests: &mut usize,
) {
    let Start { link, face, forced } = start;
    let (Some(Some(evidence)), Some(surface)) =
        (ctx.stage.evidence.get(link), ctx.stage.model.surface(link))
    else {
        return;
    };
    if face >= surface.face_count() {
        return;
    }
    let patch = surface.patch_of(face);
    let Some(mark) = work.visited[link].get_mut(patch) else {
        return;
    };
    if *mark == work.generation {
        return;
    }
    *mark = work.generation;
    *tests += 1;
    let Some(&face) = surface.patch_faces(patch).first() else {
        return;
    };
    let face = face as usize;
    let area = surface.patch_area(patch);
    let centroid = surface.centroid(face);
    let pose = ctx.stage.kin.link_pose(link);
    let inward = -surface.normal(face);
    // The centroid first; past the near bound (most faces of a link) nothing more is tried, and the cone's
    // boundary search is skipped for them.
    // The least penalised residual `near` is asked about: the unconstrained force's wherever the cone
    // turned the force (a lower bound of the fit's), else the fit's own.
    let least = std::cell::Cell::new(f64::INFINITY);
    let near_bound = near_bound(ctx, link, surface.patch_radius(patch));
    let near = |penalised: f64| {
        least.set(least.get().min(penalised));
        penalised <= near_bound
    };
    let at_centroid = evidence.fit_within(&centroid, &inward, ctx.bound, near);
    let fit = match at_centroid {
        Some(fit) if forced || fit.penalised <= ctx.bound => Some((centroid, fit)),
        // A face whose centroid lies off a set narrower than the face: near a mode, that mode's quadratic
        // model decides (cheap, and exact to first order there); elsewhere the face's best point.
        Some(fit) => match modelled_pass(ctx, link, face, &(pose * centroid)) {
            Some(true) => Some((centroid, fit)),
            Some(false) => None,
            // The best point can only differ from the centroid's where the set is narrower than the
            // face in some direction: across a curve of solutions, not inside a broad region.
            None if ctx.narrowest[link] >= area.sqrt() => None,
            None => ctx
                .stage
                .fit_context(link)
                .and_then(|c| c.best_on_face(face, FACE_STEPS))
                .filter(|(_, fit)| fit.penalised <= ctx.bound),
        },
        None if forced => evidence.fit(&centroid, &inward).map(|fit| (centroid, fit)),
        None => None,
    };
    let Some((admitted, fit)) = fit else {
        // Only the friction cone keeps the face out: the torques' own set goes on through it, and a piece
        // of the set it cut off may lie beyond. The face is crossed after every member in the queue.
        if least.get() <= ctx.bound
            && work.bridges.len() < work.bridges.capacity()
            && work.queue.len() < work.queue.capacity()
        {
            let key = (ctx.bound + least.get()).to_bits();
            work.queue
                .push(Reverse((key, BRIDGE + work.bridges.len() as u16)));
            work.bridges.push((link, patch, parent));
        }
        return;
    };
    if estimate.n_faces < work.log_mass.len() {
        work.log_mass[estimate.n_faces] = fit.log_likelihood + area.ln();
        work.parent[estimate.n_faces] = parent;
    }
    let before = estimate.n_faces;
    estimate.push_face(FaceMember {
        link,
        face,
        patch: Some(patch),
        point: pose * admitted,
        force: pose.rotation * fit.force,
        residual: fit.residual,
        probability: 0.0,
    });
    if estimate.n_faces > before && work.queue.len() < work.queue.capacity() {
        work.queue
            .push(Reverse((fit.penalised.to_bits(), before as u16)));
    }
}

/// The penalised residual at a patch's centroid beyond which no point of the patch is sought: [`NEAR_SET`]
/// times the bound, or where the link has a mode narrower than the patch, the residual a centroid `reach`
/// from the set's edge has under that mode's width σ: r grows as (d/σ)² across the mode, so a point within
/// `reach` of the centroid can pass the bound while the centroid's r is up to (√bound + reach/σ)².
fn near_bound(ctx: &SetContext, link: usize, reach: f64) -> f64 {
    (NEAR_SET * ctx.bound).max((ctx.bound.sqrt() + reach / ctx.narrowest[link]).powi(2))
}

/// Whether a mode's quadratic model passes the χ² test at the face's point nearest to that mode, for the
/// modes of the link with a model within [`MODEL_REACH`]; `None` when there is no such mode.
fn modelled_pass(
    ctx: &SetContext,
    link: usize,
    face: usize,
    centroid: &Point3<f64>,
) -> Option<bool> {
    let surface = ctx.stage.model.surface(link)?;
    let pose = ctx.stage.kin.link_pose(link);
    let mut near = ctx
        .modes
        .iter()
        .filter(|m| {
            m.link == link && m.curvature.is_some() && (m.point - centroid).norm() <= MODEL_REACH
        })
        .peekable();
    near.peek()?;
    Some(near.any(|m| {
        let nearest =
            pose * surface.closest_point_on_face(face, &pose.inverse_transform_point(&m.point));
        m.modelled_residual(&nearest)
            .is_some_and(|r| r <= ctx.bound)
    }))
}
