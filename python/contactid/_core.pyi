"""Type stubs of ``contactid._core``, the Rust extension (crate ``contact-py``) over ``contact-core``.

Conventions: lengths in metres, angles in radians, forces in newtons, torques in N·m; every vector and
pose is in the world frame, which is the frame of the URDF's base (root) link. Links are numbered 1..n as
in the thesis: link k is the body moved by joint k. Arguments typed ``ArrayLike`` accept NumPy arrays of
any numeric dtype and plain sequences; results are fresh float64 NumPy arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from typing import Any, Literal, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

_Vector = Union[npt.NDArray[np.floating], Sequence[float]]
_Path = Union[str, "PathLike[str]"]
_F64 = npt.NDArray[np.float64]
_Matrix = Union[npt.NDArray[np.floating], Sequence[Sequence[float]]]

__all__ = [
    "IIWA_TORQUE_SIGMA",
    "MAX_CANDIDATES",
    "MAX_JOINTS",
    "Candidate",
    "Estimate",
    "Estimator",
    "Handler",
    "MomentumObserver",
    "NatureClassifier",
    "PlanarArm",
    "PlanarCandidate",
    "PlanarEstimate",
    "PlanarEstimator",
    "Robot",
    "SimulatedContact",
    "Simulator",
    "__version__",
    "episodes",
    "estimate_mcap",
    "evaluate",
    "nature_input",
    "simulate_nature_episodes",
]

__version__: str
IIWA_TORQUE_SIGMA: list[float]
"""Table 4.8: per-joint torque noise σ of the KUKA iiwa [N·m], the default ``torque_sigma`` for the iiwa."""
MAX_CANDIDATES: int
"""Most candidates one estimate holds; further ones are counted in ``Estimate.dropped``."""
MAX_JOINTS: int
"""Most moving joints a robot may have."""

@final
class Robot:
    """An immutable robot model: an n-dof revolute serial chain with a triangle-mesh surface per link.

    Share one ``Robot`` between estimators: it is never copied.
    """

    @staticmethod
    def from_urdf(
        path: _Path,
        package_paths: Optional[Mapping[str, _Path]] = None,
        base_link: Optional[str] = None,
        tip_link: Optional[str] = None,
        mesh_source: Literal["visual", "collision"] = "visual",
    ) -> Robot:
        """Load a URDF. Fixed joints fold into the body they hang from; only revolute joints move.

        ``tip_link`` defaults to the end of the one chain of moving joints from the base: branches of fixed or
        prismatic joints only (frames, fingers, tool points) are not the arm and fold into its last body at
        zero displacement. Two branches with moving joints are a choice, and the ValueError lists the tips.
        ``base_link`` defaults to the URDF's root.

        Relative mesh paths and ``file://`` URIs resolve against the URDF's folder; ``package://NAME/...``
        through ``package_paths`` (NAME → folder holding the package), then ``ROS_PACKAGE_PATH``, then beside
        the URDF. ``mesh_source`` picks the ``<visual>`` or the ``<collision>`` meshes as the touchable
        surface.

        Raises FileNotFoundError if the URDF or a mesh file is missing, ValueError if the URDF is malformed,
        names a package found nowhere (with the paths tried), an unknown link or too many joints, has several
        arms and no tip link, or a mesh cannot become a surface.
        """
    @staticmethod
    def iiwa14() -> Robot:
        """The bundled KUKA LBR iiwa 14 R820 with its full-resolution visual meshes: from the installed package's
        ``data/iiwa`` (the wheel carries the model), else from the checkout's ``assets/iiwa``."""
    @staticmethod
    def iiwa14_2k() -> Robot:
        """The bundled iiwa 14 with ~2000-triangle meshes per link (faster to load and to query)."""
    @property
    def name(self) -> str:
        """The URDF's robot name."""
    @property
    def base_link(self) -> str: ...
    @property
    def tip_link(self) -> str: ...
    @property
    def n_joints(self) -> int:
        """Number of moving joints n."""
    @property
    def link_names(self) -> list[str]:
        """URDF names of the moving links 1..n (index 0 is link 1)."""
    @property
    def joint_names(self) -> list[str]:
        """URDF names of the moving joints 1..n."""
    @property
    def joint_limits(self) -> _F64:
        """(n, 2) array of [lower, upper] position limits [rad]; ±inf for continuous joints."""
    def joint_frames(self, q: _Vector) -> Tuple[_F64, _F64]:
        """World joint origins p_i and unit axes e_i at q: ``(origins (n, 3), axes (n, 3))``.

        Raises ValueError if q does not have n finite entries (joint limits are not checked here).
        """
    def link_pose(self, q: _Vector, k: int) -> _F64:
        """(4, 4) homogeneous world pose of link k (1-based) at q: the frame of joint k after its rotation."""
    def point_jacobian(self, q: _Vector, k: int, p: _Vector) -> _F64:
        """(3, n) point Jacobian J_k(q, p) (1.13) of world point p on link k.

        Column i is e_i × (p − p_i) for i ≤ k and zero for i > k, so that τ = J_kᵀ F (1.11).
        """
    def with_inertias(self, xml: str) -> Robot:
        """A copy of this robot whose body inertias are those of ``xml``: a URDF fragment of ``<link>`` elements
        with ``<inertial>`` only, each naming a moving link and giving its whole body's inertia in its frame
        (identified parameters; URDF inertials are often rough). Raises ValueError for an unknown link or
        unphysical values."""
    def body_inertia(self, k: int) -> Tuple[float, _F64, _F64]:
        """Body k's inertia in its own frame: mass [kg], centre of mass (3,) [m], rotational inertia about the
        centre of mass (3, 3) [kg·m²] (every URDF link rigidly attached to the body, combined)."""
    def inverse_dynamics(self, q: _Vector, v: _Vector, a: _Vector) -> _F64:
        """Inverse dynamics τ = M(q) a + C(q, v) v + g(q) (RNEA) from the URDF inertials, (n,)."""
    def gravity(self, q: _Vector) -> _F64:
        """Gravity torques g(q) (gravity −9.81 m/s² along the base z axis), (n,)."""
    def mass_matrix(self, q: _Vector) -> _F64:
        """Joint-space mass matrix M(q) (CRBA), (n, n)."""
    def coriolis(self, q: _Vector, v: _Vector) -> _F64:
        """Coriolis matrix C(q, v) of the Christoffel symbols: C v is the Coriolis and centrifugal torque and
        Ṁ = C + Cᵀ, (n, n)."""
    def forward_dynamics(self, q: _Vector, v: _Vector, tau: _Vector) -> _F64:
        """Joint accelerations a = M(q)⁻¹ (τ − C(q, v) v − g(q)), (n,)."""
    def surface_face_count(self, k: int) -> int:
        """Number of touchable triangles of link k's surface (0 if the link has no mesh)."""
    def surface_triangles(self, q: _Vector, k: int) -> npt.NDArray[np.float64]:
        """The touchable triangles of link k at q in the world frame, (F, 3, 3): face, vertex, coordinate
        (F = 0 if the link has no mesh). Row f is the face ``Candidate.face == f``. Raises ValueError as
        ``link_pose`` does."""
    def excluded_face_count(self, k: int) -> int:
        """Number of link k's triangles excluded as internal (unreachable from outside)."""
    def sample_surface_point(self, q: _Vector, k: int, u1: float, u2: float, u3: float) -> Tuple[_F64, _F64]:
        """A point of link k's touchable surface at q, sampled by area from three uniforms in [0, 1).

        Returns ``(point (3,), inward unit normal (3,))`` in the world frame. The same (k, u) gives the same
        point on the body at every q. Raises ValueError if a u is outside [0, 1) or link k has no surface.
        """

