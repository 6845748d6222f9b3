//! Posterior probabilities of the reported hypotheses, and the selection: the most probable one.
//!
//! The prior over contact locations is uniform over the touchable area of the k-range's links, the force
//! prior and the cone are in the likelihood (`evidence`). The posterior mass of a region R of link k is then
//! ∫_R p(τ | k, p) dA, up to a normaliser shared by all regions. The thick set (`thick_set`) gives that
//! integral as a Riemann sum over its faces; where a mode is narrower than its face, the sum at the
//! centroids misses its peak, and Laplace's approximation p(τ | k, p̂)·2π√(λ₁λ₂) (`surface_fit`) stands in.
//!
//! **Hypotheses are cells.** A candidate says "the contact is within about [`CELL_RADIUS`] of here": the set
//! is cut into cells of that radius, each seeded by a mode or, where no mode lies, by its most probable
//! face, and a cell's probability is the mass of the members it holds. A long solution set then shows as
//! many candidates of small probability rather than one improbably confident point, so the probabilities
//! mean what they say: a candidate of probability P is within a cell radius of the truth about P of the time.

use nalgebra::Point3;

use super::Stage;
use super::surface_fit::Mode;
use crate::estimate::{Candidate, Estimate, MAX_CANDIDATES, MAX_FACES, Origin};
use crate::kinematics::Kinematics;
use crate::model::{MAX_JOINTS, RobotModel};
use crate::refine::FaceContact;

/// Radius of a hypothesis \[m\].
pub(crate) const CELL_RADIUS: f64 = 0.01;
/// Cells one estimate can hold; more than the candidates shown, so that the masses of the cells that are
/// not shown still count in the normaliser.
const MAX_CELLS: usize = 4 * MAX_CANDIDATES;
/// Cells without a mode whose most probable face is refined by the surface fit.
const REFITTED_CELLS: usize = 3;
/// Members placed in cells by distance (the most probable); the rest inherit the cell of the member they were
/// reached through.
const PLACED_BY_DISTANCE: usize = 256;
/// `member_cell` of a member not yet placed, and of one whose mass went to no cell.
const UNASSIGNED: u16 = u16::MAX;
const LOST: u16 = u16::MAX - 1;
/// A mode whose Laplace area is at most this multiple of its face's area is narrow: its mass is at least
/// the Laplace integral.
const NARROW: f64 = 4.0;

/// One region of the posterior.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cell {
    pub link: usize,
    pub centre: Point3<f64>,
    /// The mode that seeded it, if one did.
    pub mode: Option<usize>,
    /// Its most probable member (index into the estimate's faces).
    pub best_member: Option<usize>,
    /// ln Σ likelihood × area of its members.
    riemann: f64,
    /// ln of its posterior mass.
    pub log_mass: f64,
    pub probability: f64,
}

const EMPTY_CELL: Cell = Cell {
    link: 0,
    centre: Point3::new(0.0, 0.0, 0.0),
    mode: None,
    best_member: None,
    riemann: f64::NEG_INFINITY,
    log_mass: f64::NEG_INFINITY,
    probability: 0.0,
};

/// Buffers of the ranking, allocated once per estimator.
pub(crate) struct PosteriorWorkspace {
    order: Vec<u16>,
    member_cell: Vec<u16>,
    cells: [Cell; MAX_CELLS],
    n_cells: usize,
    /// While the members are placed: per link (index k), its cells' indices in the order they were made, so
    /// that a member's nearest cell is sought among its link's cells only.
    link_cells: [[u16; MAX_CELLS]; MAX_JOINTS + 1],
    n_link_cells: [usize; MAX_JOINTS + 1],
}

impl PosteriorWorkspace {
    pub fn new() -> Self {
        Self {
            order: Vec::with_capacity(MAX_FACES),
            member_cell: vec![0; MAX_FACES],
            cells: [EMPTY_CELL; MAX_CELLS],
            n_cells: 0,
            link_cells: [[0; MAX_CELLS]; MAX_JOINTS + 1],
            n_link_cells: [0; MAX_JOINTS + 1],
        }
    }

