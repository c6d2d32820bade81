"""The trial record, the trajectory and the sweep manifest as typed, frozen dataclasses.

This is the one definition of every field (docs/design.md, "The trial record"): ``pipeline``
builds these objects and writes them with :func:`records.files.write_record`; ``analysis``,
``pipeline.campaign.status`` and the sweeper's resume check read them with
:func:`records.files.read_record`. The JSON form follows :mod:`records.codec`: fields without a
default are always written; fields with a default (for example those added after schema
version 1, or those a compact copy leaves out) are optional.

Array shapes name their dimensions: ``T`` is the planning horizon (S4), read from the record
itself (every plan and every list of ellipsoids of one record has the same ``T``); ``n_out`` and
``n_in`` are the GP's output and input dimensions (S3). A trajectory's arrays are
``(n_steps, S + 1, 2)``.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np

from records import codec
from records.codec import shaped, sized

SCHEMA_VERSION = 1
"""Version of the record and manifest format; a reader refuses any other."""

STATUS_OK: Final = "ok"
STATUS_FAILED: Final = "failed"
STATUSES = (STATUS_OK, STATUS_FAILED)
Status = Literal["ok", "failed"]

PLAN_FEASIBLE = "feasible"
"""``plan_status`` of a step whose new plan was stored (S6.2); the others are ``"shifted"``
(an earlier feasible plan's next control) and ``"stop"`` (the safety stop)."""


@dataclass(frozen=True, order=True)
class TrialKey:
    """Where a trial sits in the grid (S1): environment x behaviour x planner x trial."""

    env: str
    human: str
    planner: str
    trial: int

    @property
    def pair_key(self) -> tuple[str, str, int]:
        """The planner-independent key that pairs trials for the signed-rank tests (S1.5)."""
        return (self.env, self.human, self.trial)

    @property
    def condition(self) -> tuple[str, str]:
        """The (env, behaviour) condition of this trial."""
        return (self.env, self.human)

    @property
    def label(self) -> str:
        """``env/human/planner/trial_kk``: the trial's directory under the results folder."""
        return f"{self.env}/{self.human}/{self.planner}/trial_{self.trial:02d}"

    def __str__(self) -> str:
        return self.label


@dataclass(frozen=True)
class TrialError:
    """Why a trial failed."""

    type: str
    message: str
    traceback: str


def utc_now() -> str:
    """Current time as ISO 8601 UTC with millisecond precision (the records' timestamps)."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


@dataclass(frozen=True)
class Provenance:
    """Code version, packages, machine and timing of a trial."""

    git_commit: str | None
    git_dirty: bool | None
    packages: Mapping[str, str | None]
    """Distribution -> version (None: not installed)."""
    python: str | None
    platform: str | None
    hostname: str | None
    started_at: str | None
    """ISO 8601 UTC."""
    finished_at: str | None
    wall_time_s: float | None
    machine: str | None = None


@dataclass(frozen=True)
class GPHyperparameters:
    """Fitted ARD squared-exponential hyper-parameters, one set per output (S3)."""

    signal_variance: np.ndarray = field(metadata=shaped("n_out"))
    lengthscales: np.ndarray = field(metadata=shaped("n_out", "n_in"))
    noise_variance: np.ndarray = field(metadata=shaped("n_out"))


@dataclass(frozen=True)
class GPRecord:
    """The GP fitted once on the initial dataset (S3, S7.1)."""

    n_initial: int
    """Pairs in the initial dataset (S2.5)."""
    hyperparameters: GPHyperparameters
    dataset_sha256: str | None = None
    """SHA-256 of the initial dataset's inputs and outputs (float64 bytes): the three planners
    of one (env, behaviour, trial) must share it (S1.5). Absent in records written before it
    was added; their pairing is checked on ``n_initial`` and the hyper-parameters."""
    initial_inputs: np.ndarray | None = field(default=None, metadata=shaped("n_initial", "n_in"))
    """The initial dataset's GP inputs ``[pH, pR]`` (S2.5), the GP's training inputs before the
    trial adds its own (Fig. 4 draws them). Absent in records written before it was added."""
    initial_outputs: np.ndarray | None = field(default=None, metadata=shaped("n_initial", "n_out"))
    """The initial dataset's outputs, the human's 1-s displacements (S2.5): the report's
    displacement statistics. Absent in records written before it was added."""


@dataclass(frozen=True)
class Ellipsoid:
    """``E(c, Q) = {x : (x - c)^T Q^-1 (x - c) <= 1}`` (S4)."""

    centre: np.ndarray = field(metadata=shaped(2))
    shape: np.ndarray = field(metadata=shaped(2, 2))

    def normalised_distance(self, point: np.ndarray) -> float:
        """``(x - c)^T Q^-1 (x - c)``: below 1 inside, 0 at the centre; inf if Q is singular."""
        offset = np.asarray(point, dtype=float) - self.centre
        try:
            return float(offset @ np.linalg.solve(self.shape, offset))
        except np.linalg.LinAlgError:
            return math.inf

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` (2,) lies in the closed ellipsoid."""
        return self.normalised_distance(point) <= 1.0


@dataclass(frozen=True)
class Ellipsoids:
    """The predicted ellipsoids ``E^1..E^T`` of one step's solve (S4)."""

    position: tuple[Ellipsoid, ...] = field(metadata=sized("T"))
    velocity: tuple[Ellipsoid, ...] = field(default=(), metadata=sized("T"))
    """Left out by a compact copy (docs/records.md)."""


@dataclass(frozen=True)
class Plan:
    """The executed (stored) plan of one step (S6.2): ``pR^1..pR^T``, ``vR^1..vR^T``, ``u``."""

    robot_position: np.ndarray = field(metadata=shaped("T", 2))
    robot_velocity: np.ndarray | None = field(default=None, metadata=shaped("T", 2))
    """Left out by a compact copy."""
    control: np.ndarray | None = field(default=None, metadata=shaped("T", 2))
    """Left out by a compact copy."""


@dataclass(frozen=True)
class SolverPlan:
    """The solver's own answer of one step, feasible or not (S6.1)."""

    robot_position: np.ndarray = field(metadata=shaped("T", 2))
    control: np.ndarray = field(metadata=shaped("T", 2))


@dataclass(frozen=True)
class Collision:
    """One collision transition: a 1-s step with at least one colliding sub-step (S8).

    Judged on sub-steps 1..S of the step (index 0 is the previous step's end).
    """

    n_substeps: int
    """Colliding sub-steps (``||pR - pH|| < collision_distance``)."""
    first_time: float
    """Time within the step of the first colliding sub-step, in s."""
    min_distance: float
    """Smallest robot-human distance over the colliding sub-steps, in m."""
    max_impact_potential: float
    """Largest ``Omega(vR, vH)`` over the colliding sub-steps (S5)."""
    max_relative_speed: float
    """Largest ``||vR - vH||`` over the colliding sub-steps, in m/s."""
    safe: bool
    """``max_impact_potential <= omega_max_judged`` of the record."""


@dataclass(frozen=True)
class Step:
    """One planning step (S7.2); states at the start of the step."""

    i: int
    robot_position: np.ndarray = field(metadata=shaped(2))
    robot_velocity: np.ndarray = field(metadata=shaped(2))
    human_position: np.ndarray = field(metadata=shaped(2))
    human_velocity: np.ndarray = field(metadata=shaped(2))
    plan_status: str
    """``feasible``, ``shifted`` or ``stop`` (S6.2)."""
    solver_status: str
    """IPOPT's return status."""
    plan_time: float
    """IPOPT wall time in s (S6.1)."""
    iterations: int
    """IPOPT iterations."""
    violated: tuple[str, ...]
    """Constraints the solver's answer violates (e.g. ``ca[t=3]``)."""
    control: np.ndarray = field(metadata=shaped(2))
    """The executed control ``u``."""
    plan: Plan
    ellipsoids: Ellipsoids
    contained_position: bool
    """The human's true next position lay in ``E_p^1`` (S7 d)."""
    contained_velocity: bool
    """The human's 1-s average velocity lay in ``E_v^1`` (S7 d)."""
    collision: Collision | None
    max_violation: float = math.nan
    """Largest constraint violation of the solver's answer; left out by a compact copy."""
    human_plan_displacement: np.ndarray | None = field(default=None, metadata=shaped(2))
    """The human's planned 1-s displacement (its QP's position after the applied controls minus
    the start, S2.3), against which the report measures rebounds. Absent in older records."""
    static_substeps: int | None = None
    """Sub-steps of this step in which the human touched a static shape (S2.4: a contact, a
    stopped crossing or a projection out of the obstacle or a wall). Absent in older records."""
    solver_plan: SolverPlan | None = None
    """Left out by a compact copy."""
    protective_stop: bool | None = None
    """SSM (docs/method.md S13.5): the monitor stopped the robot this step (the executed control
    is the protective stop). Absent for the other planners and in older records."""
    protective_distance: float | None = None
    """SSM: the step's protective separation distance ``S_p`` in m. Absent otherwise."""


@dataclass(frozen=True)
class Summary:
    """Per-trial metrics (S8), a function of the steps and the trajectory
    (:func:`records.checks.summarise`)."""

    n_itr: int
    """#Itr: steps to the goal, ``loop.max_steps`` if not reached (S7.3)."""
    reached_goal: bool
    n_collisions: int
    n_safe_collisions: int
    n_unsafe_collisions: int
    plan_time_mean: float
    feasible_share: float
    min_distance: float
    """Smallest robot-human distance over every judged sub-step, in m."""
    containment_position_rate: float
    containment_velocity_rate: float
    n_initial: int
    wall_time_s: float
    n_protective_stops: int | None = None
    """SSM (S13.5): steps at which the monitor stopped the robot. Absent for the other planners
    (their steps have no ``protective_stop``) and in older records."""


@dataclass(frozen=True)
class NlpEvaluation:
    """How a trial's planner evaluated its NLP (docs/records.md): speed only, never the numbers.

    Compiled and interpreted solves are bit-identical, but an interpreted solve takes several
    times the PlanTime of a compiled one, so PlanTime is comparable only between trials that
    solved alike (``analysis.compare`` warns otherwise).
    """

    compiled_steps: int
    """Solves evaluated from the compiled library (:mod:`pipeline.method.codegen`)."""
    interpreted_steps: int
    """Solves evaluated by CasADi's interpreter."""
    reason: str = ""
    """Why some solves were interpreted (``codegen.mode=off``, no C compiler, the library not yet
    in the cache and a background compiler building it); empty when all were compiled."""

    @property
    def kind(self) -> str:
        """``compiled``, ``interpreted`` or ``mixed``."""
        if self.interpreted_steps == 0:
            return "compiled"
        return "interpreted" if self.compiled_steps == 0 else "mixed"


@dataclass(frozen=True)
class TrialRecord:
    """One trial's ``record.json``.

    An ``ok`` record has ``gp``, ``steps`` and ``summary``; a ``failed`` one has ``error`` and
    none of them.
    """

    schema_version: int
    status: Status
    error: TrialError | None
    experiment: str
    key: TrialKey
    seed: int
    """SeedSequence entropy of the trial (S1.5): planner-independent."""
    config: Mapping[str, Any]
    """The resolved config (plain JSON)."""
    config_hash: str
    """SHA-256 of ``config`` without bookkeeping keys (:func:`records.checks.config_hash`)."""
    provenance: Provenance
    omega_max_judged: float
    """Omega_max at which the collisions are judged (S8; 0.3 for CA)."""
    gp: GPRecord | None = None
    steps: tuple[Step, ...] = ()
    summary: Summary | None = None
    nlp: NlpEvaluation | None = None
    """How the NLP was evaluated (None in records written before the field existed)."""

    @property
    def ok(self) -> bool:
        """Whether the trial finished (status ``ok``) and has a summary."""
        return self.status == STATUS_OK and self.summary is not None

    @property
    def horizon(self) -> int | None:
        """The planning horizon ``T`` of the recorded plans; None without steps."""
        for step in self.steps:
            if step.plan is not None:
                return int(step.plan.robot_position.shape[0])
        return None

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``record.json`` (:mod:`records.codec`)."""
        out = codec.encode(self, TrialRecord)
        out["key"] = {"experiment": out.pop("experiment"), **out["key"]}
        return out

    @classmethod
    def from_json(cls, data: Any, path: Path) -> TrialRecord:
        """Parse a decoded ``record.json``; raises :class:`records.codec.RecordError`."""
        if not isinstance(data, Mapping):
            raise codec.RecordError(path, f"must be an object, got {type(data).__name__}")
        version = data.get("schema_version")
        if version != SCHEMA_VERSION:
            raise codec.RecordError(
                path, f"key 'schema_version' is {version!r}; this code reads {SCHEMA_VERSION}"
            )
        flat = dict(data)
        key = flat.get("key")
        if isinstance(key, Mapping) and "experiment" in key:
            flat["key"] = {k: v for k, v in key.items() if k != "experiment"}
            flat["experiment"] = key["experiment"]
        record: TrialRecord = codec.decode(cls, flat, path)
        if record.status == STATUS_FAILED and record.error is None:
            raise codec.RecordError(path, "key 'error' is null in a failed record")
        if record.status == STATUS_OK and (record.summary is None or record.gp is None):
            missing = "summary" if record.summary is None else "gp"
            raise codec.RecordError(path, f"key '{missing}' is missing in an ok record")
        return record


@dataclass(frozen=True)
class Trajectory:
    """The sub-step trajectory of a trial (``trajectory.npz``, S2.4).

    Index 0 of a step is its start state, 1..S the sub-steps that safety is judged on (S8).
    """

    human_position: np.ndarray = field(metadata=shaped("n_steps", "S1", 2))
    human_velocity: np.ndarray = field(metadata=shaped("n_steps", "S1", 2))
    robot_position: np.ndarray = field(metadata=shaped("n_steps", "S1", 2))
    robot_velocity: np.ndarray = field(metadata=shaped("n_steps", "S1", 2))
    time: np.ndarray = field(metadata=shaped("S1"))
    """Time within a step, in s."""

    @property
    def n_steps(self) -> int:
        """Number of recorded 1-s steps."""
        return int(self.human_position.shape[0])

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """Name -> array, as stored in the ``.npz``."""
        return {name: getattr(self, name) for name in TRAJECTORY_ARRAYS}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, Any], path: Path) -> Trajectory:
        """Check the arrays of a ``trajectory.npz``; raises :class:`records.codec.RecordError`."""
        missing = [name for name in TRAJECTORY_ARRAYS if name not in arrays]
        if missing:
            raise codec.RecordError(path, f"missing arrays {missing}")
        extra = sorted(set(arrays) - set(TRAJECTORY_ARRAYS))
        if extra:
            raise codec.RecordError(path, f"unknown arrays {extra}")
        trajectory: Trajectory = codec.decode(cls, dict(arrays), path)
        return trajectory


TRAJECTORY_ARRAYS = ("human_position", "human_velocity", "robot_position", "robot_velocity", "time")


@dataclass(frozen=True)
class Manifest:
    """``DIR/manifest.json``: every trial a sweep expects, and the config they share."""

    schema_version: int
    experiment: str
    created_at: str | None
    git_commit: str | None
    trials: tuple[TrialKey, ...]
    config: Mapping[str, Any] | None = None
    """The config entries every trial of the sweep shares (bookkeeping keys left out), against
    which a later sweep into the same folder is checked. Absent in older manifests."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``manifest.json``."""
        return codec.encode(self)

    @classmethod
    def from_json(cls, data: Any, path: Path) -> Manifest:
        """Parse a decoded ``manifest.json``; raises :class:`records.codec.RecordError`."""
        if isinstance(data, Mapping) and data.get("schema_version") != SCHEMA_VERSION:
            raise codec.RecordError(
                path,
                f"key 'schema_version' is {data.get('schema_version')!r}; "
                f"this code reads {SCHEMA_VERSION}",
            )
        manifest: Manifest = codec.decode(cls, data, path)
        return manifest