@final
class Estimator:
    """Contact estimator (thesis §4.2/§4.4) over one robot: from (q, τ_ext) to the force F and its point p.

    Allocates its workspace once. Safe to share between threads (calls are serialised by a lock); the GIL
    is released while it runs.
    """

    def __new__(
        cls,
        robot: Robot,
        *,
        friction: float = 0.6,
        torque_sigma: Optional[_Vector] = None,
        method: Literal["conventional", "enhanced", "approach1", "approach2"] = "enhanced",
        history: int = 8,
        multiple_contacts: bool = False,
        tracking: bool = True,
        search_every: int = 1,
    ) -> Estimator:
        """
        friction: Coulomb coefficient μ of the friction cone (1.17); ``math.inf`` accepts any pushing force.
        torque_sigma: per-joint torque noise σ_i [N·m], n entries; weights the fit and sets the detection
            thresholds 4σ_i. Defaults to the iiwa's Table 4.8 for the iiwa (7 joints named as an iiwa's);
            required for any other robot.
        method: "conventional" = action line ∩ mesh (Algorithm 9); "enhanced" = that, refined by the
            face-constrained Gauss–Newton (Algorithm 13), with the solution sets of singular links (enhanced
            Approach 2, Algorithm 15; "approach2" is an alias); "approach1" = every face centre of the k-range
            fitted by weighted least squares (Algorithm 14).
        history: selected contacts remembered to resolve ambiguous cases (Hypothesis 8, at most 16); 0 makes
            every call independent. Cleared when no contact is detected and by ``reset()``.
        multiple_contacts: Algorithm 16 — when one contact does not explain the torques but the previous call
            held one (with tracking: the tracked contact, once settled), subtract that one (assumed unmoved,
            its force fixed) and identify a second from the rest; the first is then ``Estimate.held`` and,
            with tracking, ``Estimate.tracked`` follows the second. Without tracking it needs history.
        tracking: track each contact over the calls (the enhanced method): hypotheses that hold their point
            on the link while the evidence of every call adds up, as ``Estimate.tracked`` and
            ``Estimate.hypotheses``. The candidates are then the single sample's (the tracker replaces
            Hypothesis 8's prior). A call without contact ends the track.
        search_every: with tracking, while the most probable hypothesis, past its first 50 calls, explains
            each call's torques within the χ² test, the single-sample search (candidates, sets) runs every
            ``search_every``-th call only, the tracker alone on the others (``Estimate.searched``); 0 or 1
            (the default): every call.

        Raises ValueError for an unknown method, a history longer than 16, a negative or NaN friction, or a bad torque_sigma.
        """
    @property
    def robot(self) -> Robot: ...
    @property
    def friction(self) -> float: ...
    @property
    def torque_sigma(self) -> _F64: ...
    @property
    def method(self) -> Literal["conventional", "enhanced", "approach1"]:
        """The method's canonical name ("approach2" reads back as "enhanced")."""
    @property
    def history(self) -> int: ...
    @property
    def multiple_contacts(self) -> bool: ...
    @property
    def tracking(self) -> bool: ...
    @property
    def search_every(self) -> int: ...
    def reset(self) -> None:
        """Forget the estimation history and the tracked contact: the next call starts a new contact."""
    def estimate(self, q: _Vector, tau_ext: _Vector) -> Estimate:
        """Estimate the contact explaining the external joint torques ``tau_ext`` [N·m] at ``q`` [rad].

        Raises ValueError if q or tau_ext does not have n entries, holds NaN or inf, or q is outside the
        joint limits. A failed call leaves the estimator as it was.
        """
    def estimate_batch(
        self, q: npt.ArrayLike, tau_ext: npt.ArrayLike, independent: bool = True
    ) -> dict[str, npt.NDArray[Any]]:
        """Estimate every row of ``q`` and ``tau_ext`` (both (N, n)).

        ``independent=True``: the rows are unrelated contacts, estimated without history on all cores (the GIL
        is released); this estimator's history is neither used nor changed. ``independent=False``: the rows
        are a time series, estimated with this estimator's history exactly as a loop of ``estimate`` in order
        would, and leaving the estimator as that loop would; the series is cut where no contact is felt
        and its pieces run on all cores.

        Returns ``{"point": (N, 3), "force": (N, 3)`` (NaN rows where nothing was selected), ``"link": (N,)``
        int64 (0 where none), ``"kind": (N,)`` str, ``"n_candidates": (N,)`` int64 (``len`` of each
        ``Estimate``), ``"probability": (N,)`` float64 (the selected candidate's, NaN where none),
        ``"tracked_point"``, ``"tracked_force"`` (N, 3), ``"tracked_link"`` (N,) int64 and
        ``"tracked_probability"`` (N,) of the tracked contact (NaN / 0 where none; with ``independent=True``
        each row starts its own track)``}``. Raises ValueError for other shapes or naming the first row that ``estimate`` would
        reject (with ``independent=False`` the rows before it have advanced the history).
        """
    def time_estimates(self, q: npt.ArrayLike, tau_ext: npt.ArrayLike) -> _F64:
        """Seconds per ``estimate`` call measured inside Rust, one per row of ``q``/``tau_ext`` ((N, n)), run in
        order by this estimator (history as configured): the core's latency without the Python call around
        it. Raises ValueError as ``estimate_batch`` does."""

