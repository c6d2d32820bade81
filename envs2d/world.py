"""The continuous pymunk world of one trial: obstacle, walls, human and robot (S2.4).

One call of :meth:`World.step` is one 1-s environment step: the human's reference (S2.2) and QP
(S2.3) from the state at the start of the step, then ``S = 100`` physics sub-steps.

Noise (S2.4). The Brownian position noise ``N(0, sigma^2 dt)`` per axis and sub-step is applied as
a position jump of the human, followed by a projection out of any static shape it overlaps (found
with pymunk's shape query: the jump is undone along the contact normal only, so the tangential
part of the noise is kept). Velocities therefore carry no noise at all. The alternative of turning
the jump into a velocity impulse for one sub-step was rejected: at ``sigma sqrt(dt) / dt ~ 0.5 m/s``
the impulse is five times the human's walking speed, and whatever part of it a contact absorbs
cannot be removed afterwards without leaving a spurious velocity away from the wall. The same
projection also runs after every physics sub-step, so the recorded human circle never overlaps a
static shape, not even by pymunk's collision slop.

Tunnelling. pymunk has no continuous collision detection: a fast sub-step (a behaviour with a huge
weight can drive the human at several m/s) could carry the circle's centre past the middle of a
wall or of the obstacle, and both pymunk and the projection would then push it out on the far side.
So after every move (noise jump and physics sub-step) the centre's path is checked with a
segment query; if it entered a static shape, the human is put back at the entry point, one radius
off the face, with its velocity into the face removed. Ordinary contacts never trigger this: the
centre of a circle that only touches a face stays outside it.

Robot (S2.4). A kinematic body whose sensor circle touches only the human: its velocity is set at
the start of the step and kept constant, and contact with the human is detected through
``space.on_collision`` but never processed, so neither body is pushed. The sensor radius is
``contact_distance - human_radius``, so a contact flag means ``||pR - pH|| < contact_distance``
(S8's collision distance) at the positions of that sub-step's collision pass. S8's collisions are
judged on the recorded distances, not on these flags.

Both queries (projection and crossing) are skipped where the human's circle, or the centre's
path, is clear of every static box by more than 1e-6 m: there they cannot find anything, so
this broad phase changes no result (``World.broad_phase``; the tests compare it with querying
at every sub-step).

Without static shapes (``solid_obstacles = False``, the original's world) none of this applies:
the human is integrated as the original integrates it (envs2d.original_sde) and clipped into the
box, the robot moves exactly (``World._step_without_shapes``).

Integration order per sub-step: noise jump and projection, then ``space.step(dt)`` (pymunk
integrates positions, detects contacts, then integrates velocities with the applied force), then
the projection, then recording.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pymunk

from envs2d.behaviour import HumanBehaviour
from envs2d.environment import Environment, ObstacleBox
from envs2d.grid import FloatArray, Grid, GridParams
from envs2d.human_qp import HumanPlan, HumanQPParams, solve_human_qp
from envs2d.mdp import MDPParams, Policy, solve_policy
from envs2d.original_sde import original_human_path
from envs2d.reference import Reference, ReferenceParams, reference_trajectory

_HUMAN_COLLISION_TYPE = 1
_ROBOT_COLLISION_TYPE = 2
_STATIC_COLLISION_TYPE = 3
_STATIC_CATEGORY = 0b001
_HUMAN_CATEGORY = 0b010
_ROBOT_CATEGORY = 0b100
_STATIC_QUERY_FILTER = pymunk.ShapeFilter(categories=_HUMAN_CATEGORY, mask=_STATIC_CATEGORY)
#: Clearance (m) beyond which the broad phase skips pymunk's queries; far above any rounding.
_BROAD_PHASE_MARGIN = 1e-6


@dataclass(frozen=True)
class WorldParams:
    """Every number of the simulated world (S1.1, S2.1 - S2.4)."""

    grid: GridParams = field(default_factory=GridParams)
    """The cell grid and hence the hard box (S1.1)."""
    mdp: MDPParams = field(default_factory=MDPParams)
    """Rewards and stopping rule of the MDP (S1.1, S2.1)."""
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    """Timing of the reference trajectory (S2.2)."""
    qp: HumanQPParams = field(default_factory=HumanQPParams)
    """Discretisation of the human's QP (S2.3)."""
    human_mass: float = 0.5
    """``mH`` in kg, of both the QP model and the pymunk body (S2.3, S2.4)."""
    human_radius: float = 0.01
    """Radius of the human's circle for contact with obstacle and walls, in m (S2.4: "small").
    It is below the half-width of a cell (0.025 m), so the centres of the MDP path stay
    reachable."""
    contact_distance: float = 0.05
    """Robot-human contact distance in m (S8's collision distance); the robot's sensor radius is
    ``contact_distance - human_radius``."""
    noise_sigma: float = 0.05
    """Brownian position noise in m per sqrt(s), per axis (S2.4)."""
    substep: float = 0.01
    """Physics sub-step in s (S2.4)."""
    substeps_per_step: int = 100
    """Sub-steps per 1-s environment step (S2.4)."""
    wall_thickness: float = 0.5
    """Thickness of the four static walls outside the box, in m (geometry only; any value well
    above the noise jumps of ~5 mm works, and crossings are caught anyway)."""
    collision_slop: float = 1e-5
    """pymunk's allowed overlap in m (its default of 0.1 is meant for pixels, not metres)."""
    solver_iterations: int = 10
    """pymunk's contact solver iterations (its default)."""
    max_projection_passes: int = 4
    """Projection passes out of static shapes per call (a corner needs two)."""
    solid_obstacles: bool = True
    """S2.4: the obstacle and the four walls are solid static shapes. ``False`` is the original
    implementation's world (ORIGINAL 2.4, S11 item 1): no static shape at all, the obstacle
    shapes only the MDP, the human is integrated as the original integrates it (SRI2 on its
    0.02-s grid, envs2d.original_sde) and its state is clipped into the box after every step."""
    clip_margin: float = 1e-5
    """ORIGINAL 2.4: with ``solid_obstacles = False``, positions are clipped into the box shrunk
    by this margin (and the robot, when the caller asks for it, into its own box)."""
    qp_box_margin: float | None = 0.01
    """S2.3 (``fidelity.human_plan``): the human's QP keeps every planned position in the box
    shrunk by this margin (by default the human's radius: where the solid world lets its centre
    go), or plans without bounds (None, the first version of S2.3). With solid
    walls, a plan through a wall is stopped by it and the rest of the open-loop controls then
    throw the human back (docs/fidelity.md, "Why H-Away-R differed")."""
    qp_obstacle: bool = True
    """S2.3 (``fidelity.human_plan``): the human's QP keeps every planned position out of the
    obstacle grown by ``human_radius``, one face per step (:func:`envs2d.human_qp.position_bounds`),
    or does not know the obstacle (False)."""
    track_plan_on_contact: bool = True
    """S2.4 (``fidelity.human_plan``): once a static shape has changed the human's velocity in a
    step (a contact, or a stopped crossing), the rest of the step's forces add what brings the
    velocity back to the plan's at every sub-step, so a blocked motion is never turned into a
    push away from the shape (True); or the controls stay open loop (False, the first version
    of S2.4). Steps without such a contact are the same either way."""
    original_substeps_per_interval: int = 2
    """ORIGINAL 2.4: with ``solid_obstacles = False``, the human is integrated on the original's
    grid of ``dt_env = 0.02`` s, ``substep`` times this (envs2d.original_sde)."""
    velocity_clip: float = 100.0 - 1e-5
    """ORIGINAL 2.4: with ``solid_obstacles = False``, each human velocity component is clipped
    to +-this after every step (it never binds: the human walks at ~0.1 m/s)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.human_radius < self.contact_distance:
            raise ValueError(
                f"need 0 < human_radius ({self.human_radius}) < contact_distance "
                f"({self.contact_distance})"
            )
        if self.noise_sigma < 0.0:
            raise ValueError(f"noise_sigma must be >= 0, got {self.noise_sigma}")
        duration = self.substeps_per_step * self.substep
        if not math.isclose(duration, self.qp.applied_duration):
            raise ValueError(
                f"substeps_per_step * substep ({duration}) must equal the QP's applied duration "
                f"({self.qp.applied_duration})"
            )
        if (
            self.original_substeps_per_interval < 1
            or self.substeps_per_step % self.original_substeps_per_interval != 0
        ):
            raise ValueError(
                f"original_substeps_per_interval ({self.original_substeps_per_interval}) must "
                f"divide substeps_per_step ({self.substeps_per_step})"
            )
        if self.substeps_per_step % self.qp.n_applied != 0:
            raise ValueError(
                f"substeps_per_step ({self.substeps_per_step}) must be a multiple of the "
                f"{self.qp.n_applied} applied QP controls"
            )

    @property
    def step_duration(self) -> float:
        """Duration of one environment step in s (1 s by default)."""
        return self.substeps_per_step * self.substep

    @property
    def substeps_per_control(self) -> int:
        """Sub-steps during which one QP control is held (10 by default)."""
        return self.substeps_per_step // self.qp.n_applied


@dataclass(frozen=True)
class WorldState:
    """Positions and velocities of both agents, each shape ``(2,)``."""

    human_position: FloatArray
    human_velocity: FloatArray
    robot_position: FloatArray
    robot_velocity: FloatArray


@dataclass(frozen=True)
class StepTrajectory:
    """The sub-step trajectory of one environment step (S2.4, S8).

    Index 0 is the state at the start of the step, index ``i`` (1..S) the state after sub-step
    ``i``. Safety (S8) is judged on indices 1..S.

    Attributes
    ----------
    time : ndarray, shape (S + 1,)
        Time since the start of the step, in s.
    human_position, human_velocity, robot_position, robot_velocity : ndarray, shape (S + 1, 2)
        The recorded states.
    contact : ndarray of bool, shape (S + 1,)
        Whether pymunk detected robot-human contact during sub-step ``i``; ``contact[0]`` is False.
    static_contact : ndarray of bool, shape (S + 1,)
        Whether the human touched a static shape during sub-step ``i`` (a pymunk contact, a
        stopped crossing, or a projection out of the shape); ``static_contact[0]`` is False.
    human_plan : HumanPlan
        The human's QP solution of this step (S2.3); its first controls were applied.
    reference : Reference
        The reference trajectory of this step (S2.2).
    """

    time: FloatArray
    human_position: FloatArray
    human_velocity: FloatArray
    robot_position: FloatArray
    robot_velocity: FloatArray
    contact: npt.NDArray[np.bool_]
    static_contact: npt.NDArray[np.bool_]
    human_plan: HumanPlan = field(repr=False)
    reference: Reference = field(repr=False)


class World:
    """The pymunk world of one trial (S2.4).

    Parameters
    ----------
    environment : Environment
        Obstacle and human goal (S1.2).
    behaviour : HumanBehaviour
        The human's cost terms (S1.3).
    rng : numpy.random.Generator
        Source of every noise draw; the world never touches a global RNG (S1.5).
    params : WorldParams, optional
        Every number of the world; the values of docs/method.md if omitted.
    policy : Policy, optional
        A policy already solved for ``environment`` on ``params.grid``; solved here if omitted.

    Notes
    -----
    Call :meth:`reset` before the first :meth:`step`.
    """

    broad_phase: bool = True
    """Skip pymunk's static queries where no static box is near: speed only, the same result
    (``False`` queries at every sub-step; the tests compare the two)."""

    def __init__(
        self,
        environment: Environment,
        behaviour: HumanBehaviour,
        rng: np.random.Generator,
        params: WorldParams | None = None,
        policy: Policy | None = None,
    ) -> None:
        self.params = params if params is not None else WorldParams()
        self.environment = environment
        self.behaviour = behaviour
        self.grid = Grid(self.params.grid)
        self.policy = (
            policy if policy is not None else solve_policy(self.grid, environment, self.params.mdp)
        )
        self._weights = behaviour.weights()
        self._qp = self.params.qp
        if self.params.qp_box_margin is not None:
            low, high = self.grid.box
            margin = self.params.qp_box_margin
            self._qp = dataclasses.replace(self._qp, position_box=(low + margin, high - margin))
        if self.params.qp_obstacle:
            box, grow = environment.obstacle_box(self.grid), self.params.human_radius
            self._qp = dataclasses.replace(
                self._qp, obstacle=(box.x0 - grow, box.x1 + grow, box.y0 - grow, box.y1 + grow)
            )
        self._rng = rng
        self._space: pymunk.Space | None = None
        self._human, self._human_shape, self._robot, self._robot_shape = self._make_agents()
        self._static_shapes: list[pymunk.Shape] = []
        self._static_bounds: list[tuple[float, float, float, float]] = []
        self._contact = False
        self._static_contact = False

    # ----------------------------------------------------------------------------------------
    # construction

    def reset(
        self,
        human_position: npt.ArrayLike,
        human_velocity: npt.ArrayLike,
        robot_position: npt.ArrayLike,
        robot_velocity: npt.ArrayLike,
    ) -> None:
        """Build a fresh space and place both agents (S2.4, S2.5).

        Parameters
        ----------
        human_position, human_velocity : array_like, shape (2,)
            The human's state; the position must leave the human's circle clear of every
            static shape.
        robot_position, robot_velocity : array_like, shape (2,)
            The robot's state (S2.5: ``(0.4, 0.0)`` at rest).

        Raises
        ------
        ValueError
            If the human's circle would overlap the obstacle or a wall.
        """
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = self.params.collision_slop
        space.iterations = self.params.solver_iterations
        boxes = self._static_box_list() if self.params.solid_obstacles else []
        self._static_bounds = [(b.x0, b.x1, b.y0, b.y1) for b in boxes]
        self._static_shapes = [self._add_static_box(space, box) for box in boxes]
        for shape in self._static_shapes:
            shape.filter = pymunk.ShapeFilter(categories=_STATIC_CATEGORY, mask=_HUMAN_CATEGORY)
            shape.collision_type = _STATIC_COLLISION_TYPE
            shape.elasticity = 0.0
            shape.friction = 0.0
        # Fresh bodies for a fresh space: nothing (cached impulses, arbiters) survives a reset.
        self._human, self._human_shape, self._robot, self._robot_shape = self._make_agents()
        self._human.position = _vec(human_position)
        self._human.velocity = _vec(human_velocity)
        self._robot.position = _vec(robot_position)
        self._robot.velocity = _vec(robot_velocity)
        space.add(self._human, self._human_shape, self._robot, self._robot_shape)
        space.on_collision(
            _HUMAN_COLLISION_TYPE,
            _ROBOT_COLLISION_TYPE,
            begin=self._on_robot_contact,
            pre_solve=self._on_robot_contact,
        )
        space.on_collision(
            _HUMAN_COLLISION_TYPE,
            _STATIC_COLLISION_TYPE,
            begin=self._on_static_contact,
            pre_solve=self._on_static_contact,
        )
        self._space = space
        if self._static_penetration() < 0.0:
            raise ValueError(
                f"human position {tuple(self._human.position)} overlaps the obstacle or a wall"
            )

    def _make_agents(self) -> tuple[pymunk.Body, pymunk.Circle, pymunk.Body, pymunk.Circle]:
        """The human's dynamic circle and the robot's kinematic sensor circle (S2.4)."""
        human = pymunk.Body(self.params.human_mass, math.inf)  # no rotation
        human_shape = pymunk.Circle(human, self.params.human_radius)
        human_shape.collision_type = _HUMAN_COLLISION_TYPE
        human_shape.filter = pymunk.ShapeFilter(
            categories=_HUMAN_CATEGORY, mask=_STATIC_CATEGORY | _ROBOT_CATEGORY
        )
        human_shape.elasticity = 0.0
        human_shape.friction = 0.0
        robot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        robot_shape = pymunk.Circle(robot, self.params.contact_distance - self.params.human_radius)
        robot_shape.collision_type = _ROBOT_COLLISION_TYPE
        robot_shape.sensor = True
        # The robot ignores obstacles and walls (S2.4): its shape only meets the human.
        robot_shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY, mask=_HUMAN_CATEGORY)
        return human, human_shape, robot, robot_shape

    def _static_box_list(self) -> list[ObstacleBox]:
        """The four walls outside the box and the obstacle (S1.2, S2.4)."""
        low, high = self.grid.box
        t = self.params.wall_thickness
        return [
            ObstacleBox(low - t, high + t, low - t, low),  # bottom wall
            ObstacleBox(low - t, high + t, high, high + t),  # top wall
            ObstacleBox(low - t, low, low, high),  # left wall
            ObstacleBox(high, high + t, low, high),  # right wall
            self.environment.obstacle_box(self.grid),  # the obstacle (S1.2)
        ]

    @staticmethod
    def _add_static_box(space: pymunk.Space, box: ObstacleBox) -> pymunk.Shape:
        corners = [(box.x0, box.y0), (box.x1, box.y0), (box.x1, box.y1), (box.x0, box.y1)]
        shape = pymunk.Poly(space.static_body, corners, radius=0.0)
        space.add(shape)
        return shape

    def _near_static(self, x0: float, y0: float, x1: float, y1: float, reach: float) -> bool:
        """Whether the box spanned by two points, grown by ``reach`` and a margin, meets a static
        box: the broad phase of :meth:`_stop_at_static_crossing` (the segment between the
        points, reach 0) and :meth:`_project_out_of_static_shapes` (the circle: both points its
        centre, reach its radius). Where it says no, pymunk's query cannot find anything.
        """
        if not self.broad_phase:
            return True
        grow = reach + _BROAD_PHASE_MARGIN
        lo_x, hi_x = (x0 - grow, x1 + grow) if x0 <= x1 else (x1 - grow, x0 + grow)
        lo_y, hi_y = (y0 - grow, y1 + grow) if y0 <= y1 else (y1 - grow, y0 + grow)
        for bx0, bx1, by0, by1 in self._static_bounds:  # plain floats: ~3x faster than boxes
            if bx0 < hi_x and lo_x < bx1 and by0 < hi_y and lo_y < by1:
                return True
        return False

    # ----------------------------------------------------------------------------------------
    # state

    @property
    def space(self) -> pymunk.Space:
        """The pymunk space (after :meth:`reset`)."""
        if self._space is None:
            raise RuntimeError("World.reset must be called before the world is used")
        return self._space

    @property
    def state(self) -> WorldState:
        """The current state of both agents."""
        return WorldState(
            human_position=np.array(self._human.position),
            human_velocity=np.array(self._human.velocity),
            robot_position=np.array(self._robot.position),
            robot_velocity=np.array(self._robot.velocity),
        )

    # ----------------------------------------------------------------------------------------
    # one environment step

    def step(
        self,
        robot_velocity: npt.ArrayLike,
        robot_acceleration: npt.ArrayLike | None = None,
        robot_box: tuple[float, float, float] | None = None,
    ) -> StepTrajectory:
        """Advance the world by one environment step (S2.2 - S2.4).

        Parameters
        ----------
        robot_velocity : array_like, shape (2,)
            The robot's velocity for the whole step (the planner's ``vR + u``, S2.4, S6.2), or,
            with ``robot_acceleration``, its velocity at the start of the step.
        robot_acceleration : array_like, shape (2,), optional
            ORIGINAL 2.4: a constant robot acceleration over the step (exact double integrator:
            the robot ends at ``p + v + a/2`` with velocity ``v + a``). Each sub-step moves the
            kinematic body with its mid-sub-step velocity, so the recorded positions are exact.
        robot_box : (low, high, speed), optional
            ORIGINAL 2.4: after the step, clip the robot's position into ``[low, high]^2`` and
            each velocity component to ``+-speed``.

        Returns
        -------
        StepTrajectory
            The ``S + 1`` recorded states of both agents.
        """
        p = self.params
        start = self.state
        plan, reference = self._plan_human_step(start)
        self._robot.velocity = _vec(robot_velocity)
        start_velocity = np.asarray(robot_velocity, dtype=float)
        acceleration = None if robot_acceleration is None else np.asarray(robot_acceleration, float)
        n = p.substeps_per_step
        noise = self._rng.normal(0.0, p.noise_sigma * math.sqrt(p.substep), size=(n, 2))
        if not p.solid_obstacles:
            return self._step_without_shapes(
                plan, reference, noise, start_velocity, acceleration, robot_box
            )
        states, contact, static_contact = self._solid_substeps(
            plan, noise, start.human_velocity, start_velocity, acceleration
        )
        if robot_box is not None:
            self._clip_robot(*robot_box)
        self._record(states, n)
        return self._trajectory(states, contact, static_contact, plan, reference)

    def _plan_human_step(self, start: WorldState) -> tuple[HumanPlan, Reference]:
        """The human's reference (S2.2) and QP solution (S2.3) from the step's start state."""
        p = self.params
        reference = reference_trajectory(self.policy, start.human_position, p.reference)
        plan = solve_human_qp(
            self._weights,
            reference,
            start.human_position,
            start.human_velocity,
            start.robot_position,
            p.human_mass,
            self._qp,
        )
        return plan, reference

    def _solid_substeps(
        self,
        plan: HumanPlan,
        noise: FloatArray,
        human_velocity: FloatArray,
        robot_velocity: FloatArray,
        robot_acceleration: FloatArray | None,
    ) -> tuple[FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """The ``S`` physics sub-steps of one step among the static shapes (S2.4).

        Each sub-step: the robot's mid-sub-step velocity, the noise jump, the physics sub-step
        with the plan's force (tracked once a static shape has blocked the human), the robot's
        end-of-sub-step velocity, the record. ``human_velocity`` is the human's at the start of
        the step, where the plan's velocity starts. Returns the recorded states (``(4, S + 1,
        2)``: human position, velocity, robot position, velocity) and the robot and static
        contact flags of :class:`StepTrajectory`.
        """
        p = self.params
        n = p.substeps_per_step
        jumps = [(float(x), float(y)) for x, y in noise]  # as _vec would give, once per step
        forces = [_vec(u) for u in plan.applied_controls]
        states = np.empty((4, n + 1, 2))
        contact = np.zeros(n + 1, dtype=bool)
        static_contact = np.zeros(n + 1, dtype=bool)
        # The plan's velocity, as the open-loop forces would make it (S2.4: tracked once a static
        # shape has changed the human's velocity in this step).
        planned_velocity = human_velocity.copy()
        tracking = False
        self._record(states, 0)
        for i in range(n):
            self._accelerate_robot(robot_velocity, robot_acceleration, i + 0.5)
            touched = self._noise_jump(jumps[i])
            force = forces[i // p.substeps_per_control]
            blocked, moved = self._physics_substep(force, planned_velocity if tracking else None)
            planned_velocity += np.asarray(force) * (p.substep / p.human_mass)
            tracking |= blocked and p.track_plan_on_contact
            contact[i + 1] = self._contact
            static_contact[i + 1] = touched | moved
            self._accelerate_robot(robot_velocity, robot_acceleration, i + 1)
            self._record(states, i + 1)
        return states, contact, static_contact

    def _accelerate_robot(
        self, velocity: FloatArray, acceleration: FloatArray | None, substeps: float
    ) -> None:
        """ORIGINAL 2.4: with an acceleration, the robot's velocity ``substeps`` sub-steps into the
        step (at mid-sub-step while it moves: an exact quadratic path); else it stays as set."""
        if acceleration is not None:
            self._robot.velocity = _vec(velocity + acceleration * substeps * self.params.substep)

    def _noise_jump(self, jump: tuple[float, float]) -> bool:
        """The sub-step's Brownian position jump, kept out of the static shapes (module notes).

        Returns whether a static shape stopped or moved the human.
        """
        before_noise = self._human.position
        self._human.position = before_noise + jump
        touched = self._stop_at_static_crossing(before_noise, stop_velocity=False)
        touched |= self._project_out_of_static_shapes()
        return touched

    def _physics_substep(
        self, force: tuple[float, float], planned_velocity: FloatArray | None
    ) -> tuple[bool, bool]:
        """One ``space.step`` under the plan's force, then the crossing check and projection.

        With ``planned_velocity`` the force also restores the plan's velocity
        (:meth:`_tracking_force`). Returns whether a static shape blocked the human's motion (a
        pymunk contact or a stopped crossing) and whether it touched one at all (also a
        projection out of it).
        """
        before_step = self._human.position
        if planned_velocity is None:
            self._human.force = force
        else:
            self._human.force = self._tracking_force(force, planned_velocity)
        self._contact = False
        self._static_contact = False
        self.space.step(self.params.substep)
        blocked = self._static_contact
        blocked |= self._stop_at_static_crossing(before_step, stop_velocity=True)
        return blocked, blocked | self._project_out_of_static_shapes()

    def _trajectory(
        self,
        states: FloatArray,
        contact: npt.NDArray[np.bool_],
        static_contact: npt.NDArray[np.bool_],
        plan: HumanPlan,
        reference: Reference,
    ) -> StepTrajectory:
        """The :class:`StepTrajectory` of recorded ``states`` (``(4, S + 1, 2)``)."""
        return StepTrajectory(
            time=self._substep_times(),
            human_position=states[0],
            human_velocity=states[1],
            robot_position=states[2],
            robot_velocity=states[3],
            contact=contact,
            static_contact=static_contact,
            human_plan=plan,
            reference=reference,
        )

    def _substep_times(self) -> FloatArray:
        """Time since the start of the step of each recorded state, shape ``(S + 1,)``."""
        return self.params.substep * np.arange(self.params.substeps_per_step + 1, dtype=float)

    def _tracking_force(
        self, force: tuple[float, float], planned_velocity: FloatArray
    ) -> tuple[float, float]:
        """The plan's force plus what restores the plan's velocity within one sub-step (S2.4).

        A static shape that stopped part of the motion leaves the velocity short of the plan's;
        open loop, the rest of the plan's controls (meant to brake the motion the plan counted
        on) would then drive the human away from the shape. Restoring the planned velocity
        keeps the human against the shape for as long as its plan heads into it, and lets it
        move on with its plan afterwards.
        """
        gain = self.params.human_mass / self.params.substep
        vx, vy = self._human.velocity
        return (
            force[0] + gain * (float(planned_velocity[0]) - vx),
            force[1] + gain * (float(planned_velocity[1]) - vy),
        )

    def _step_without_shapes(
        self,
        plan: HumanPlan,
        reference: Reference,
        noise: FloatArray,
        robot_velocity: FloatArray,
        robot_acceleration: FloatArray | None,
        robot_box: tuple[float, float, float] | None,
    ) -> StepTrajectory:
        """One step of the original's world (``solid_obstacles = False``, ORIGINAL 2.4).

        Nothing in it is solid, so pymunk has nothing to resolve: the human is integrated as the
        original integrates it (:func:`envs2d.original_sde.original_human_path`: SRI2 on the
        original's grid, the whole plan's controls held by the original's zero-order hold), the
        robot moves exactly (constant velocity, or ``robot_acceleration`` as in :meth:`step`),
        and a contact flag is ``||pR - pH|| < contact_distance`` at the recorded instant. Then
        the original's clipping (:meth:`_clip_human`, ``robot_box``).
        """
        p = self.params
        start = self.state
        n = p.substeps_per_step
        human_position, human_velocity = original_human_path(
            start.human_position,
            start.human_velocity,
            plan.controls,
            self._qp.step,
            p.human_mass,
            p.step_duration,
            noise,
            p.original_substeps_per_interval,
        )
        robot_position, robot_velocity_path = self._exact_robot_path(
            start.robot_position, robot_velocity, robot_acceleration
        )
        distance = np.linalg.norm(robot_position - human_position, axis=1)
        contact = distance < p.contact_distance
        contact[0] = False
        self._human.position = _vec(human_position[-1])
        self._human.velocity = _vec(human_velocity[-1])
        self._robot.position = _vec(robot_position[-1])
        self._robot.velocity = _vec(robot_velocity_path[-1])
        self._clip_human()
        if robot_box is not None:
            self._clip_robot(*robot_box)
        states = np.stack([human_position, human_velocity, robot_position, robot_velocity_path])
        self._record(states, n)
        return self._trajectory(states, contact, np.zeros(n + 1, dtype=bool), plan, reference)

    def _exact_robot_path(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """The robot's exact positions and velocities at the sub-step instants, ``(S + 1, 2)``
        each: constant velocity, or the constant ``acceleration`` of :meth:`step`."""
        time = self._substep_times()
        acceleration = np.zeros(2) if acceleration is None else acceleration
        positions = position + np.outer(time, velocity) + 0.5 * np.outer(time**2, acceleration)
        return positions, velocity + np.outer(time, acceleration)

    def _clip_human(self) -> None:
        """ORIGINAL 2.4: clip the human's state into the box (the world without static shapes)."""
        low, high = self.grid.box
        margin, speed = self.params.clip_margin, self.params.velocity_clip
        self._human.position = _vec(np.clip(self._human.position, low + margin, high - margin))
        self._human.velocity = _vec(np.clip(self._human.velocity, -speed, speed))

    def _clip_robot(self, low: float, high: float, speed: float) -> None:
        """ORIGINAL 2.4: clip the robot's state into its box after the step."""
        self._robot.position = _vec(np.clip(self._robot.position, low, high))
        self._robot.velocity = _vec(np.clip(self._robot.velocity, -speed, speed))

    def _record(self, states: FloatArray, index: int) -> None:
        states[0, index] = tuple(self._human.position)
        states[1, index] = tuple(self._human.velocity)
        states[2, index] = tuple(self._robot.position)
        states[3, index] = tuple(self._robot.velocity)

    def _on_robot_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # Detected only, never resolved (S2.4); the sensor flag already prevents a response.
        arbiter.process_collision = False
        self._contact = True

    def _on_static_contact(
        self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object
    ) -> None:
        # Resolved as usual (the shapes are solid); only noted, for S2.4's tracking.
        self._static_contact = True

    def _static_penetration(self) -> float:
        """Signed distance (< 0: overlap) of the deepest overlap with a static shape, or 0."""
        self.space.reindex_shapes_for_body(self._human)
        deepest = 0.0
        for info in self.space.shape_query(self._human_shape):
            if info.shape in self._static_shapes:
                for point in info.contact_point_set.points:
                    deepest = min(deepest, point.distance)
        return deepest

    def _stop_at_static_crossing(self, start: pymunk.Vec2d, stop_velocity: bool) -> bool:
        """Undo a move whose centre path entered a static shape (see module notes).

        The centre of a contained circle never enters a static shape, so if the segment from
        ``start`` to the current centre does, the move crossed a face (at speed, a sub-step
        can carry the centre past the middle of a shape, and a projection would then push it
        out on the far side). The centre is put back at the entry point, ``human_radius`` off
        the face, and the velocity component into the face is removed.
        """
        end = self._human.position
        if end == start or not self._near_static(start.x, start.y, end.x, end.y, 0.0):
            return False
        hit = self.space.segment_query_first(start, end, 0.0, _STATIC_QUERY_FILTER)
        if hit is None:
            return False
        self._human.position = hit.point + hit.normal * self.params.human_radius
        if not stop_velocity:
            return True
        inward = min(0.0, self._human.velocity.dot(hit.normal))
        self._human.velocity = self._human.velocity - hit.normal * inward
        return True

    def _project_out_of_static_shapes(self) -> bool:
        """Move the human out of any static shape along the contact normal (see module notes).

        Returns whether it was moved.
        """
        space = self.space
        radius = self.params.human_radius
        moved = False
        for _ in range(self.params.max_projection_passes):
            space.reindex_shapes_for_body(self._human)
            centre = self._human.position
            if not self._near_static(centre.x, centre.y, centre.x, centre.y, radius):
                return moved
            deepest_distance = 0.0
            normal = pymunk.Vec2d(0.0, 0.0)
            for info in space.shape_query(self._human_shape):
                if info.shape not in self._static_shapes:
                    continue
                for point in info.contact_point_set.points:
                    if point.distance < deepest_distance:
                        deepest_distance = point.distance
                        normal = info.contact_point_set.normal
            if deepest_distance >= 0.0:
                return moved
            # The normal points from the human into the static shape; distance < 0 is the depth.
            self._human.position = self._human.position + normal * deepest_distance
            moved = True
        space.reindex_shapes_for_body(self._human)
        return moved


def _vec(value: npt.ArrayLike) -> tuple[float, float]:
    x, y = np.asarray(value, dtype=float)
    return float(x), float(y)