    /// The cells of the last ranking, most probable first.
    pub fn cells(&self) -> &[Cell] {
        &self.cells[..self.n_cells]
    }

    /// Makes `cell` the next one, while there is room; its index.
    fn open(&mut self, cell: Cell) -> Option<usize> {
        if self.n_cells == MAX_CELLS {
            return None;
        }
        let index = self.n_cells;
        self.cells[index] = cell;
        self.n_cells += 1;
        if let (Some(list), Some(len)) = (
            self.link_cells.get_mut(cell.link),
            self.n_link_cells.get_mut(cell.link),
        ) {
            list[*len] = index as u16;
            *len += 1;
        }
        Some(index)
    }
}

/// ln(eᵃ + eᵇ) without overflow.
fn log_add(a: f64, b: f64) -> f64 {
    let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
    if lo == f64::NEG_INFINITY {
        hi
    } else {
        hi + (lo - hi).exp().ln_1p()
    }
}

/// Cuts the thick set (the estimate's faces, with `log_mass` per member) into cells seeded by the `modes`
/// whose residual passes `bound` (all of them when none does),
/// weighs each by its posterior mass times `log_prior` at its centre (history; 0 without), and writes each
/// member's probability. `modes` is sorted by likelihood on return. The cells are left in `work`, most
/// probable first. Returns ln Σ likelihood × area over the set without `log_prior`: the posterior's
/// normaliser times the k-range's area.
#[expect(
    clippy::too_many_arguments,
    reason = "the stage's inputs and its two outputs, kept flat for the allocation-free path"
)]
pub(crate) fn rank(
    model: &RobotModel,
    kin: &Kinematics,
    modes: &mut [Mode],
    bound: f64,
    log_mass: &[f64],
    parent: &[u16],
    log_prior: impl Fn(usize, &Point3<f64>) -> f64,
    work: &mut PosteriorWorkspace,
    estimate: &mut Estimate,
) -> f64 {
    modes.sort_unstable_by(|a, b| {
        priority(b)
            .cmp(&priority(a))
            .then(b.log_likelihood.total_cmp(&a.log_likelihood))
    });
    work.n_cells = 0;
    work.n_link_cells = [0; MAX_JOINTS + 1];
    let mut lost = f64::NEG_INFINITY;
    // Only modes that explain the torques within the noise seed cells here: a mode that does not is no
    // hypothesis of its own, and the members near it make their own cells.
    seed_cells(work, modes, |m| m.residual <= bound);
    let members = estimate.n_faces;
    work.order.clear();
    work.order.extend((0..members).map(|i| i as u16));
    // The most probable members find their cells by distance; the others, far more numerous and each a
    // face away from the member they were reached through, join that member's cell (a member comes after
    // the one it was reached through, so that one has its cell by then). Only the first are ordered.
    let by_mass = |a: &u16, b: &u16| log_mass[*b as usize].total_cmp(&log_mass[*a as usize]);
    let placed = members.min(PLACED_BY_DISTANCE);
    if members > placed {
        work.order.select_nth_unstable_by(placed, by_mass);
    }
    work.order[..placed].sort_unstable_by(by_mass);
    for slot in 0..members {
        let m = work.order[slot] as usize;
        work.member_cell[m] = UNASSIGNED;
        if slot < PLACED_BY_DISTANCE {
            place(model, kin, estimate, work, m, &mut lost, log_mass);
        }
    }
    for m in 0..members {
        if work.member_cell[m] != UNASSIGNED {
            continue;
        }
        let inherited = parent
            .get(m)
            .map(|&p| p as usize)
            .filter(|&p| p < members)
            .map(|p| work.member_cell[p])
            .filter(|&c| c != UNASSIGNED && c != LOST);
        match inherited {
            Some(c) => join(work, c as usize, m, log_mass),
            None => place(model, kin, estimate, work, m, &mut lost, log_mass),
        }
    }
    // Nothing explains the torques within the noise: the modes, however poor, are what there is.
    if work.n_cells == 0 {
        seed_cells(work, modes, |_| true);
    }
    let (mut total, mut evidence) = (lost, lost);
    for cell in &mut work.cells[..work.n_cells] {
        let laplace = cell.mode.map(|i| &modes[i]).and_then(|mode| {
            let face_area = model.surface(mode.link)?.area(mode.face);
            match mode.laplace_area {
                Some(area) if area <= NARROW * face_area => Some(mode.log_likelihood + area.ln()),
                _ if cell.best_member.is_none() => Some(mode.log_likelihood + face_area.ln()),
                _ => None,
            }
        });
        let mass = laplace.map_or(cell.riemann, |l| l.max(cell.riemann));
        evidence = log_add(evidence, mass);
        cell.log_mass = mass + log_prior(cell.link, &cell.centre);
        total = log_add(total, cell.log_mass);
    }
    for cell in &mut work.cells[..work.n_cells] {
        cell.probability = if total.is_finite() {
            (cell.log_mass - total).exp()
        } else {
            0.0
        };
    }
    let faces = estimate.faces[..members].iter_mut();
    for ((face, &cell), &mass) in faces.zip(&work.member_cell).zip(log_mass) {
        let c = usize::from(cell);
        face.probability = work.cells[..work.n_cells]
            .get(c)
            .map_or(0.0, |cell| cell.probability * (mass - cell.riemann).exp());
    }
    // Members keep their cell indices until here; the cells are sorted now.
    work.cells[..work.n_cells].sort_unstable_by(|a, b| b.log_mass.total_cmp(&a.log_mass));
    evidence
}