@final
class Estimate:
    """The result of one ``Estimator.estimate`` call: an immutable snapshot."""

    @property
    def kind(
        self,
    ) -> Literal[
        "no_contact",
        "unique",
        "multiple",
        "no_intersection",
        "plane_pencil",
        "ambiguous_force",
        "surface_region",
        "unidentifiable",
    ]:
        """The kind of answer the torques allow (thesis §4.3.1)."""
    @property
    def point(self) -> Optional[_F64]:
        """Point p of the selected candidate, (3,), or None."""
    @property
    def force(self) -> Optional[_F64]:
        """Force F of the selected candidate, (3,), or None."""
    @property
    def link(self) -> Optional[int]:
        """Link k of the selected candidate, or None."""
    @property
    def selected(self) -> Optional[Candidate]:
        """The selected candidate: χ²-consistent first, then the farthest link, then the smallest residual."""
    @property
    def held(self) -> Optional[Candidate]:
        """The earlier contact held (Algorithm 16, ``multiple_contacts``): from the previous call, or with
        tracking the settled track as it was before the second rose; its torques were subtracted before this
        estimate's candidates were identified. None for a single contact."""
    @property
    def candidates(self) -> list[Candidate]:
        """The whole reported set: the point hypotheses (at most MAX_CANDIDATES; for the enhanced method most
        probable first, the selection first), then the segments of the solution sets, then the faces of the
        reported set — the χ²-thick set of the enhanced method, a surface region's for the published ones
        (see ``Candidate.shape``, ``Candidate.probability``)."""
    @property
    def tracked(self) -> Optional[Hypothesis]:
        """The tracked contact (``Estimator(tracking=True)``): the tracker's most probable hypothesis (while a
        first contact is ``held``, of the second); None with tracking off, without contact and for the
        published methods."""
    @property
    def searched(self) -> bool:
        """Whether this call ran the single-sample search: with tracking and ``search_every`` > 1, a contact
        the tracker explains (its most probable hypothesis, past its first 50 calls, within the χ² test) is
        followed by the tracker alone between searches, and the candidates are then the tracked contact and
        the last search's plausible candidates refitted at this call's torques (origin "last_search"), with
        no set."""
    @property
    def hypotheses(self) -> list[Hypothesis]:
        """The contact tracker's hypotheses, most probable first; their probabilities sum to 1."""
    @property
    def tracked_set(self) -> list[SetMember]:
        """The tracked set, most probable first: the faces that explain every call since the contact's onset
        within the χ² test at 99.9 %, with one point fixed on the link and one force fixed in the link frame;
        empty until the tracker's first round of it ends, and with tracking off."""
    @property
    def k_range(self) -> Optional[Tuple[int, int]]:
        """(k_min, k_max) of (4.26): the links that may carry the contact; None when no contact was detected."""
    @property
    def rank_deficiency(self) -> Optional[int]:
        """Smallest rank deficiency d of D_k over the links tried; None when no contact was detected."""
    @property
    def dropped(self) -> int:
        """Points, segments and faces that did not fit in the core's fixed capacity."""
    @property
    def truncated(self) -> bool:
        """Whether the call's work budget cut the reported set short (it then holds the faces nearest its best
        points, and the probabilities are those of what was examined)."""
    @property
    def least_force(self) -> Optional[float]:
        """The smallest |F| [N] among the plausible hypotheses — the tracker's (fused over the contact's calls)
        while it runs, otherwise the candidates': the force where the torques fix it, the level they demand
        at least along a solution set — which the Handler's force limits compare against; None without
        any."""
    def nearest_to(self, p: _Vector) -> Optional[Candidate]:
        """The point candidate nearest to world point p, or None if there is none."""
    def __len__(self) -> int:
        """Number of candidates (points, segments and faces)."""

