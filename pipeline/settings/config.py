"""From a composed Hydra config to the typed settings of one trial (S9).

The frozen dataclasses of ``envs2d`` and ``pipeline`` are the schema: every config block is read
into its dataclass field by field, so an unknown key (a typo), a missing required key or a value
of the wrong type fails here, before any compute starts, with a :class:`ConfigError` naming the
config file, the key path and the value. Every number is range-checked as it is read
(:data:`SETTING_RANGES`); values checked by a dataclass's own ``__post_init__`` (for example a
negative ``Omega_max``) are reported the same way; so are names that would not be safe folder
names, and positions that contradict the environment (:func:`build_settings`). The reader is
:func:`envs2d.validation.read_dataclass`, the one the envs2d files are read with.

Every default once. A trial runs on the YAML in ``conf/``: every number of the paper is written
there, and the resolved config is what a record holds and hashes. The parameter dataclasses keep
the same numbers as their defaults, because code that builds settings without Hydra needs them:
``envs2d`` used alone (it may not import the pipeline), the planner built in a test or a
benchmark. So each number is written once in the YAML and once in the code, where a block repeats
another's (:class:`SafetyConfig`'s masses and collision distance, :class:`LoopParams`'s dataset,
:class:`GPParams`'s buffer) it refers to the other's default, and tests/pipeline/test_defaults.py
builds the settings of the default config and fails, naming the field, if any block differs from
its dataclass's defaults. The render command reads the same YAML files (:mod:`envs2d.files`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envs2d import validation
from envs2d.behaviour import HumanBehaviour, load_behaviour
from envs2d.dataset import DatasetParams
from envs2d.environment import Environment, load_environment
from envs2d.files import CONF_DIR, WORLD_RANGES
from envs2d.grid import Grid
from envs2d.validation import (
    ANY_FINITE,
    AT_LEAST_ONE,
    NON_NEGATIVE,
    POSITIVE,
    UNIT_INTERVAL,
    ConfigError,
    Range,
    range_checker,
)
from envs2d.world import WorldParams
from pipeline.method.codegen import CodegenOptions
from pipeline.method.ellipsoids import ReachabilityParams
from pipeline.method.planner import SAFETY_KINDS, PlannerSpec, RobotParams, SolverOptions
from pipeline.method.safety import RESTITUTION, THETA1, THETA2, SafetyParams
from pipeline.method.standard import SeparationParams, SpeedLimitParams, pfl_speed_cap
from pipeline.settings.fidelity import FidelityParams
from records import TrialKey, name_problem

#: Config groups and the file each choice comes from (``conf/<group>/<choice>.yaml``).
GROUPS = (
    "env",
    "human",
    "planner",
    "world",
    "robot",
    "gp",
    "reachability",
    "safety",
    "solver",
    "loop",
    "fidelity",
)

#: Config groups a config may leave out (their dataclass defaults apply).
OPTIONAL_GROUPS = ("codegen",)

#: A planner's safety definition: its NLP's (:data:`SAFETY_KINDS`), or ``ssm``, ISO/TS 15066's
#: speed and separation monitoring: the ``none`` NLP and a monitor in the controller (S13.5).
PLANNER_KINDS = (*SAFETY_KINDS, "ssm")
#: The NLP each planner kind solves (SSM's is the unconstrained one; the others' their own).
NLP_SAFETY = {**{kind: kind for kind in SAFETY_KINDS}, "ssm": "none"}

#: The top-level defaults of conf/config.yaml, for a config that leaves a key out (held to the
#: YAML by tests/pipeline/test_defaults.py).
DEFAULT_EXPERIMENT = "single"
DEFAULT_N_TRIALS = 30
#: conf/config.yaml's ``results_dir: results/${experiment_name}``.
DEFAULT_RESULTS_DIR = "results/{experiment_name}"


def default_results_dir(experiment: object) -> str:
    """The results folder of an experiment when the config names none (``results/single``)."""
    return DEFAULT_RESULTS_DIR.format(experiment_name=experiment)


#: Said of a file source when a command-line override may also have set the value.
OVERRIDE_HINT = " (or a command-line override)"
#: The source of the top-level keys (``trial``, ``seed``, ``n_trials``).
TOP_SOURCE = "conf/config.yaml"
#: The source named when a command-line override set the offending value.
COMMAND_LINE = "command line"


class SettingsError(ConfigError):
    """A composed config is invalid; the message names the file, the key and the value."""


#: Largest planning horizon ``robot.horizon`` (T = 4 in the paper, S4). The NLP grows faster
#: than linearly in T: at T = 20 one step's solve took 2.5 s on this machine, and T = 200 did
#: not finish a 2-step trial in 200 s, so a larger value is a typo, not an experiment.
MAX_HORIZON = 20

#: The range of every numeric setting, by its dotted key (list items share their list's
#: range). Positions and box bounds are finite numbers whose relations are checked in
#: :func:`build_settings`; rewards of the MDP (S2.1) may have any sign.
SETTING_RANGES: dict[str, Range] = {
    **WORLD_RANGES,
    "planner.omega_max": POSITIVE,
    "planner.omega_max_judged": POSITIVE,
    "planner.ssm.human_speed": NON_NEGATIVE,
    "planner.ssm.reaction_time": NON_NEGATIVE,
    "planner.ssm.intrusion_distance": NON_NEGATIVE,
    "planner.ssm.human_position_uncertainty": NON_NEGATIVE,
    "planner.ssm.robot_position_uncertainty": NON_NEGATIVE,
    "planner.pfl.human_speed": NON_NEGATIVE,
    "robot.start": ANY_FINITE,
    "robot.goal": ANY_FINITE,
    "robot.goal_tolerance": POSITIVE,
    "robot.mass": POSITIVE,
    "robot.horizon": Range(1.0, MAX_HORIZON),
    "robot.dt": POSITIVE,
    "robot.control_bound": POSITIVE,
    "robot.position_bounds": ANY_FINITE,
    "robot.velocity_bound": POSITIVE,
    "robot.control_weight": NON_NEGATIVE,
    "robot.terminal_weight": NON_NEGATIVE,
    "robot.human_workspace": ANY_FINITE,
    "gp.initial_signal_variance": POSITIVE,
    "gp.initial_lengthscale": POSITIVE,
    "gp.initial_noise_variance": POSITIVE,
    "gp.noise_jitter": NON_NEGATIVE,
    "gp.max_points": AT_LEAST_ONE,
    "gp.buffer_sizes": AT_LEAST_ONE,
    "reachability.beta": NON_NEGATIVE,
    "reachability.l_mu": NON_NEGATIVE,
    "reachability.l_sigma": NON_NEGATIVE,
    "reachability.dt": POSITIVE,
    "reachability.horizon": AT_LEAST_ONE,
    "safety.restitution": UNIT_INTERVAL,
    "safety.human_mass": POSITIVE,
    "safety.robot_mass": POSITIVE,
    "safety.theta1": NON_NEGATIVE,
    "safety.theta2": NON_NEGATIVE,
    "safety.collision_distance": POSITIVE,
    "solver.feasibility_tol": POSITIVE,
    # IPOPT options of conf/solver/ipopt.yaml (IPOPT would reject them only when a trial
    # builds its solver, failing every trial).
    "solver.ipopt.print_level": Range(0.0, 12.0),
    "solver.ipopt.max_iter": NON_NEGATIVE,
    "solver.ipopt.acceptable_tol": POSITIVE,
    "solver.ipopt.acceptable_constr_viol_tol": POSITIVE,
    "solver.ipopt.acceptable_iter": NON_NEGATIVE,
    "solver.ipopt.bound_frac": Range(0.0, 0.5, open_low=True),
    "loop.max_steps": AT_LEAST_ONE,
    "loop.dataset_starts": ANY_FINITE,
    "loop.dataset_steps": AT_LEAST_ONE,
    # How many NLP compilers may run in the background at once (0: none, solve interpreted).
    "codegen.background_builds": NON_NEGATIVE,
    # The numbers of the fidelity switches (conf/fidelity, docs/fidelity.md).
    "fidelity.original_qp_box_margin": NON_NEGATIVE,
    "fidelity.dataset_max_steps": AT_LEAST_ONE,
    "fidelity.power_iterations": AT_LEAST_ONE,
    "fidelity.original_ca_shape_jitter": NON_NEGATIVE,
    "fidelity.original_ca_margin": NON_NEGATIVE,
    "fidelity.original_ipopt.required_infeasibility_reduction": Range(0.0, 1.0, open_high=True),
}


#: The range check of every number read into the settings (raises :class:`SettingsError`).
check_range = range_checker(SETTING_RANGES, SettingsError)


@dataclass(frozen=True)
class GPParams:
    """Fitting and buffer settings of the GP (S3)."""

    initial_signal_variance: float = 1.0
    """S3: starting signal variance of the fit."""
    initial_lengthscale: float = 1.0
    """S3: starting value of every ARD lengthscale."""
    initial_noise_variance: float = 1.0
    """S3: starting noise variance."""
    noise_jitter: float = 1e-5
    """S3: the noise variance is fixed at its optimum plus this."""
    max_points: int = PlannerSpec.gp_max_points
    """S3: capacity of the padded parameter buffers (45 initial pairs + at most 50 steps)."""
    buffer_sizes: tuple[int, ...] = (48, 56, 64, 80)
    """Smaller padded buffers used while the dataset is small (the padding contributes exactly
    zero, so the posterior is the same; the solve is faster). One NLP per size is built once per
    process; every GP update still changes only parameter values (S3)."""

    def __post_init__(self) -> None:
        sizes = (*self.buffer_sizes, self.max_points)
        if any(b <= a for a, b in itertools.pairwise(sizes)) or sizes[0] < 1:
            raise ValueError(
                f"buffer_sizes must be positive, ascending and below max_points, got {sizes}"
            )

    def buffer_size(self, n_points: int) -> int:
        """The smallest buffer that holds ``n_points`` training pairs."""
        for size in (*self.buffer_sizes, self.max_points):
            if n_points <= size:
                return size
        raise ValueError(f"{n_points} GP points exceed gp.max_points = {self.max_points}")


@dataclass(frozen=True)
class LoopParams:
    """The closed loop of one trial (S7) and its initial dataset (S2.5)."""

    max_steps: int = 50
    """S7: at most 50 steps; a trial that never reaches the goal counts #Itr = 50."""
    dataset_starts: tuple[tuple[float, float], ...] = DatasetParams.starts
    """S2.5: start positions of the three non-interactive rollouts."""
    dataset_steps: int = DatasetParams.steps_per_rollout
    """S2.5: steps per rollout (3 x 15 = 45 pairs)."""
    store_trajectory: bool = True
    """Write the sub-step trajectory (``trajectory.npz``) beside the record (S8 audit)."""