/// A member's cell: the nearest within [`CELL_RADIUS`] on its link, a new one while there is room, else the
/// nearest on its link at any distance; with none on its link its mass is `lost` (it still counts in the
/// normaliser).
fn place(
    model: &RobotModel,
    kin: &Kinematics,
    estimate: &Estimate,
    work: &mut PosteriorWorkspace,
    m: usize,
    lost: &mut f64,
    log_mass: &[f64],
) {
    let member = estimate.faces[m];
    let Some(surface) = model.surface(member.link) else {
        work.member_cell[m] = LOST;
        *lost = log_add(*lost, log_mass[m]);
        return;
    };
    let centroid = kin.link_pose(member.link) * surface.centroid(member.face);
    let cell = nearest_cell(work, member.link, &centroid, CELL_RADIUS)
        .or_else(|| {
            work.open(Cell {
                link: member.link,
                centre: centroid,
                ..EMPTY_CELL
            })
        })
        .or_else(|| nearest_cell(work, member.link, &centroid, f64::INFINITY));
    match cell {
        Some(c) => join(work, c, m, log_mass),
        None => {
            work.member_cell[m] = LOST;
            *lost = log_add(*lost, log_mass[m]);
        }
    }
}

/// Adds member `m` to cell `c`.
fn join(work: &mut PosteriorWorkspace, c: usize, m: usize, log_mass: &[f64]) {
    let cell = &mut work.cells[c];
    cell.riemann = log_add(cell.riemann, log_mass[m]);
    // Members are offered by mass first, so the first to join is the most probable.
    cell.best_member.get_or_insert(m);
    work.member_cell[m] = c as u16;
}

/// Cells seeded by the modes `admit` accepts, in the order of `modes`: the history's candidate gets a cell,
/// each action-line hit one unless the history's lies within [`CELL_RADIUS`], the others only where no cell
/// lies within that radius.
fn seed_cells(work: &mut PosteriorWorkspace, modes: &[Mode], admit: impl Fn(&Mode) -> bool) {
    for (i, mode) in modes.iter().enumerate().filter(|(_, m)| admit(m)) {
        // Within a cell radius of the history's candidate, a mode is the same contact seen by this sample
        // alone: the history's cell holds it. Action-line hits are otherwise hypotheses of their own.
        let near = |history_only: bool| {
            work.cells[..work.n_cells].iter().any(|c| {
                c.link == mode.link
                    && (c.centre - mode.point).norm() <= CELL_RADIUS
                    && (!history_only || c.mode.is_some_and(|m| priority(&modes[m]) == 2))
            })
        };
        let claimed = match priority(mode) {
            2 => false,
            1 => near(true),
            _ => near(false),
        };
        if !claimed {
            work.open(Cell {
                link: mode.link,
                centre: mode.point,
                mode: Some(i),
                ..EMPTY_CELL
            });
        }
    }
}

