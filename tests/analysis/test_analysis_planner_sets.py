"""The analysis of any set of planners, not only the paper's three (docs/extensions.md).

Table II, the tests and the figures take whatever planners a sweep has; the paper's claims are
checked on the planners that stand in their roles (the noise-aware variants in a sweep of them)
and only where they apply: claim (a) not on the unconstrained baseline, claims (b)-(e) not in a
sweep without CASI.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from analysis.__main__ import main
from analysis.claims import planner_roles
from analysis.impacts import COLUMNS, impact_rows
from analysis.tables import order_planners, planner_label
from analysis.variants import NOMINAL_COVERAGE
from analysis.variants import main as variants_main
from tests.analysis import synthetic

PAPER = {"ca": ("ca", None), "casi_06": ("casi", 0.6), "casi_03": ("casi", 0.3)}


def test_roles_of_the_paper_planners_are_themselves() -> None:
    assert planner_roles(PAPER) == {"ca": "ca", "casi_06": "casi_06", "casi_03": "casi_03"}


def test_roles_of_variants_are_the_variants() -> None:
    variants = {"ca_pn": ("ca", None), "casi_06_pn": ("casi", 0.6), "casi_03_pn": ("casi", 0.3)}
    assert planner_roles(variants) == {
        "ca": "ca_pn",
        "casi_06": "casi_06_pn",
        "casi_03": "casi_03_pn",
    }
    # With the standard planner beside its variant, the standard keeps its role.
    assert planner_roles({**PAPER, "ca_pn": ("ca", None)})["ca"] == "ca"
    # Two unnamed candidates: ambiguous, the role stays empty; the baseline fills none.
    both = {"mine": ("casi", 0.6), "yours": ("casi", 0.6), "none": ("none", None)}
    assert planner_roles(both) == {}


def test_extension_planners_are_ordered_and_labelled() -> None:
    names = ["none", "ca", "casi_06_pn", "zz", "casi_06"]
    assert order_planners(names) == ["casi_06", "ca", "casi_06_pn", "none", "zz"]
    assert planner_label("ca_pn") == "CA pn" and planner_label("zz") == "zz"


def _report(tmp_path: Path, planners: tuple[str, ...], name: str) -> tuple[Path, pd.DataFrame]:
    keys = synthetic.all_keys(envs=("env1",), humans=("indep",), planners=planners, n_trials=3)
    sweep = synthetic.write_sweep(tmp_path / name, keys)
    out = tmp_path / f"report_{name}"
    assert main([str(sweep.root), "--out", str(out)]) == 0
    return out, pd.read_csv(out / "claims.csv")


def test_a_sweep_with_the_baseline(tmp_path: Path) -> None:
    """Stress-like: the paper's planners and ``none``. Every claim is checked, but (a) not on
    the baseline; the baseline is in Table II, the tests and the figures."""
    out, claims = _report(tmp_path, ("none", "ca", "casi_06", "casi_03"), "stress")
    unsafe = claims.loc[claims["claim_id"] == "a", "comparison"].tolist()
    assert unsafe == ["CASI (0.6)", "CASI (0.3)", "CA"]
    assert set(claims["claim_id"]) == {"a", "b", "c", "d", "e"}
    table = (out / "table2.md").read_text()
    assert "| #Itr | None |" in table and "| #UnsafeColl | None |" in table
    tests = pd.read_csv(out / "wilcoxon.csv")
    assert {"none"} <= set(tests["planner_a"]) | set(tests["planner_b"])
    report = (out / "REPORT.md").read_text()
    assert "| None |" in report  # impact potential and containment rows of the baseline
    for figure in ("fig6_itr", "fig_impact_potential", "fig_safecoll", "fig4_snapshot"):
        assert (out / f"{figure}.png").is_file()  # drawn (tests/conftest.py), none failed


def test_a_sweep_without_casi_checks_only_what_applies(tmp_path: Path) -> None:
    _, claims = _report(tmp_path, ("none", "ca"), "no_casi")
    assert claims["claim_id"].tolist() == ["a"]  # (b)-(e) compare CASI with CA: left out
    assert claims["comparison"].tolist() == ["CA"]


def test_a_sweep_of_variants_checks_the_claims_on_them(tmp_path: Path) -> None:
    _, claims = _report(tmp_path, ("ca_pn", "casi_06_pn"), "variants")
    assert set(claims["claim_id"]) == {"a"}  # (b)-(e) all involve CASI (0.3)
    out, mixed = _report(tmp_path, ("ca_pn", "casi_06_pn", "casi_03"), "mixed")
    assert set(mixed["claim_id"]) == {"a", "b", "c", "d", "e"}
    claim_c = mixed.loc[mixed["claim_id"] == "c"].iloc[0]
    assert claim_c["comparison"] == "CASI (0.6) pn vs CASI (0.3)"
    # Fig. 4 shows the planners in the roles of CASI (0.6) and CA.
    assert (out / "fig4_snapshot.png").is_file()  # drawn (tests/conftest.py)
    assert "CASI (0.6) pn" in (out / "REPORT.md").read_text()


@pytest.mark.usefixtures("encoded_figures")
def test_variants_are_paired_with_their_standard_planners(tmp_path: Path) -> None:
    base = synthetic.write_sweep(tmp_path / "base", synthetic.all_keys(planners=("ca",)))
    keys = synthetic.all_keys(envs=("env1",), planners=("ca_pn",))
    variant = synthetic.write_sweep(tmp_path / "variant", keys)
    out = tmp_path / "paired"
    assert (
        variants_main([str(base.root), str(variant.root), "--pair", "ca=ca_pn", "--out", str(out)])
        == 0
    )
    table = pd.read_csv(out / "variants.csv")
    pooled = table.loc[(table["env"] == "all") & (table["metric"] == "n_itr")].iloc[0]
    # Only env1 (the cells the variant ran) is paired: 3 behaviours x 5 trials; the synthetic
    # variant is planted exactly like its standard planner, so no difference at all.
    assert pooled["n_pairs"] == 15 and pooled["difference"] == 0.0
    text = (out / "VARIANTS.md").read_text()
    assert f"{NOMINAL_COVERAGE:.3f}" in text and "| CA | " in text
    assert (out / "fig_variants.png").stat().st_size > 0


def test_a_partial_variant_run_is_compared_with_the_same_trials(tmp_path: Path) -> None:
    """A variant run of a few trials (a slice of its experiment) counts the standard planner's
    trials, goals reached and unsafe collisions over those trials only, not the whole cell."""
    base = synthetic.write_sweep(tmp_path / "base", synthetic.all_keys(planners=("ca",)))
    keys = synthetic.all_keys(envs=("env1",), humans=("indep",), planners=("ca_pn",), n_trials=2)
    variant = synthetic.write_sweep(tmp_path / "variant", keys)
    out = tmp_path / "paired"
    arguments = [str(base.root), str(variant.root), "--pair", "ca=ca_pn", "--out", str(out)]
    assert variants_main(arguments) == 0
    text = (out / "VARIANTS.md").read_text()
    section = text.split("## Trials reaching the goal and unsafe collisions")[1]
    (row,) = [line for line in section.splitlines() if line.startswith("| CA | ")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "2" and cells[6] == "2"  # trials: standard, variant
    assert int(cells[2]) <= 2 and int(cells[7]) <= 2  # goals reached among them


def test_variants_refuse_trials_that_are_not_paired(tmp_path: Path) -> None:
    base = synthetic.write_sweep(tmp_path / "base", synthetic.all_keys(planners=("ca",)))
    variant = synthetic.write_sweep(tmp_path / "variant", synthetic.all_keys(planners=("ca_pn",)))
    out = tmp_path / "paired"
    assert (
        variants_main(
            [str(base.root), str(variant.root), "--pair", "casi_06=ca_pn", "--out", str(out)]
        )
        == 2
    )


@pytest.mark.parametrize("text", ["ca", "=ca_pn", "ca="])
def test_a_bad_pair_is_refused(text: str, tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        variants_main([str(tmp_path), str(tmp_path), "--pair", text, "--out", str(tmp_path)])


def test_impacts_are_taken_at_the_worst_instant(tmp_path: Path) -> None:
    """The planted collisions (tests/analysis/synthetic.py): one row each, its Omega, its verdict
    and the planted speeds at the worst sub-step."""
    sweep = synthetic.write_sweep(tmp_path / "sweep", synthetic.all_keys(envs=("env1",)))
    rows = impact_rows(sweep.root)
    # what read_impact_rows requires of a summary is what the rows are (analysis.impacts.COLUMNS)
    assert tuple(rows.columns) == COLUMNS
    planted = {(k[1], k[2], k[3], step): omega for (k, step), omega in sweep.omegas.items()}
    assert len(rows) == len(planted)
    for row in rows.itertuples():
        omega = planted[(row.human, row.planner, row.trial, row.step)]
        assert row.omega == pytest.approx(omega, rel=1e-9)
        assert row.unsafe == (omega > synthetic.OMEGA_JUDGED[row.planner])
        relative = omega / synthetic.IMPACT_FACTOR
        assert abs(row.robot_speed - row.human_speed) <= relative + 1e-9


def test_a_run_kept_as_summaries_rebuilds_its_impacts_and_its_pairing(tmp_path: Path) -> None:
    """analysis.summaries (docs/records.md, "Summaries"): IMPACTS.md from the per-collision
    summary is IMPACTS.md from the records (but for the source it names), and the pairing from
    the per-trial summary is the pairing from the records, labels included."""
    from analysis import labels
    from analysis.impacts import main as impacts_main
    from analysis.summaries import main as summaries_main

    sweep = synthetic.write_sweep(tmp_path / "sweep", synthetic.all_keys(envs=("env1",)))
    summaries = tmp_path / "summaries"
    assert summaries_main([str(sweep.root), str(summaries)]) == 0
    assert impacts_main([str(sweep.root), "--out", str(tmp_path / "from_records")]) == 0
    assert impacts_main([str(summaries / "impacts.csv"), "--out", str(tmp_path / "from_rows")]) == 0
    assert not (tmp_path / "from_rows" / "impacts.csv").exists()  # the rows are the input
    a = (tmp_path / "from_records" / "IMPACTS.md").read_text().splitlines()
    b = (tmp_path / "from_rows" / "IMPACTS.md").read_text().splitlines()
    assert a[1:] == b[1:] and len(a) > 3
    assert a[0] != b[0] and "impacts.csv" in b[0]
    pairs = ["--pair", "ca=casi_03"]
    planners = pd.read_csv(summaries / "planners.csv")
    planners.loc[planners["planner"] == "casi_03", "label"] = "CASI low"
    planners.to_csv(summaries / "planners.csv", index=False)
    for name, variants in (("records", sweep.root), ("rows", summaries / "trials.csv")):
        labels.forget()  # each pairing learns its labels from its own input
        out = tmp_path / f"paired_{name}"
        assert variants_main([str(sweep.root), str(variants), *pairs, "--out", str(out)]) == 0
    labels.forget()
    by_records = (tmp_path / "paired_records" / "variants.csv").read_text()
    assert by_records == (tmp_path / "paired_rows" / "variants.csv").read_text()
    assert "CASI low" not in (tmp_path / "paired_records" / "VARIANTS.md").read_text()
    assert "CASI low" in (tmp_path / "paired_rows" / "VARIANTS.md").read_text()


def test_an_impacts_table_without_its_columns_is_refused(tmp_path: Path) -> None:
    from analysis.impacts import main as impacts_main

    bad = tmp_path / "impacts.csv"
    bad.write_text("env,human,planner\nenv1,indep,ca\n")
    assert impacts_main([str(bad)]) == 2
    other = tmp_path / "impacts.txt"
    other.write_text("x")
    assert impacts_main([str(other)]) == 2


def test_a_label_table_without_its_columns_is_refused(tmp_path: Path) -> None:
    from analysis.collect import InputError
    from analysis.compare import load_run
    from analysis.summaries import main as summaries_main

    sweep = synthetic.write_sweep(tmp_path / "sweep", synthetic.all_keys(envs=("env1",)))
    assert summaries_main([str(sweep.root), str(tmp_path / "s")]) == 0
    (tmp_path / "s" / "behaviours.csv").write_text("name,label\nindep,H\n")
    with pytest.raises(InputError, match=r"behaviours\.csv: expected the columns 'human'"):
        load_run(tmp_path / "s" / "trials.csv")