@dataclass(frozen=True)
class SafetyConfig:
    """Impact model and collision rule (S5, S8).

    The defaults are those of the blocks the config file takes them from (conf/safety: the
    world's human mass and contact distance, the robot's mass) and of the method's impact model
    (:mod:`pipeline.method.safety`), so that none is written twice.
    """

    restitution: float = RESTITUTION
    """S5: coefficient of restitution e."""
    human_mass: float = WorldParams.human_mass
    """S5: mH (``${world.human_mass}``)."""
    robot_mass: float = RobotParams.mass
    """S5: mR (``${robot.mass}``)."""
    theta1: float = THETA1
    """S5: surrogate slope for C_CA < 0."""
    theta2: float = THETA2
    """S5: surrogate slope for C_CA >= 0."""
    collision_distance: float = WorldParams.contact_distance
    """S8: a sub-step is a collision when ||pR - pH|| is below this
    (``${world.contact_distance}``)."""


@dataclass(frozen=True)
class PlannerConfig:
    """One planner of the study (S1.4)."""

    name: str
    """Config name (``ca``, ``casi_06``, ``casi_03``)."""
    safety: str
    """``ca`` (collision avoidance only), ``casi`` (collision avoidance OR safe impact),
    ``none`` (the unconstrained baseline: no human constraint), or ISO/TS 15066's baselines
    ``ssm`` (speed and separation monitoring) and ``pfl`` (power and force limiting), S13.5."""
    omega_max_judged: float
    """S8: Omega_max at which this planner's collisions are judged (CA: 0.3)."""
    omega_max: float | None = None
    """S1.4: Omega_max of the safe-impact constraint (CASI) or of the speed cap (PFL, S13.5)."""
    label: str = ""
    """Label in tables and figures."""
    ssm: SeparationParams | None = None
    """S13.5: the quantities of SSM's protective separation distance (``safety: ssm`` only)."""
    pfl: SpeedLimitParams | None = None
    """S13.5: PFL's human speed bound (``safety: pfl`` only)."""

    def __post_init__(self) -> None:
        if self.safety not in PLANNER_KINDS:
            raise ValueError(f"safety must be one of {PLANNER_KINDS}, got {self.safety!r}")
        if self.safety in ("casi", "pfl") and self.omega_max is None:
            raise ValueError(f"a {self.safety} planner needs omega_max")
        for kind in ("ssm", "pfl"):
            if (self.safety == kind) != (getattr(self, kind) is not None):
                raise ValueError(f"the block {kind} is given exactly for safety {kind!r}")
        for name in ("omega_max", "omega_max_judged"):
            value = getattr(self, name)
            if value is not None and not value > 0.0:
                raise ValueError(f"{name} must be > 0, got {value}")