/// The order in which modes claim cells: the history's candidate (the fit under the prior of the calls
/// before, which carries their information forward), then the action-line hits refined by Algorithm 13 (the
/// least-squares points, exact without noise, where a seed's fit nearby carries the force prior's pull
/// along a flat valley), then the rest.
fn priority(m: &Mode) -> u8 {
    match m.origin {
        Origin::History => 2,
        Origin::Conventional | Origin::Enhanced => 1,
        Origin::Approach1 | Origin::SolutionSet | Origin::SurfaceFit | Origin::LastSearch => 0,
    }
}

/// The candidates: one per cell, most probable first — the cell's mode, or the surface fit from its most
/// probable face (kept only while it stays in the cell) — and the selection of the first.
pub(crate) fn candidates(
    stage: &Stage,
    modes: &[Mode],
    work: &PosteriorWorkspace,
    estimate: &mut Estimate,
) {
    let cells = work.cells();
    let shown = cells.len().min(MAX_CANDIDATES);
    estimate.dropped += cells.len() - shown;
    estimate.len = 0;
    let mut refits = 0;
    for cell in &cells[..shown] {
        let candidate = match (cell.mode, cell.best_member) {
            (Some(i), _) => Some(modes[i].candidate(cell.probability)),
            (None, Some(member)) => {
                let member = estimate.faces[member];
                // The member's own point, where its force and residual were fitted (a centroid's force
                // need not explain the torques at another point of the face).
                let start = stage.model.surface(member.link).map(|_| FaceContact {
                    point: member.point,
                    force: member.force,
                    face: member.face,
                });
                // The surface fit refines the most probable cells only: it costs a Gauss–Newton
                // run, and the others' points are within a cell radius of their best point anyway.
                let fitted = start
                    .filter(|_| refits < REFITTED_CELLS)
                    .and_then(|start| {
                        refits += 1;
                        stage.fit_context(member.link)?.fit(start)
                    })
                    // It stands where it stays in the cell and explains the torques better than the face
                    // (its walk ignores the friction cone, which may leave it a worse feasible force).
                    .filter(|m| {
                        (m.point - cell.centre).norm() <= CELL_RADIUS
                            && m.residual <= member.residual
                    });
                Some(match (fitted, start) {
                    (Some(m), _) => Candidate {
                        origin: Origin::SurfaceFit,
                        approximate: false,
                        ..m.candidate(cell.probability)
                    },
                    (None, Some(start)) => Candidate {
                        link: member.link,
                        point: start.point,
                        force: member.force,
                        face: member.face,
                        residual: member.residual,
                        covariance: stage
                            .fit_context(member.link)
                            .and_then(|ctx| ctx.covariance_at(&start)),
                        origin: Origin::SurfaceFit,
                        approximate: false,
                        probability: cell.probability,
                    },
                    (None, None) => continue,
                })
            }
            (None, None) => None,
        };
        if let Some(c) = candidate {
            estimate.candidates[estimate.len] = c;
            estimate.len += 1;
        }
    }
    estimate.selected = (estimate.len > 0).then_some(0);
}

/// The cell on `link` whose centre is nearest to `p`, within `radius`: while the members are placed (the
/// cells' lists per link are those of the cells' order before [`rank`] sorts them).
fn nearest_cell(
    work: &PosteriorWorkspace,
    link: usize,
    p: &Point3<f64>,
    radius: f64,
) -> Option<usize> {
    let cells = work
        .n_link_cells
        .get(link)
        .map_or(&[][..], |&len| &work.link_cells[link][..len]);
    cells
        .iter()
        .map(|&i| (i as usize, (work.cells[i as usize].centre - p).norm()))
        .filter(|(_, d)| *d <= radius)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_add_is_the_log_of_a_sum() {
        assert!((log_add(1.0f64.ln(), 3.0f64.ln()) - 4.0f64.ln()).abs() < 1e-15);
        assert_eq!(log_add(f64::NEG_INFINITY, 2.0), 2.0);
        assert!((log_add(1000.0, 1000.0) - (1000.0 + 2f64.ln())).abs() < 1e-12);
    }
}