@final
class Hypothesis:
    """A hypothesis of the contact tracker, world frame: a contact that has held its point on its link since
    it was born, with the force and point every call since explains best together."""

    @property
    def link(self) -> int: ...
    @property
    def face(self) -> int: ...
    @property
    def point(self) -> _F64:
        """Contact point p [m], (3,)."""
    @property
    def force(self) -> _F64:
        """Force F [N], (3,)."""
    @property
    def covariance(self) -> _F64:
        """6×6 covariance of (F, p) [N, m] given every call since the hypothesis was born."""
    @property
    def probability(self) -> float:
        """Posterior probability among the tracker's hypotheses."""
    @property
    def age(self) -> int:
        """Calls since the hypothesis was born."""

@final
class SetMember:
    """A face of the tracked set, world frame: the calls since the contact's onset, with one point fixed on
    the link and one force fixed in the link frame, are explained at a point of this face within the set's
    χ² test."""

    @property
    def link(self) -> int: ...
    @property
    def face(self) -> int: ...
    @property
    def point(self) -> _F64:
        """The face's point that explains the calls best [m], (3,)."""
    @property
    def force(self) -> _F64:
        """The force inside the friction cone that explains them best there [N], (3,)."""
    @property
    def statistic(self) -> float:
        """The test's statistic: the summed penalised residual there less the least over the set's links."""
    @property
    def probability(self) -> float:
        """Posterior mass of the face among the members."""

@final
class Candidate:
    """One member of the reported set, world frame: a point hypothesis, a segment of a solution set (§4.3.1),
    or a face of a surface region."""

    @property
    def shape(self) -> Literal["point", "segment", "face"]:
        """What the member is."""
    @property
    def link(self) -> int:
        """Link index k, 1..n."""
    @property
    def point(self) -> _F64:
        """Application point p [m], (3,): the point, a segment's centre, a face's admitted point (where its force
        was fitted: its representative face's centroid, or where the set is narrower than the face, the face's
        best point)."""
    @property
    def points(self) -> _F64:
        """Application points [m]: (1, 3) for a point, (2, 3) for a segment's ends, (3m, 3) for the vertices of a
        face member's m faces (m = 1 but on meshes of more than 2048 faces per link, whose sets are grown in
        patches; see ``faces``)."""
    @property
    def force(self) -> _F64:
        """Force F [N], (3,), pushing into the link (a segment: the mean of its end forces)."""
    @property
    def forces(self) -> _F64:
        """Forces [N] row by row with ``points`` for a segment ((2, 3): the force at each end, or for d = 3 the
        two ends of the force range); (1, 3) for a point or a face."""
    @property
    def faces(self) -> list[int]:
        """The surface triangles the member covers: the one holding a point or a segment, a face member's face,
        or the faces of its patch, the representative (``face``) first."""
    @property
    def face(self) -> int:
        """Index of the surface triangle holding the point (for a patch of faces, its representative)."""
    @property
    def residual(self) -> Optional[float]:
        """Σ_i (τ_i − [J_kᵀF]_i)² / σ_i² (all n joints for a point, the first k for a face); None for a segment."""
    @property
    def covariance(self) -> Optional[_F64]:
        """(6, 6) covariance of (F, p) [N, m] where the linearisation defines one, else None."""
    @property
    def rank_deficiency(self) -> Optional[int]:
        """Rank deficiency d of a segment's solution set (1: the noise band of a line that met no feasible
        point); None for points and faces."""
    @property
    def origin(
        self,
    ) -> Literal["conventional", "enhanced", "history", "solution_set", "approach1", "surface_fit", "last_search"]:
        """Which computation produced the candidate ("history": refined from the contact history predicts, or
        the tracked contact on a call the tracker answers alone; "surface_fit": the constrained fit on the
        surface from a face of the reported set; "last_search": on a call the tracker answers alone, a
        candidate of the last search, its force refitted at this call's torques; segments and faces are
        "solution_set")."""
    @property
    def probability(self) -> float:
        """Posterior probability: for a point, that the contact lies within about 1 cm of it on its link
        (the enhanced method's points sum to at most 1, most probable first); for a face of the reported set,
        that it holds the contact; 0 for segments and the published methods' region faces."""
    @property
    def approximate(self) -> bool:
        """True when the member is not on the estimated action line: the feasible point nearest to a line that
        met none (Fig. 4.12c), or a segment of such a line's noise band."""