@dataclass(frozen=True)
class TrialSettings:
    """Everything one trial needs, validated (S7)."""

    key: TrialKey
    """Where the trial sits in the grid (S1.5)."""
    experiment: str
    """The experiment's name (``experiment_name``)."""
    base_seed: int
    environment: Environment
    behaviour: HumanBehaviour
    world: WorldParams
    dataset: DatasetParams
    planner: PlannerSpec
    planner_config: PlannerConfig
    gp: GPParams
    loop: LoopParams
    safety: SafetyConfig
    results_dir: Path
    config: dict[str, Any]
    """The resolved config as plain data (written into the record)."""
    fidelity: FidelityParams = dataclasses.field(default_factory=FidelityParams)
    """The fidelity switches (S11, S12); those of the trial loop are read from here."""
    codegen: CodegenOptions = dataclasses.field(default_factory=CodegenOptions)
    """How the planner's NLP is evaluated (speed only; bookkeeping, not in the config hash)."""

    @property
    def judge(self) -> SafetyParams:
        """Impact model at the planner's judging threshold (S8)."""
        s = self.safety
        return SafetyParams(
            omega_max=self.planner_config.omega_max_judged,
            restitution=s.restitution,
            robot_mass=s.robot_mass,
            human_mass=s.human_mass,
            theta1=s.theta1,
            theta2=s.theta2,
        )


