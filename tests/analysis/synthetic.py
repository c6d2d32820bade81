"""Synthetic sweeps in the trial-record format of docs/design.md, with planted collisions.

Deterministic: #Itr is CASI (0.6) < CASI (0.3) < CA in every (env, behaviour, trial); PlanTime is
CASI > CA; collisions are planted at known steps with known impact potentials (S5):

* trial 1, step 3: Omega = 0.2 -> safe at 0.3 and 0.6 (every planner);
* trial 2, step 5: Omega = 0.45 -> unsafe for CA and CASI (0.3) (judged at 0.3), safe for
  CASI (0.6);
* :data:`UNSAFE_KEY`, step 4: Omega = 0.7 -> unsafe for every threshold.

The summaries and per-step collision fields are consistent with the trajectories.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ENVS = ("env1", "env2")
HUMANS = ("indep", "to_robot", "away_robot")
PLANNERS = ("ca", "casi_06", "casi_03")
N_TRIALS = 5
SUBSTEPS = 100
OMEGA_JUDGED = {
    **{"ca": 0.3, "casi_06": 0.6, "casi_03": 0.3},
    **{"none": 0.3, "ca_pn": 0.3, "casi_06_pn": 0.6, "casi_03_pn": 0.3},
}
#: ``planner.safety`` of the planners a synthetic sweep may have (others leave it out).
SAFETY = {
    "ca": "ca",
    "casi_06": "casi",
    "casi_03": "casi",
    "none": "none",
    "ca_pn": "ca",
    "casi_06_pn": "casi",
    "casi_03_pn": "casi",
}
OBSTACLES = {"env1": ([2, 11], [6, 9]), "env2": ([6, 13], [3, 7])}
IMPACT_FACTOR = 2.0 / 3.0  # (e + 1) / (1/mR + 1/mH) with e=1, mR=1, mH=0.5 (S5)
COLLISION_SUBSTEPS = range(40, 45)
GAP = 0.01
COMMIT = "c0ffee0000000000000000000000000000000000"

Key = tuple[str, str, str, int]
UNSAFE_KEY: Key = ("env2", "to_robot", "casi_06", 3)


@dataclass
class Sweep:
    """What a synthetic sweep contains (for the tests' expectations)."""

    root: Path
    keys: list[Key]
    written: list[Key]
    omegas: dict[tuple[Key, int], float] = field(default_factory=dict)


def n_itr(env: str, human: str, planner: str, trial: int) -> int:
    """Planted #Itr."""
    base = 20 + 2 * ENVS.index(env) + HUMANS.index(human) if env in ENVS else 20
    planner = planner.removesuffix("_pn")  # a noise-aware variant is planted like its standard
    if planner == "casi_06":
        return base - 4 - trial % 2
    if planner == "casi_03":
        return base - 2
    return base + trial % 3


def plan_time(planner: str, trial: int, step: int) -> float:
    """Planted PlanTime: CASI slower than CA."""
    return (0.05 if planner == "ca" else 0.08) + 0.001 * trial + 0.0001 * step


def planted(key: Key) -> dict[int, float]:
    """Step -> Omega of the planted collisions of a trial."""
    _, _, _, trial = key
    out = {}
    if trial == 1:
        out[3] = 0.2
    if trial == 2:
        out[5] = 0.45
    if key == UNSAFE_KEY:
        out[4] = 0.7
    return out


def seed_of(key: Key) -> int:
    """Planted seed: a function of (env, behaviour, trial) only, as S1.5 requires."""
    env, human, _, trial = key
    return 1000 * ENVS.index(env) + 10 * HUMANS.index(human) + trial if env in ENVS else trial


def config_of(key: Key) -> dict[str, Any]:
    """Resolved config of a synthetic trial."""
    env, human, planner, trial = key
    ix, iy = OBSTACLES.get(env, ([4, 11], [5, 9]))
    return {
        "env": {"name": env, "obstacle": {"ix": ix, "iy": iy}},
        "human": {"name": human},
        "planner": {
            "name": planner,
            "omega_max": OMEGA_JUDGED.get(planner, 0.3),
            **({"safety": SAFETY[planner]} if planner in SAFETY else {}),
        },
        "robot": {"goal": [0.2, 0.5], "dt": 1.0},
        "safety": {"collision_distance": 0.05},
        "trial": trial,
    }


def config_hash(config: Mapping[str, Any]) -> str:
    """sha256 of the canonical config minus the trial number."""
    stripped = {k: v for k, v in config.items() if k != "trial"}
    return hashlib.sha256(json.dumps(stripped, sort_keys=True).encode()).hexdigest()


def make_trial(key: Key, commit: str = COMMIT) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Record dict and trajectory arrays of one ok trial."""
    env, human, planner, trial = key
    n = n_itr(*key)
    t = np.linspace(0.0, 1.0, SUBSTEPS + 1)
    starts_h = np.array([[0.0 + 0.01 * k, 0.0 + 0.02 * k] for k in range(n + 1)])
    starts_r = np.array([[0.5 - 0.005 * k, 0.0 + 0.02 * k] for k in range(n + 1)])
    hp = starts_h[:-1, None, :] + (starts_h[1:] - starts_h[:-1])[:, None, :] * t[None, :, None]
    rp = starts_r[:-1, None, :] + (starts_r[1:] - starts_r[:-1])[:, None, :] * t[None, :, None]
    hv = np.broadcast_to(np.array([0.01, 0.02]), hp.shape).copy()
    rv = np.broadcast_to(np.array([-0.005, 0.02]), rp.shape).copy()
    collisions: dict[int, dict[str, Any]] = {}
    for step, omega in planted(key).items():
        if step >= n:
            continue
        for j, s in enumerate(COLLISION_SUBSTEPS):
            rp[step, s] = hp[step, s] + np.array([GAP + 0.002 * j, 0.0])
            share = 1.0 if j == 2 else 0.5
            rv[step, s] = hv[step, s] + np.array([share * omega / IMPACT_FACTOR, 0.0])
        collisions[step] = {
            "n_substeps": len(COLLISION_SUBSTEPS),
            "first_time": float(t[COLLISION_SUBSTEPS[0]]),
            "min_distance": GAP,
            "max_impact_potential": float(
                IMPACT_FACTOR * np.linalg.norm(rv[step, 42] - hv[step, 42])
            ),
            "max_relative_speed": float(np.linalg.norm(rv[step, 42] - hv[step, 42])),
            "safe": bool(omega <= OMEGA_JUDGED[planner]),
        }
    steps = []
    for k in range(n):
        centre = hp[k, 0]
        ellipsoids = [
            {
                "centre": (centre + (tt + 1) * np.array([0.01, 0.02])).tolist(),
                "shape": (np.eye(2) * 0.002 * (tt + 1)).tolist(),
            }
            for tt in range(4)
        ]
        plan_r = [(rp[k, 0] + (tt + 1) * np.array([-0.03, 0.02])).tolist() for tt in range(4)]
        if planner.startswith("casi") and trial == 0 and k == 2:
            plan_r[1] = ellipsoids[1]["centre"]  # the plan enters E_p^2 here (Fig. 4 default)
        steps.append(
            {
                "i": k,
                "robot_position": rp[k, 0].tolist(),
                "robot_velocity": rv[k, 0].tolist(),
                "human_position": hp[k, 0].tolist(),
                "human_velocity": hv[k, 0].tolist(),
                "plan_status": "feasible" if k % 7 != 6 else "shifted",
                "solver_status": "Solve_Succeeded",
                "plan_time": plan_time(planner, trial, k),
                "iterations": 10 + (k * 3 + trial) % 7,
                "violated": [],
                "control": [0.0, 0.01],
                "plan": {
                    "robot_position": plan_r,
                    "robot_velocity": [[0.0, 0.01]] * 4,
                    "control": [[0.0, 0.01]] * 4,
                },
                "ellipsoids": {"position": ellipsoids, "velocity": ellipsoids},
                "contained_position": k % 5 != 4,
                "contained_velocity": k % 4 != 3,
                "collision": collisions.get(k),
            }
        )
    distance = np.linalg.norm(rp[:, 1:] - hp[:, 1:], axis=-1)
    n_unsafe = sum(1 for c in collisions.values() if not c["safe"])
    summary = {
        "n_itr": n,
        "reached_goal": True,
        "n_collisions": len(collisions),
        "n_safe_collisions": len(collisions) - n_unsafe,
        "n_unsafe_collisions": n_unsafe,
        "plan_time_mean": float(np.mean([s["plan_time"] for s in steps])),
        "feasible_share": float(np.mean([s["plan_status"] == "feasible" for s in steps])),
        "min_distance": float(distance.min()),
        "containment_position_rate": float(np.mean([s["contained_position"] for s in steps])),
        "containment_velocity_rate": float(np.mean([s["contained_velocity"] for s in steps])),
        "n_initial": 45,
        "wall_time_s": 1.5,
    }
    config = config_of(key)
    record = {
        "schema_version": 1,
        "status": "ok",
        "error": None,
        "key": {
            "experiment": "synthetic",
            "env": env,
            "human": human,
            "planner": planner,
            "trial": trial,
        },
        "seed": seed_of(key),
        "config": config,
        "config_hash": config_hash(config),
        "provenance": provenance(commit),
        "gp": {
            "n_initial": 45,
            "hyperparameters": {
                "signal_variance": [1, 1],
                "lengthscales": [[1, 1, 1, 1]] * 2,
                "noise_variance": [0.01, 0.01],
            },
        },
        "omega_max_judged": OMEGA_JUDGED.get(planner, 0.3),
        "steps": steps,
        "summary": summary,
    }
    arrays = {
        "human_position": hp,
        "human_velocity": hv,
        "robot_position": rp,
        "robot_velocity": rv,
        "time": t,
    }
    return record, arrays


def provenance(commit: str) -> dict[str, Any]:
    """Provenance block."""
    return {
        "git_commit": commit,
        "git_dirty": False,
        "packages": {"numpy": "2.4.6", "casadi": "3.8.2"},
        "python": "3.11.9",
        "platform": "Linux-x86_64",
        "hostname": "synthetic-host",
        "started_at": "2026-01-01T00:00:00Z",
        "finished_at": "2026-01-01T00:00:02Z",
        "wall_time_s": 1.5,
    }


def failed_record(key: Key, commit: str = COMMIT) -> dict[str, Any]:
    """Record of a failed trial."""
    env, human, planner, trial = key
    config = config_of(key)
    return {
        "schema_version": 1,
        "status": "failed",
        "error": {"type": "RuntimeError", "message": "synthetic failure", "traceback": "..."},
        "key": {
            "experiment": "synthetic",
            "env": env,
            "human": human,
            "planner": planner,
            "trial": trial,
        },
        "seed": seed_of(key),
        "config": config,
        "config_hash": config_hash(config),
        "provenance": provenance(commit),
        "omega_max_judged": OMEGA_JUDGED.get(planner, 0.3),
    }


def trial_dir(root: Path, key: Key) -> Path:
    """DIR/<env>/<human>/<planner>/trial_<kk>/."""
    env, human, planner, trial = key
    return root / env / human / planner / f"trial_{trial:02d}"


def write_trial(root: Path, key: Key, commit: str = COMMIT) -> Path:
    """Write one ok trial; returns its record path."""
    record, arrays = make_trial(key, commit)
    directory = trial_dir(root, key)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "record.json").write_text(json.dumps(record), encoding="utf-8")
    np.savez(directory / "trajectory.npz", **arrays)  # type: ignore[arg-type]
    return directory / "record.json"


def all_keys(
    envs: Iterable[str] = ENVS,
    humans: Iterable[str] = HUMANS,
    planners: Iterable[str] = PLANNERS,
    n_trials: int = N_TRIALS,
) -> list[Key]:
    """Every key of a grid."""
    return [(e, h, p, k) for e in envs for h in humans for p in planners for k in range(n_trials)]


def write_sweep(
    root: Path,
    keys: list[Key] | None = None,
    skip: Iterable[Key] = (),
    failed: Iterable[Key] = (),
    manifest: bool = True,
) -> Sweep:
    """Write a sweep: manifest over ``keys``, ok records except ``skip`` and ``failed``."""
    keys = all_keys() if keys is None else keys
    skip, failed = set(skip), set(failed)
    root.mkdir(parents=True, exist_ok=True)
    if manifest:
        document = {
            "schema_version": 1,
            "experiment": "synthetic",
            "created_at": "2026-01-01T00:00:00Z",
            "git_commit": COMMIT,
            "trials": [{"env": e, "human": h, "planner": p, "trial": k} for e, h, p, k in keys],
        }
        (root / "manifest.json").write_text(json.dumps(document), encoding="utf-8")
    written: list[Key] = []
    sweep = Sweep(root, keys, written)
    for key in keys:
        if key in skip:
            continue
        if key in failed:
            directory = trial_dir(root, key)
            directory.mkdir(parents=True, exist_ok=True)
            (directory / "record.json").write_text(json.dumps(failed_record(key)), encoding="utf-8")
        else:
            write_trial(root, key)
            for step, omega in planted(key).items():
                if step < n_itr(*key):
                    sweep.omegas[(key, step)] = omega
        written.append(key)
    return sweep