@final
class SimulatedContact:
    """A simulated contact, world frame."""

    @property
    def link(self) -> int:
        """Link index k, 1..n."""
    @property
    def face(self) -> int:
        """Touchable face of link k holding the point."""
    @property
    def point(self) -> _F64:
        """Contact point [m], (3,)."""
    @property
    def force(self) -> _F64:
        """Force [N], (3,), pushing into the link."""
    @property
    def inward_normal(self) -> _F64:
        """Inward unit surface normal at the point, (3,)."""

@final
class Simulator:
    """The core's seeded contact simulator: the same random configurations, contacts and noise the Rust tests
    and ``evaluate`` draw. Deterministic for a seed; thread-safe (calls are serialised)."""

    def __new__(cls, robot: Robot, seed: int = 0) -> Simulator: ...
    def random_configuration(self, margin: float = 0.0) -> _F64:
        """Uniform q inside the joint limits (continuous joints: [−π, π]) shrunk by ``margin`` [rad] per side."""
    def contact(
        self,
        q: _Vector,
        k: int,
        force: float = 100.0,
        direction: Literal["cone", "normal"] = "cone",
        friction: float = 0.6,
    ) -> SimulatedContact:
        """A point of link k's touchable surface sampled by area at q, with a force of ``force`` [N] along the
        inward normal ("normal") or uniform over the cap of the friction cone of coefficient ``friction``
        ("cone"). Raises ValueError for a bad q, link, direction, friction or force."""
    def torques(self, q: _Vector, contact: SimulatedContact) -> _F64:
        """τ = J_kᵀ F at q for ``contact``, (n,)."""
    def add_noise(self, tau: _Vector, sigma: _Vector) -> _F64:
        """A copy of ``tau`` with independent N(0, σ_i²) noise added to each entry (n values each)."""

@final
class MomentumObserver:
    """The generalized-momentum observer (De Luca & Mattone 2003): with p = M(q) v and
    β = g(q) − Cᵀ(q, v) v, r = K_O (p − p(0) − ∫(τ − τ_f − β + r) dt) follows the external torques through
    each joint's first-order lag 1/(1 + s/K_O), in discrete time (explicit Euler, gain · dt < 1).

    ``gain`` [1/s] and the optional friction (τ_f = viscous·v + coulomb·tanh(v/smoothing), subtracted from
    the measured torque) are one number for every joint or n values. Thread-safe (calls are serialised)."""

    def __new__(
        cls,
        robot: Robot,
        gain: Union[float, _Vector],
        dt: float,
        *,
        viscous_friction: Optional[Union[float, _Vector]] = None,
        coulomb_friction: Optional[Union[float, _Vector]] = None,
        friction_smoothing: float = 0.01,
    ) -> MomentumObserver: ...
    def update(self, q: _Vector, v: _Vector, tau_measured: _Vector) -> _F64:
        """The residual r after this sample [N·m], (n,): τ_ext once converged. The first call starts the
        observer at that state (r = 0). Raises ValueError for wrong lengths or non-finite values."""
    def reset(self, q: _Vector, v: _Vector) -> None:
        """Starts over at (q, v), assumed free of contact."""
    @property
    def residual(self) -> _F64:
        """The residual of the last update, (n,)."""
    @property
    def gain(self) -> _F64:
        """K_O [1/s], (n,)."""
    @property
    def dt(self) -> float:
        """The sample period [s]."""
    @property
    def robot(self) -> Robot:
        """The robot whose dynamics the observer uses."""

@final
class Handler:
    """The interaction handler (thesis ch. 5): each step turns an estimate and what the program declares into
    the interaction classes of Fig. 5.2 (Short/Long by duration, Tool/Link by the selected link, the intent
    given, Soft/Hard as given — e.g. ``NatureClassifier.update``'s verdict) and takes at most one transition of the behaviour state
    machine of Fig. 5.1 — the thesis's unless ``machine`` gives another in the text form of
    ``contact_core::handling::machine``. A contact begins after ``min_contact`` s of detection and ends after
    ``release_after`` s without; above ``force_limit`` N the robot stops until an operator clears it.
    Thread-safe (calls are serialised)."""

    def __new__(
        cls,
        machine: Optional[str] = None,
        *,
        long_after: float = 0.5,
        guiding_force: float = 30.0,
        force_limit: float = 150.0,
        tool_link: int = 7,
        min_contact: float = 0.01,
        release_after: float = 0.05,
    ) -> Handler: ...
    def step(
        self,
        estimate: Estimate,
        time: float,
        *,
        intent: Literal["accidental", "intentional"] = "accidental",
        nature: Optional[Literal["soft", "hard"]] = None,
        operator_clear: bool = False,
        contact_operation: bool = False,
    ) -> dict[str, Any]:
        """One control step at ``time`` [s]: the reaction as a dict — state, mode, stop, follow_trajectory,
        stiffness_scale, use_redundancy, obstacle ((3,) or None), requires_operator — with the classes seen
        (duration, nature, location, intent; None while unknown)."""
    @property
    def state(self) -> str:
        """The current state's name."""
    @property
    def mode(self) -> str:
        """The current state's behaviour mode: non_contact, contact, pause, compliant, redundant,
        obstacle_avoidance or emergency_stop."""