# ---------------------------------------------------------------------------- generic reader


def read_dataclass(cls: type[Any], mapping: Any, source: str, key: str) -> Any:
    """Build the frozen dataclass ``cls`` from a config block, every number range-checked.

    :func:`envs2d.validation.read_dataclass` with :class:`SettingsError` and
    :data:`SETTING_RANGES`; ``source`` is the file named in every error, ``key`` the block's key
    path (``world``).
    """
    return validation.read_dataclass(cls, mapping, source, key, SettingsError, check_range)


# ---------------------------------------------------------------------------- the trial


#: The project's own config directory (named ``conf/...`` in messages).
PROJECT_CONF = CONF_DIR


def searched_dirs(config_sources: Any) -> list[Path]:
    """The ``file://`` folders of Hydra's ``runtime.config_sources``, in search order."""
    out = []
    for source in config_sources or ():
        if isinstance(source, Mapping) and source.get("schema") == "file" and source.get("path"):
            out.append(Path(str(source["path"])))
    return out


def _option_file(group: str, choice: str, conf_dir: str, search: Sequence[Path]) -> str:
    """``conf/GROUP/CHOICE.yaml``, or the full path of the file Hydra found it in, when that
    is a folder of ``hydra.searchpath`` (the first in search order that has it)."""
    for root in search:
        candidate = root / group / f"{choice}.yaml"
        if candidate.is_file():
            if root.resolve() != PROJECT_CONF:
                return str(candidate)
            break
    return f"{conf_dir}/{group}/{choice}.yaml"


def group_sources(
    choices: Mapping[str, Any] | None, conf_dir: str = "conf", search: Sequence[Path] = ()
) -> dict[str, str]:
    """The file behind each config group, for error messages.

    Parameters
    ----------
    choices : Mapping or None
        Hydra's ``runtime.choices`` (group -> chosen option); None outside Hydra.
    conf_dir : str
        The config directory as a user would name it.
    search : sequence of Path
        Hydra's config folders in search order (:func:`searched_dirs`): an option found in a
        user's ``hydra.searchpath`` folder is named by its full path, not as ``conf/...``.
    """
    out = {}
    for group in (*GROUPS, *OPTIONAL_GROUPS):
        choice = None if choices is None else choices.get(group)
        out[group] = (
            f"{_option_file(group, str(choice), conf_dir, search)}{OVERRIDE_HINT}"
            if choice
            else f"config key '{group}'"
        )
    return out


def _normal_key(key: str) -> str:
    """``terms[2].weight`` and ``terms.2.weight`` spelled alike."""
    return re.sub(r"\[(\d+)\]", r".\1", key)


def _override_key(override: str) -> tuple[str, str] | None:
    """``(key, value)`` of a command-line override such as ``+planner.omega_max=-1``."""
    if "=" not in override:
        return None
    key, value = override.split("=", 1)
    return key.lstrip("+~"), value


