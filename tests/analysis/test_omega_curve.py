"""analysis.omega_curve (docs/extensions.md, S13.4): the t-intervals against known values and
their coverage, the paired tests and where the advantage begins on constructed trials, the
refusal of baseline trials that are not the curve's, and a real tiny sweep end to end."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.collect import InputError, write_csv
from analysis.omega_curve import (
    BASELINE_FILE,
    BEHAVIOURS_FILE,
    CURVE_FILE,
    PLANNERS_FILE,
    POOLED,
    CurveInput,
    advantage,
    curve_table,
    main,
    onset,
    read_summaries,
    t_interval,
)

REPO = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------ the confidence interval


def test_t_interval_of_a_known_sample() -> None:
    """1..5: mean 3, s = sqrt(2.5), t_{0.975, 4} = 2.7764451 (tables): half-width 1.963243."""
    mean, low, high, n = t_interval(np.array([1.0, 2.0, 3.0, 4.0, 5.0, np.nan]))
    assert (mean, n) == (3.0, 5)
    half = 2.7764451051977987 * np.sqrt(2.5) / np.sqrt(5)
    assert low == pytest.approx(3.0 - half, rel=1e-12) and high == pytest.approx(3.0 + half)
    assert half == pytest.approx(1.963243, abs=1e-6)
    assert t_interval(np.array([2.0, 2.0, 2.0]))[1:3] == (2.0, 2.0)  # no spread: the point
    assert np.isnan(t_interval(np.array([4.0]))[1]) and t_interval(np.array([]))[3] == 0


def test_t_interval_covers_the_mean_95_percent_of_the_time() -> None:
    """4000 normal samples of 12 (fixed seed): the coverage is 0.95 within 3 binomial sd."""
    rng = np.random.default_rng(2021)
    hits = 0
    runs = 4000
    for _ in range(runs):
        _, low, high, _ = t_interval(rng.normal(7.0, 2.0, 12))
        hits += low <= 7.0 <= high
    assert abs(hits / runs - 0.95) < 3 * np.sqrt(0.95 * 0.05 / runs)
    # A 90% interval is narrower, and covers less often: the level is used.
    assert t_interval(np.arange(10.0), 0.90)[2] < t_interval(np.arange(10.0))[2]


# ------------------------------------------------------------------ tests and onset


def _input(effects: dict[str, float], unsafe: dict[str, int]) -> CurveInput:
    """Two envs x 1 behaviour x 15 trials; CA's #Itr 10 + noise; each CASI point ``effect``
    steps fewer in every pair (0: the same trials as CA), ``unsafe`` collisions in trial 0."""
    rng = np.random.default_rng(5)
    rows = []
    base = {(e, t): 10 + int(rng.integers(0, 4)) for e in ("env1", "env2") for t in range(15)}
    omegas = {"casi_01": 0.1, "casi_02": 0.2, "casi_06": 0.6}
    for planner in ("ca", *omegas):
        for (env, trial), itr in base.items():
            shift = effects.get(planner, 0.0)
            rows.append(
                {
                    "env": env,
                    "human": "indep",
                    "planner": planner,
                    "trial": trial,
                    "seed": trial,
                    "status": "ok",
                    "n_itr": itr - shift,
                    "n_unsafe_collisions": float(unsafe.get(planner, 0) if trial == 0 else 0),
                    "n_safe_collisions": 1.0,
                }
            )
    planners = pd.DataFrame(
        [{"planner": "ca", "label": "CA", "safety": "ca", "omega_max": np.nan}]
        + [{"planner": p, "label": p, "safety": "casi", "omega_max": o} for p, o in omegas.items()]
    )
    planners["omega_max_judged"] = planners["omega_max"].fillna(0.3)
    return CurveInput(pd.DataFrame(rows), planners, {"indep": "H-Indep-R"}, ("synthetic",))


def test_the_advantage_begins_where_casi_is_below_ca_in_every_pair() -> None:
    data = _input({"casi_02": 2.0, "casi_06": 4.0}, {"casi_01": 2})
    tests = advantage(data)
    by = tests.set_index("planner")
    assert not by.loc["casi_01", "below_ca"] and by.loc["casi_01", "p_value"] == 1.0
    assert by.loc["casi_02", "below_ca"] and by.loc["casi_06", "below_ca"]
    assert by.loc["casi_02", "mean_difference"] == -2.0 and by.loc["casi_02", "n_pairs"] == 30
    assert by.loc["casi_02", "p_holm"] >= by.loc["casi_02", "p_value"]
    start = onset(tests).iloc[0]
    assert start["smallest_omega_below_ca"] == 0.2 and start["below_ca_at_every_larger"]
    assert start["unsafe_at_smallest"] == 0 and start["smallest_omega_with_unsafe"] == 0.1
    # CASI above CA is not an advantage, however significant.
    worse = onset(advantage(_input({"casi_01": -3.0, "casi_02": -3.0, "casi_06": -3.0}, {})))
    assert np.isnan(worse.iloc[0]["smallest_omega_below_ca"])


def test_the_curve_table_pools_and_splits_the_environments() -> None:
    data = _input({"casi_06": 4.0}, {})
    table = curve_table(data)
    pooled = table.loc[table["env"] == POOLED].set_index("planner")
    assert pooled.loc["ca", "omega_max"] == 0.0  # CA is the limit at Omega_max = 0
    assert list(pooled.index) == ["ca", "casi_01", "casi_02", "casi_06"]
    assert (pooled["n"] == 30).all()
    trials = data.trials
    expected = t_interval(trials.loc[trials["planner"] == "casi_06", "n_itr"].to_numpy())
    got = pooled.loc["casi_06", ["n_itr_mean", "n_itr_low", "n_itr_high"]].to_numpy(float)
    np.testing.assert_allclose(got, expected[:3])
    env1 = table.loc[(table["env"] == "env1") & (table["planner"] == "casi_06")].iloc[0]
    assert env1["n"] == 15
    # A lower bound below the smallest count is clipped there.
    assert (table["n_unsafe_collisions_low"] >= 0).all()


def _write_summaries(root: Path, data: CurveInput, baseline: list[str]) -> Path:
    trials = data.trials
    write_csv(trials.loc[~trials["planner"].isin(baseline)], root / CURVE_FILE)
    write_csv(trials.loc[trials["planner"].isin(baseline)], root / BASELINE_FILE)
    write_csv(data.planners, root / PLANNERS_FILE)
    write_csv(pd.DataFrame({"human": ["indep"], "label": ["H-Indep-R"]}), root / BEHAVIOURS_FILE)
    return root


def test_summaries_whose_baseline_seeds_differ_are_refused(tmp_path: Path) -> None:
    data = _input({"casi_02": 2.0}, {})
    root = _write_summaries(tmp_path, data, ["ca", "casi_06"])
    assert len(read_summaries(root).trials) == len(data.trials)
    base = pd.read_csv(root / BASELINE_FILE)
    base.loc[3, "seed"] = 999
    write_csv(base, root / BASELINE_FILE)
    with pytest.raises(InputError, match="differ in seed"):
        read_summaries(root)
    planners = pd.read_csv(root / PLANNERS_FILE)
    write_csv(planners.loc[planners["safety"] != "ca"], root / PLANNERS_FILE)
    assert main(["report", str(root), "--out", str(tmp_path / "r")]) == 2


# ------------------------------------------------------------------ a real sweep, end to end


def _sweep(results: Path, *overrides: str) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("HYDRA_")}
    env.update({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    command = [
        sys.executable,
        "-m",
        "pipeline.run",
        "-m",
        f"results_dir={results}",
        "env=env1",
        "human=indep",
        "trial=range(0,2)",
        "hydra.launcher.n_jobs=1",
        "codegen.mode=off",  # 3-step trials: interpreting is faster than compiling
        *overrides,
    ]
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]


@pytest.fixture(scope="module")
def tiny_curve(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """experiment=omega_curve cut to env1 x indep x {0.1, 1.0} x 2 trials of 3 steps, a
    baseline run of CA and CASI (0.3) with the same settings, and one with another setting."""
    root = tmp_path_factory.mktemp("omega")
    steps = "loop.max_steps=3"
    _sweep(root / "run", "experiment=omega_curve", "planner=casi_01,casi_10", steps)
    _sweep(root / "base", "experiment=paper", "planner=ca,casi_03", steps)
    _sweep(root / "other", "experiment=paper", "planner=ca,casi_03", "loop.max_steps=4")
    return root


@pytest.mark.usefixtures("encoded_figures")
def test_a_tiny_sweep_through_summaries_and_report(tiny_curve: Path) -> None:
    summaries, out = tiny_curve / "summaries", tiny_curve / "report"
    base = ["--baseline", str(tiny_curve / "base"), "--baseline-planners", "ca,casi_03"]
    assert main(["summarise", str(tiny_curve / "run"), str(summaries), *base]) == 0
    curve = pd.read_csv(summaries / CURVE_FILE)
    assert sorted(curve["planner"].unique()) == ["casi_01", "casi_10"] and len(curve) == 4
    baseline = pd.read_csv(summaries / BASELINE_FILE)
    assert sorted(baseline["planner"].unique()) == ["ca", "casi_03"]
    planners = pd.read_csv(summaries / PLANNERS_FILE).set_index("planner")
    assert planners.loc["casi_10", "omega_max_judged"] == 1.0
    assert planners.loc["ca", "safety"] == "ca"
    provenance = pd.read_csv(summaries / "provenance.csv")  # the swept trials' own
    keys = ["env", "human", "planner", "trial"]
    assert provenance[keys].equals(curve[keys]) and provenance["git_commit"].notna().all()
    assert main(["report", str(summaries), "--out", str(out)]) == 0
    table = pd.read_csv(out / "omega_curve.csv")
    pooled = table.loc[table["env"] == POOLED]
    assert list(pooled["planner"]) == ["ca", "casi_01", "casi_03", "casi_10"]
    assert (pooled["n"] == 2).all() and (pooled["n_itr_mean"] == 3).all()  # 3-step trials
    assert (out / "fig_omega_curve.png").stat().st_size > 0
    assert len(pd.read_csv(out / "advantage.csv")) == 3  # every CASI point against CA
    assert "Where the safe-impact advantage begins" in (out / "OMEGA_CURVE.md").read_text()


def test_a_baseline_of_another_config_is_refused(
    tiny_curve: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = ["--baseline", str(tiny_curve / "other"), "--baseline-planners", "ca"]
    target = tiny_curve / "refused"
    assert main(["summarise", str(tiny_curve / "run"), str(target), *other]) == 2
    err = capsys.readouterr().err
    assert "loop.max_steps" in err and "env1/indep/ca/trial 0" in err
    assert not (target / BASELINE_FILE).exists()
    missing = ["--baseline", str(tiny_curve / "base"), "--baseline-planners", "casi_06"]
    assert main(["summarise", str(tiny_curve / "run"), str(target), *missing]) == 2
    assert "no ok trial of casi_06" in capsys.readouterr().err