class NatureClassifier:
    """The Soft/Hard network on each contact (thesis §5.2.3, Fig. 5.3): it collects the window of external
    torques from the first sample a torque reaches its detection threshold (``detection_sigmas`` ·
    ``torque_sigma``, default 4σ of Table 4.8) and classifies it, holding the verdict until the torques have
    stayed under their thresholds for ``release`` samples. ``path`` is a network in the text form of
    ``contact_core::handling::nature``; raises FileNotFoundError or ValueError (with the line) for a missing
    or bad file. Thread-safe (calls are serialised)."""

    def __new__(
        cls,
        path: _Path,
        *,
        torque_sigma: Optional[_Vector] = None,
        detection_sigmas: float = 4.0,
        release: int = 50,
    ) -> NatureClassifier: ...
    @staticmethod
    def iiwa14(*, torques: Literal["sensors", "observer"] = "sensors", release: int = 50) -> NatureClassifier:
        """The bundled network for the iiwa 14 at 1 kHz, trained on simulated contacts (not recorded ones)
        as ``torques`` report them — the joint torque sensors, or the momentum observer at K_O = 50/s
        (``scripts/train_soft_hard.py``). Raises ValueError for another ``torques``."""
    def update(self, tau_ext: _Vector) -> Optional[Literal["soft", "hard"]]:
        """One sample of external torques (n,): the current contact's nature once its window is complete,
        else None. Raises ValueError for a wrong length or a non-finite torque."""
    def probability_hard(self, window: _Matrix) -> float:
        """P(hard) of a (window, n) array of torques taken from a contact's onset."""
    def reset(self) -> None:
        """Forgets the current contact."""
    @property
    def nature(self) -> Optional[Literal["soft", "hard"]]:
        """The current contact's nature, once classified."""
    @property
    def p_hard(self) -> Optional[float]:
        """P(hard) of the current contact, once classified."""
    @property
    def window(self) -> int:
        """Samples per window."""
    @property
    def period(self) -> float:
        """The sample period the network was trained at [s]."""

def nature_input(window: _Matrix) -> _F64:
    """The network's input for a (window, n) array of torques: (n + 1, window), τ_i(t)/S and ‖τ(t)‖/S with S
    the window's largest torque norm — the normalisation training shares with the Rust inference."""

def simulate_nature_episodes(
    robot: Robot,
    start: int,
    count: int,
    *,
    window: int = 64,
    observer_gain: Optional[float] = None,
    links: Optional[Sequence[int]] = None,
) -> dict[str, Any]:
    """Simulated (not recorded) Soft/Hard episodes, seeds ``start .. start + count``, of the closed-loop
    7-joint arm (``contact_core::interaction_episodes``; on all cores, GIL released): soft (1–10 kN/m) or
    hard (100–500 kN/m) contacts pressing the arm or in its way. A dict of ``torques`` (N, window, n) —
    τ_ext from the contact's onset as the joint torque sensors report it or, given ``observer_gain``, the
    momentum observer's — ``hard`` (N,) bools, ``approach`` ("pressing"/"collision"), ``link``,
    ``stiffness`` [N/m], ``delay`` [s] from the contact's start to the window's, ``peak_force`` [N], and
    ``undetected`` (episodes never felt within a second)."""

def evaluate(
    robot: Robot,
    truth: Optional[Robot] = None,
    *,
    cases: int = 1000,
    links: Sequence[int] = (3, 4, 5, 6, 7),
    families: Sequence[Literal["random", "normal", "through-axis", "stretched"]] = (
        "random",
        "normal",
        "through-axis",
        "stretched",
    ),
    methods: Sequence[str] = ("conventional", "enhanced"),
    noise: bool = True,
    torque_sigma: Optional[_Vector] = None,
    force: float = 100.0,
    friction: float = 0.6,
    seed: int = 1,
) -> list[dict[str, Any]]:
    """The accuracy protocol (§4.4, Tables 4.12–4.15, widened), as ``contactid eval`` runs it: ``cases``
    contacts of ``force`` [N] at a random point of each of ``links`` in turn, each family of ``families`` in
    turn (random: F in the ``friction`` cone; normal: along the normal; through-axis: aimed at the link's own
    axis; stretched: q2 = q4 = q6 = 0), sampled on ``truth`` (default: ``robot`` itself) and estimated on
    ``robot`` without history, with N(0, σ²) torque noise when ``noise`` (σ = ``torque_sigma``, default
    Table 4.8 for the iiwa; required for any other robot). The GIL is released while it runs.

    One dict per method and link, then one per method over all links (``link`` 0): ``method``, ``link``,
    ``cases``; ``{point,force}_{nearest,selected}_{mean,std,median,p99,max}`` [m, N] — nearest: from the
    truth to the nearest point and force of the reported set; selected: of the selected candidate;
    ``wrong_link``, ``failed`` (detected, nothing reported), ``undetected`` (all torques under threshold) as
    fractions of the cases; ``covered`` (truth within 5 mm of the reported set), ``truncated`` (budget cut
    the set short) as fractions of the detected cases; ``set_members`` and ``set_extent`` [m] (mean size
    of the reported set); ``mean_time`` and ``median_time`` [s] per call. Raises ValueError for an unknown
    method or family, empty links, a bad force, a link without surface or a torque_sigma of the wrong
    length.
    """