def blame(error: ConfigError, overrides: Sequence[str]) -> ConfigError:
    """The same error, its source said exactly: the command line, or the file alone.

    Parameters
    ----------
    error : ConfigError
        An error raised by :func:`build_settings` (or a loader it calls), whose ``source`` may
        end in :data:`OVERRIDE_HINT`.
    overrides : sequence of str
        The overrides the user gave on the command line (``planner.omega_max=-1``, ``trial=99``).

    Returns
    -------
    ConfigError
        Of the same type: with source :data:`COMMAND_LINE` if an override set the offending key
        (or a key above or below it, but not by choosing a group's file), else with the file as
        source and the hint dropped; the key is named from the top of the config
        (``human.terms[0].weight``).
    """
    source = error.source.removesuffix(OVERRIDE_HINT)
    group = next((g for g in GROUPS if f"/{g}/" in source), None)
    shown = error.key
    if group is not None and shown != group and not shown.startswith(f"{group}."):
        shown = f"{group}.{shown}"  # the loaders of envs2d name keys within their file
    key = _normal_key(shown)
    for override in overrides:
        parsed = _override_key(override)
        if parsed is None:
            continue
        set_key = _normal_key(parsed[0])
        below = key.startswith(f"{set_key}.") and set_key not in GROUPS
        if set_key == key or below or set_key.startswith(f"{key}."):
            source = COMMAND_LINE
            break
    return type(error)(source, shown, error.value, error.reason)


@dataclass(frozen=True)
class _Blocks:
    """The typed blocks of one config, the fidelity switches routed (:func:`_read_blocks`)."""

    world: WorldParams
    grid: Grid
    environment: Environment
    behaviour: HumanBehaviour
    planner: PlannerConfig
    robot: RobotParams
    reachability: ReachabilityParams
    safety: SafetyConfig
    gp: GPParams
    loop: LoopParams
    solver: SolverOptions
    fidelity: FidelityParams
    codegen: CodegenOptions

    @property
    def rollout_steps(self) -> int:
        """Steps of each initial rollout: ``loop.dataset_steps`` (S2.5), or the original's cap
        ``fidelity.dataset_max_steps`` under ``dataset_rule: original`` (ORIGINAL 2.6)."""
        if self.fidelity.is_original("dataset_rule"):
            return self.fidelity.dataset_max_steps
        return self.loop.dataset_steps


def build_settings(
    config: Mapping[str, Any], sources: Mapping[str, str] | None = None
) -> TrialSettings:
    """Validate a resolved config and build the settings of its trial.

    The first problem found is reported: groups, blocks, blocks together, top keys, names.

    Parameters
    ----------
    config : Mapping
        The composed config as plain data (``OmegaConf.to_container(cfg, resolve=True)``),
        without the ``hydra`` node.
    sources : Mapping, optional
        Group -> file, from :func:`group_sources`, for error messages.

    Returns
    -------
    TrialSettings

    Raises
    ------
    SettingsError
        The first problem found, naming the file, the key and the value.
    """
    src = dict(group_sources(None)) if sources is None else dict(sources)
    top = f"{TOP_SOURCE}{OVERRIDE_HINT}"
    for group in GROUPS:
        if group not in config:
            raise SettingsError(top, group, None, "missing config group")
    blocks = _read_blocks(config, src, top)
    _check_blocks(blocks, src)
    trial, seed = _read_trial_and_seed(config, top)
    _check_gp_capacity(blocks, src)
    spec = _planner_spec(blocks)
    dataset = _dataset_params(blocks)
    experiment = config.get("experiment_name", DEFAULT_EXPERIMENT)
    results_dir = _results_dir(config, blocks, experiment, src, top)
    names = (blocks.environment.name, blocks.behaviour.name, blocks.planner.name)
    return TrialSettings(
        key=TrialKey(*names, trial=trial),
        experiment=str(experiment),
        base_seed=seed,
        environment=blocks.environment,
        behaviour=blocks.behaviour,
        world=blocks.world,
        dataset=dataset,
        planner=spec,
        planner_config=blocks.planner,
        gp=blocks.gp,
        loop=blocks.loop,
        safety=blocks.safety,
        results_dir=results_dir,
        config=dict(config),
        fidelity=blocks.fidelity,
        codegen=blocks.codegen,
    )


