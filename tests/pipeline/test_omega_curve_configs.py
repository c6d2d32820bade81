"""The Omega_max curve's configs (docs/extensions.md, docs/method.md S13.4): new planners that
change only the threshold, experiments that sweep them, the NLP cache that builds them, and the
existing planners' configs left as the committed records ran them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import records
from pipeline.settings.compose import PLANNERS, compose_config
from pipeline.settings.config import build_settings
from pipeline.tools.nlp_cache import experiment_planners, main, planner_libraries
from records.compact import read_condition_file

REPO = Path(__file__).resolve().parents[2]
#: The curve's new points (conf/experiment/omega_curve.yaml) and their Omega_max.
CURVE = {"casi_01": 0.1, "casi_02": 0.2, "casi_045": 0.45, "casi_08": 0.8, "casi_10": 1.0}
#: Committed runs and the behaviour and planners whose configs they recorded.
COMMITTED = {
    "paper": ("env1", "indep", ("ca", "casi_06", "casi_03")),
    "stress": ("env1", "lunge", ("none", "ca", "casi_06", "casi_03")),
}


@pytest.mark.parametrize("run", sorted(COMMITTED))
def test_existing_planners_compose_the_committed_config_hash(run: str) -> None:
    """The records of the committed runs stay valid: composing their trial today gives the
    config hash they recorded (a changed planner file, or a new default, would not)."""
    root = REPO / "results" / run / "records"
    env, human, planners = COMMITTED[run]
    if not (root / "compact.json").is_file():
        pytest.skip(f"no committed {run} run")
    for planner in planners:
        record = read_condition_file(root / env / human / f"{planner}.jsonl.gz", root)[0].record
        overrides = [f"env={env}", f"human={human}", f"planner={planner}"]
        config = compose_config([*overrides, f"trial={record.key.trial}"])
        assert records.config_hash(config) == record.config_hash, (run, planner)


@pytest.mark.parametrize("name", sorted(CURVE))
def test_a_curve_point_is_casi_with_another_threshold_only(name: str) -> None:
    settings = build_settings(compose_config([f"planner={name}"]))
    paper = build_settings(compose_config(["planner=casi_06"]))
    omega = CURVE[name]
    block = settings.config["planner"]
    assert block == {
        "name": name,
        "label": f"CASI ({omega:g})" if omega != 1.0 else "CASI (1.0)",
        "safety": "casi",
        "omega_max": omega,
        "omega_max_judged": omega,  # its own Omega_max is the guarantee it is tested on
    }
    assert name == "casi_" + f"{omega:.2f}".rstrip("0").replace(".", "").ljust(2, "0")
    assert settings.judge.omega_max == omega
    assert settings.planner.safety_params.omega_max == omega
    safety = dataclasses.replace(settings.planner.safety_params, omega_max=0.6)
    assert dataclasses.replace(settings.planner, safety_params=safety) == paper.planner
    differing = {k for k in settings.config if settings.config[k] != paper.config[k]}
    assert differing == {"planner"}


def test_the_curve_experiments_sweep_the_new_points() -> None:
    assert experiment_planners("omega_curve") == tuple(CURVE)
    assert experiment_planners("omega_curve_stress") == tuple(CURVE)
    assert experiment_planners("stress") == ("none", "ca", "casi_06", "casi_03")
    assert not set(CURVE) & set(PLANNERS)  # the paper's points are not rerun
    params = compose_config(["experiment=omega_curve"], with_hydra=True)["hydra"]["sweeper"]
    paper = compose_config(["experiment=paper"], with_hydra=True)["hydra"]["sweeper"]
    for axis in ("env", "human", "trial"):
        assert params["params"][axis] == paper["params"][axis]
    stress = compose_config(["experiment=stress"], with_hydra=True)["hydra"]["sweeper"]
    lunge = compose_config(["experiment=omega_curve_stress"], with_hydra=True)["hydra"]["sweeper"]
    for axis in ("env", "human", "trial"):
        assert lunge["params"][axis] == stress["params"][axis]


def test_every_threshold_is_its_own_nlp_library() -> None:
    """Omega_max is a constant of the compiled NLP (S5's rho), so each point has its own
    libraries, one per GP buffer size, none shared with the paper's planners."""
    curve = planner_libraries(["experiment=omega_curve"], experiment_planners("omega_curve"))
    paper = planner_libraries([])
    sizes = len(paper) // len(PLANNERS)
    assert len(curve) == sizes * len(CURVE)
    keys = [library.key for _, library in curve]
    if any(key is None for key in keys):
        pytest.skip("code generation is off in this environment")
    assert len(set(keys)) == len(keys)
    assert not set(keys) & {library.key for _, library in paper}


def test_nlp_cache_names_an_unknown_experiment(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["build", "--experiment", "no_such_experiment"]) == 2
    err = capsys.readouterr().err
    assert "conf/experiment/no_such_experiment.yaml" in err and len(err.strip().splitlines()) == 1