# The planar estimator of chapter 3 (``contactid.planar``). Planar conventions: points and forces are (x, y)
# in the arm's base frame; joint i sits at O_i, link i spans O_i → O_{i+1} along its frame's x axis with
# θ_i = Σ_{j≤i} (q_j + q⁰_j) (1.8); joint i feels τ_i = (p − O_i) × F (z component) for i ≤ k, nothing past k.

_PlanarKind = Literal[
    "unique",
    "several_points",
    "link_ambiguous",
    "pencil",
    "pencils",
    "nearest",
    "undetected",
    "no_solution",
]

@final
class PlanarArm:
    """A planar serial arm with revolute joints (thesis §1.3.1): link lengths, joint offsets and one surface
    polyline per link in its frame. Immutable; share one between estimators."""

    def __new__(
        cls,
        link_lengths: _Vector,
        surfaces: Sequence[_Matrix],
        joint_offsets: Optional[_Vector] = None,
        *,
        closed: Union[bool, Sequence[bool]] = True,
    ) -> PlanarArm:
        """
        link_lengths: L_1 … L_n [m], n ≥ 1, each finite and positive.
        surfaces: per link an (m, 2) array of polyline nodes [x, y] [m] in the link frame (x along the link
            from its joint, y to its left), at most 64 segments per link.
        joint_offsets: q⁰_1 … q⁰_n [rad], added to q (zero when None).
        closed: True (every link) or one bool per link. A closed polyline (≥ 3 nodes) is the link's outline,
            its last node joined to the first; its inside is found from its area's sign, so either node order
            works. An open one (≥ 2 nodes) is a piece of surface listed counter-clockwise around the link:
            the inside is on the left of travel.

        Raises ValueError naming the argument: a bad length or offset, offsets or surfaces not one per link,
        a surface not (m, 2), too few or too many nodes, a non-finite node, a repeated node, a closed outline
        without area.
        """
    @staticmethod
    def iiwa() -> PlanarArm:
        """The planar KUKA iiwa 14 of Fig. 3.7: four joints (a pivot at the base, A2, A4, A6; links of 0.36,
        0.42, 0.40 and 0.126 m), q = 0 upright, each link's outline cut from the bundled meshes in the plane of
        motion (closed, at most 20 segments)."""
    @property
    def joint_count(self) -> int:
        """Number of joints n (= links)."""
    @property
    def link_lengths(self) -> _F64:
        """L_1 … L_n [m], (n,)."""
    @property
    def joint_offsets(self) -> _F64:
        """q⁰_1 … q⁰_n [rad], (n,)."""
    @property
    def surfaces(self) -> list[_F64]:
        """Each link's polyline nodes [m] in its frame, (m, 2) each, as given."""
    @property
    def closed(self) -> list[bool]:
        """Per link, whether its polyline is closed."""

@final
class PlanarEstimator:
    """The planar estimator of chapter 3 over one arm: the closed form of §3.2, the singular sets of §3.3 and
    the resolution of §3.4. Allocates its workspace once; safe to share between threads (calls are
    serialised); the GIL is released while it runs."""

    def __new__(
        cls,
        arm: PlanarArm,
        *,
        friction: float = 0.5,
        torque_sigma: Optional[float] = None,
        history: Literal[0, 1, 2] = 2,
    ) -> PlanarEstimator:
        """
        friction: Coulomb coefficient μ of the friction cone (1.9), ≥ 0; ``math.inf`` accepts any pushing
            force.
        torque_sigma: None for exact (noise-free) torques: a joint counts as loaded, and a link as explaining
            the torques, to within 1e-9 N·m. A float σ [N·m] > 0 for torques with noise of that standard
            deviation: both tolerances of (3.35) are then 3σ.
        history: 2 keeps the two-sample history of §3.4 (Hypothesis 4) between calls: each estimate with a
            contact joins it, and the next chooses the member of its set nearest what the last one or two
            predict; an ``undetected`` or ``no_solution`` estimate and ``clear_history()`` clear it. 0 or 1:
            the history is cleared before every call, so each estimate stands alone (Hypotheses 1–3). 1 is
            the same as 0: the core keeps two samples or none.

        Raises ValueError naming the argument: a negative or NaN friction, a torque_sigma that is not finite
        and positive, a history outside 0–2.
        """
    @property
    def arm(self) -> PlanarArm:
        """The arm this estimator works on."""
    @property
    def friction(self) -> float:
        """Coulomb coefficient μ of the friction cone."""
    @property
    def torque_sigma(self) -> Optional[float]:
        """The torque noise σ [N·m] the tolerances are 3σ of, or None for exact torques."""
    @property
    def history(self) -> int:
        """2: the history is kept between calls; 0 or 1: it is cleared before every call."""
    def clear_history(self) -> None:
        """Forgets the history: the next estimate starts afresh (Algorithm 7)."""
    def estimate(self, q: _Vector, tau_ext: _Vector) -> PlanarEstimate:
        """The contact from joint positions ``q`` [rad] and external joint torques ``tau_ext`` [N·m], (n,) each,
        and the solution set it was chosen from.

        Raises ValueError if q or tau_ext does not have n entries or holds NaN or inf; a refused call leaves
        the history as it was.
        """
    def estimate_batch(self, q: npt.ArrayLike, tau_ext: npt.ArrayLike) -> dict[str, npt.NDArray[Any]]:
        """Estimate every row of ``q`` and ``tau_ext`` (both (N, n)) in row order with this estimator's
        history, exactly as a loop of ``estimate`` would, and leaving the estimator as that loop would.

        Returns ``{"kind": (N,)`` str, ``"point": (N, 2)`` [m] and ``"force": (N, 2)`` [N] (NaN rows where no
        contact was chosen), ``"link": (N,)`` int64 (0 where none)``}``. Raises ValueError for other shapes or
        naming the first row that ``estimate`` would reject (the rows before it have advanced the history).
        """