def _read_blocks(config: Mapping[str, Any], src: Mapping[str, str], top: str) -> _Blocks:
    """Read every block into its dataclass and route the fidelity switches into the world,
    the reachability and the solver (:func:`_apply_fidelity`)."""
    world = read_dataclass(WorldParams, config["world"], src["world"], "world")
    grid = Grid(world.grid)
    environment = load_environment(config["env"], src["env"], grid)
    behaviour = load_behaviour(config["human"], src["human"])
    planner = read_dataclass(PlannerConfig, config["planner"], src["planner"], "planner")
    robot = read_dataclass(RobotParams, config["robot"], src["robot"], "robot")
    reachability = read_dataclass(
        ReachabilityParams, config["reachability"], src["reachability"], "reachability"
    )
    safety = read_dataclass(SafetyConfig, config["safety"], src["safety"], "safety")
    gp = read_dataclass(GPParams, config["gp"], src["gp"], "gp")
    loop = read_dataclass(LoopParams, config["loop"], src["loop"], "loop")
    solver = read_dataclass(SolverOptions, config["solver"], src["solver"], "solver")
    fidelity = read_dataclass(FidelityParams, config["fidelity"], src["fidelity"], "fidelity")
    for group, keys in _SET_BY_FIDELITY.items():
        for name, switch in keys.items():
            if name in config[group]:
                raise SettingsError(
                    src[group], f"{group}.{name}", config[group][name], f"is set by {switch}"
                )
    world, reachability, solver = _apply_fidelity(fidelity, world, reachability, solver)
    codegen = read_dataclass(
        CodegenOptions, config.get("codegen", {}), src.get("codegen", top), "codegen"
    )
    return _Blocks(
        world=world,
        grid=grid,
        environment=environment,
        behaviour=behaviour,
        planner=planner,
        robot=robot,
        reachability=reachability,
        safety=safety,
        gp=gp,
        loop=loop,
        solver=solver,
        fidelity=fidelity,
        codegen=codegen,
    )


def _check_blocks(blocks: _Blocks, src: Mapping[str, str]) -> None:
    """Blocks that contradict each other: a CASI planner judged at another Omega_max (S8), a
    robot step other than the world's, positions outside their boxes (:func:`_check_positions`).
    """
    planner = blocks.planner
    if planner.safety in ("casi", "pfl") and planner.omega_max != planner.omega_max_judged:
        raise SettingsError(
            src["planner"],
            "planner.omega_max_judged",
            planner.omega_max_judged,
            f"a {planner.safety.upper()} planner is judged at its own Omega_max (S8): "
            f"{planner.omega_max}",
        )
    _check_speed_cap(blocks, src)
    _check_ssm_execution(blocks, src)
    if not math.isclose(blocks.world.step_duration, blocks.robot.dt):
        raise SettingsError(
            src["robot"],
            "robot.dt",
            blocks.robot.dt,
            f"must equal the world's step (world.substeps_per_step x world.substep = "
            f"{blocks.world.step_duration} s), or the robot would not move as the planner predicts",
        )
    _check_positions(blocks.environment, blocks.grid, blocks.loop, blocks.robot, src)


def _speed_cap(blocks: _Blocks) -> float | None:
    """PFL's cap ``rho - v_h`` on the robot's speed (S13.5); None for the other planners."""
    planner, safety = blocks.planner, blocks.safety
    if planner.pfl is None or planner.omega_max is None:
        return None
    return pfl_speed_cap(
        planner.omega_max,
        planner.pfl.human_speed,
        safety.restitution,
        safety.robot_mass,
        safety.human_mass,
    )


def _check_speed_cap(blocks: _Blocks, src: Mapping[str, str]) -> None:
    """PFL's cap must leave the robot a speed: ``rho - v_h > 0`` (S13.5)."""
    cap = _speed_cap(blocks)
    if cap is not None and not cap > 0.0:
        planner = blocks.planner
        assert planner.pfl is not None and planner.omega_max is not None  # _speed_cap
        rho = cap + planner.pfl.human_speed
        raise SettingsError(
            src["planner"],
            "planner.pfl.human_speed",
            planner.pfl.human_speed,
            f"leaves PFL no robot speed: the cap rho - v_h = {rho:.4g} - "
            f"{planner.pfl.human_speed:.4g} = {cap:.4g} m/s must be > 0 (rho from "
            f"omega_max = {planner.omega_max}, S5)",
        )


def _check_ssm_execution(blocks: _Blocks, src: Mapping[str, str]) -> None:
    """SSM's monitor predicts the step's motion at ``vR + u`` (S13.5), the ``planned`` robot
    execution; under the original's (``pR + vR + u/2``, clipped) its distance would be wrong."""
    execution = blocks.fidelity.robot_execution
    if blocks.planner.ssm is not None and execution != "planned":
        raise SettingsError(
            src["fidelity"],
            "fidelity.robot_execution",
            execution,
            "planner=ssm needs robot_execution: planned: its protective distance assumes the "
            "robot moves at vR + u for the step (S13.5)",
        )


def _read_trial_and_seed(config: Mapping[str, Any], top: str) -> tuple[int, int]:
    """The top-level ``trial`` (in ``0 .. n_trials - 1``) and ``seed`` (S1.5)."""
    n_trials = config.get("n_trials", DEFAULT_N_TRIALS)
    trial = config.get("trial")
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise SettingsError(top, "n_trials", n_trials, "expected a positive integer")
    if isinstance(trial, bool) or not isinstance(trial, int) or not 0 <= trial < n_trials:
        raise SettingsError(
            top,
            "trial",
            trial,
            f"expected an integer in 0..{n_trials - 1}, the trials of n_trials = {n_trials} "
            "(a larger n_trials=N allows more)",
        )
    seed = config.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SettingsError(top, "seed", seed, "expected a non-negative integer")
    return trial, seed


def _check_gp_capacity(blocks: _Blocks, src: Mapping[str, str]) -> None:
    """The GP's buffers must hold the initial dataset plus one pair per step (S3, S2.5)."""
    gp, loop = blocks.gp, blocks.loop
    if gp.max_points < len(loop.dataset_starts) * blocks.rollout_steps + loop.max_steps:
        raise SettingsError(
            src["gp"],
            "gp.max_points",
            gp.max_points,
            "must hold the initial dataset plus one pair per step "
            f"({len(loop.dataset_starts)} x {blocks.rollout_steps} + {loop.max_steps})",
        )


def _planner_spec(blocks: _Blocks) -> PlannerSpec:
    """What the planner solves (S1.4, S4-S6): its safety definition and every parameter."""
    planner, safety, fidelity = blocks.planner, blocks.safety, blocks.fidelity
    original_ca = (
        {
            "ca_shape_jitter": fidelity.original_ca_shape_jitter,
            "ca_margin": fidelity.original_ca_margin,
        }
        if fidelity.is_original("ca_constraint")
        else {}
    )
    safety_params = SafetyParams(
        omega_max=(
            planner.omega_max if planner.omega_max is not None else planner.omega_max_judged
        ),
        restitution=safety.restitution,
        robot_mass=safety.robot_mass,
        human_mass=safety.human_mass,
        theta1=safety.theta1,
        theta2=safety.theta2,
        **original_ca,
    )
    return PlannerSpec(
        safety=typing.cast(Any, NLP_SAFETY[planner.safety]),
        safety_params=safety_params,
        robot=blocks.robot,
        reachability=blocks.reachability,
        solver=blocks.solver,
        gp_max_points=blocks.gp.max_points,
        surrogate_form=fidelity.surrogate,
        nlp_form=fidelity.nlp_formulation,
        speed_cap=_speed_cap(blocks),
    )


def _dataset_params(blocks: _Blocks) -> DatasetParams:
    """How the initial dataset is collected (S2.5; ORIGINAL 2.6 under ``dataset_rule``)."""
    return DatasetParams(
        starts=blocks.loop.dataset_starts,
        steps_per_rollout=blocks.rollout_steps,
        robot_position=blocks.robot.start,
        stop_at_goal=blocks.fidelity.is_original("dataset_rule"),
    )


def _results_dir(
    config: Mapping[str, Any],
    blocks: _Blocks,
    experiment: Any,
    src: Mapping[str, str],
    top: str,
) -> Path:
    """The results folder, after the names that become its sub-folders (records.layout).

    Every name must be a safe folder name; the folder must be one (or not exist yet); then the
    names of the env, human and planner files must equal their file names.
    """
    named = (
        (src["env"], "env.name", blocks.environment.name),
        (src["human"], "human.name", blocks.behaviour.name),
        (src["planner"], "planner.name", blocks.planner.name),
    )
    for source, name_key, name in (*named, (top, "experiment_name", experiment)):
        problem = name_problem(name)
        if problem is not None:  # names become folders under results_dir (records.layout)
            raise SettingsError(source, name_key, name, problem)
    results_dir = config.get("results_dir", default_results_dir(experiment))
    if not isinstance(results_dir, str) or not results_dir.strip():
        raise SettingsError(top, "results_dir", results_dir, "expected a folder name")
    if Path(results_dir).exists() and not Path(results_dir).is_dir():
        raise SettingsError(top, "results_dir", results_dir, "exists and is not a folder")
    for source, name_key, name in named:
        _check_name_is_file_name(source, name_key, name)
    return Path(results_dir)


def file_choice(source: str, group: str) -> str | None:
    """The choice of ``group`` named by a :func:`group_sources` source (``conf/human/X.yaml``)."""
    found = re.search(rf"(?:^|/){group}/([^/]+)\.yaml", source)
    return found.group(1) if found else None