@final
class PlanarEstimate:
    """The result of one ``PlanarEstimator.estimate`` call: the chosen contact and its solution set, an
    immutable snapshot. Base frame; points [m], forces [N]."""

    @property
    def kind(self) -> _PlanarKind:
        """What the solution set looks like: "unique" (one point, one force, §3.2); "several_points" (one
        link, its unique force, several points of its action line on the surface); "link_ambiguous" (several
        links of ``links`` explain the torques, §3.3.2); "pencil" (the chosen link's extended Jacobian has
        rank 2: a pencil of forces through a vertex, with intervals of the surface); "pencils" (rank 1, k = 1:
        pencils at every point of intervals); "nearest" (no link has a member: with noise the action line
        missed its link or left its cone; the point of a full-rank link's surface nearest its line, with that
        link's force); "undetected" (every torque within tolerance); "no_solution" (detected, nothing to report).
        When several apply the first of rank, then several links, then several points is reported."""
    @property
    def point(self) -> Optional[_F64]:
        """The application point p [m], (2,), or None."""
    @property
    def force(self) -> Optional[_F64]:
        """The force F [N] the link feels, (2,), or None."""
    @property
    def link(self) -> Optional[int]:
        """The touched link k, 1..n, or None."""
    @property
    def candidates(self) -> list[PlanarCandidate]:
        """The solution set on every link of ``links``: points and intervals of the surfaces."""
    @property
    def links(self) -> Optional[Tuple[int, int]]:
        """(k_min, k_max) of (3.35): the links that may carry the contact; None when undetected."""
    def __len__(self) -> int:
        """Number of candidates."""

@final
class PlanarCandidate:
    """One piece of a planar solution set, base frame: a point (``start`` equal to ``end``, rank 3) or an
    interval of one surface segment (rank 2 or 1)."""

    @property
    def link(self) -> int:
        """The link, 1..n."""
    @property
    def segment(self) -> int:
        """The segment of the link's polyline, from 1 (segment i joins nodes i and i + 1)."""
    @property
    def start(self) -> _F64:
        """The piece's first end [m], (2,)."""
    @property
    def end(self) -> _F64:
        """The piece's last end [m], (2,)."""
    @property
    def rank(self) -> int:
        """rank(J^w_k) of the link hypothesis it belongs to: 3 (the link's unique force), 2 (a piece of the
        pencil through a vertex) or 1 (pencils at every point)."""

def estimate_mcap(
    input: Union[_Path, bytes], output: _Path, *, force: bool = False, **options: Any
) -> dict[str, Any]:
    """Estimates the MCAP log ``input`` (a path, or the file's bytes) into ``output`` exactly as
    ``contactid estimate INPUT -o OUTPUT`` does (the same code, GIL released). ``options`` are the
    command's long options with ``_`` for ``-``: ``True`` for a switch, a list or tuple for a repeatable or
    comma-separated one, a dict for ``package_path``, None for the default; an existing output is replaced
    only with ``force``.

    Returns the report: ``joint_states``, ``torques``, ``paired``, ``estimated``, ``skipped`` ({reason:
    count}), ``copied``, ``not_copied``, ``pieces``, ``damage`` (None, or where a damaged input broke off:
    what came before it is estimated and written), ``brief_detections``, ``missed``, ``emergency_stops``,
    ``emergency_stops_past_limit``, ``accuracy`` (None without a truth in the log, else ``samples`` in true
    contact, ``selected``, ``median_m``, ``p90_m``, ``mean_m``, ``settle_s`` and ``by_link`` {link:
    {``selected``, ``median_m``, ``p90_m``}}) and ``episodes``: one dict per contact episode under the
    ``--summary`` CSV columns (``file`` the input's path, None for bytes), typed, an empty field None.

    Raises TypeError for an unknown keyword, ValueError for a bad value, a refused output or a log that
    cannot be estimated (the command's message, in keywords), OSError for an input that cannot be opened."""

def check_estimate_options(caller: str, **options: Any) -> None:
    """Reads ``options`` as ``estimate_mcap`` does, without a log: its ``TypeError`` for an unknown keyword
    (naming ``caller``) or ``ValueError`` for a bad value, before a run over many logs starts."""

def episodes(output: _Path) -> list[dict[str, Any]]:
    """The episode table stored in an output of ``estimate_mcap`` or ``contactid estimate`` (its MCAP
    metadata record ``contactid.episodes``; a rosbag2 bag's storage file), as ``estimate_mcap`` reports it,
    ``file`` being ``output``."""