def _check_name_is_file_name(source: str, name_key: str, name: str) -> None:
    """A config file's ``name:`` must equal its file name (``conf/human/lunge.yaml``: ``lunge``).

    The name, not the file, chooses the records' folder (records.layout) and the resume check:
    a copied file that kept the name it was copied from would write into, and be refused by,
    the other behaviour's folder, with nothing pointing at ``name:``.
    """
    group = name_key.split(".", 1)[0]
    choice = file_choice(source, group)
    if choice is not None and name != choice:
        raise SettingsError(
            source,
            name_key,
            name,
            f"must equal the file name {choice!r} (conf/{group}/{choice}.yaml): the name "
            f"chooses the records' folder; write name: {choice}",
        )


#: Keys of other config blocks that a fidelity switch sets (a value there would be overwritten).
_SET_BY_FIDELITY: dict[str, dict[str, str]] = {
    "world": {
        "solid_obstacles": "fidelity.solid_obstacles",
        "qp_box_margin": "fidelity.human_plan",
        "qp_obstacle": "fidelity.human_plan",
        "track_plan_on_contact": "fidelity.human_plan",
    },
    "reachability": {
        "radius": "fidelity.radius",
        "power_iterations": "fidelity.power_iterations",
        "minkowski_sum": "fidelity.minkowski_sum",
    },
}


def _apply_fidelity(
    fidelity: FidelityParams,
    world: WorldParams,
    reachability: ReachabilityParams,
    solver: SolverOptions,
) -> tuple[WorldParams, ReachabilityParams, SolverOptions]:
    """Route the switches that live in the world, the reachability and the solver (S12)."""
    # human_plan -> (QP box margin, QP knows the obstacle, plan tracked after a contact)
    human_plans = {
        "world": (world.human_radius, True, True),
        "original": (fidelity.original_qp_box_margin, False, False),
        "unaware": (None, False, False),
        "box": (world.human_radius, False, False),
    }
    margin, obstacle, track = human_plans[fidelity.human_plan]
    world = dataclasses.replace(
        world,
        solid_obstacles=fidelity.solid_obstacles,
        qp_box_margin=margin,
        qp_obstacle=obstacle,
        track_plan_on_contact=track,
    )
    reachability = dataclasses.replace(
        reachability,
        radius=fidelity.radius,
        power_iterations=fidelity.power_iterations,
        minkowski_sum=fidelity.minkowski_sum,
    )
    if fidelity.is_original("ipopt_options"):
        solver = dataclasses.replace(solver, ipopt={**solver.ipopt, **fidelity.original_ipopt})
    return world, reachability, solver


def _check_positions(
    environment: Environment,
    grid: Grid,
    loop: LoopParams,
    robot: RobotParams,
    sources: Mapping[str, str],
) -> None:
    """Positions and boxes that contradict each other, before any trial runs.

    The human's dataset starts (S2.5) must lie in the box it lives in and outside the obstacle
    (pymunk could not place it there). The robot's start and goal must lie in the planner's box
    ``robot.position_bounds`` (S6.1), or the first NLP is infeasible and the goal unreachable;
    they may lie in the obstacle: the robot ignores obstacles (S2.4: its body is kinematic and
    only its contact with the human is detected; the planner has no obstacle constraint).
    """
    low, high = grid.box
    obstacle = environment.obstacle_box(grid)
    for index, start in enumerate(loop.dataset_starts):
        key = f"loop.dataset_starts[{index}]"
        if not all(low < coordinate < high for coordinate in start):
            raise SettingsError(
                sources["loop"], key, list(start), f"outside the box ({low}, {high})^2"
            )
        if obstacle.contains(start):
            raise SettingsError(
                sources["loop"],
                key,
                list(start),
                f"inside the obstacle of {environment.name} ({sources['env']})",
            )
    for name in ("position_bounds", "human_workspace"):
        lower, upper = getattr(robot, name)
        if not lower < upper:
            raise SettingsError(
                sources["robot"],
                f"robot.{name}",
                [lower, upper],
                "expected [low, high], low < high",
            )
    lower, upper = robot.position_bounds
    for name in ("start", "goal"):
        position = getattr(robot, name)
        if not all(lower <= coordinate <= upper for coordinate in position):
            raise SettingsError(
                sources["robot"],
                f"robot.{name}",
                list(position),
                f"outside robot.position_bounds [{lower}, {upper}]^2, the planner's box (S6.1)",
            )
