# One command runs the study, one proves it works. Every target creates .venv on first use.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# (nproc counts OMP_NUM_THREADS as a limit: asked without it, or every sweep gets one worker.)
JOBS ?= $(shell env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc 2>/dev/null || echo 2)
RESULTS ?= results
comma := ,

# BLAS/OpenMP threads: one per worker process; parallelism comes from the workers (S9).
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export MPLBACKEND := Agg
# Bytecode is cached (in __pycache__/, ignored by git), whatever the shell says: the venv is
# installed without pip's byte-compile (below), so a module is compiled once, on its first
# import, and only if some command imports it. With PYTHONDONTWRITEBYTECODE=1 (the project's
# machine sets it) every process would compile its imports from source again.
export PYTHONDONTWRITEBYTECODE :=

.DEFAULT_GOAL := help

.PHONY: help
help: ## List the targets
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  \033[36m%-14s\033[0m %s\n", $$1, $$2}'

# What the sweep, a trial, the analysis and its checks import (the rest compiles on first use).
WARM_IMPORTS := import pipeline.run, pipeline.loop.trial, pipeline.campaign.runner, \
  hydra_plugins.casi_sweeper.sweeper, hydra_plugins.hydra_joblib_launcher.joblib_launcher, \
  analysis.__main__, analysis.check_report, scipy.stats, scipy.interpolate, pymunk, casadi, \
  matplotlib.pyplot, matplotlib.backends.backend_agg, matplotlib.backends.backend_pdf

# Each step says what it does (silently with --quiet). --no-compile: pip's byte-compile of
# every module of every package (ray, scipy, pandas...) was 31 of the 45 s the pinned set took
# from pip's cache, for modules most commands never import; the last step compiles those the
# commands do import, once (docs/performance.md, "The venv"). The editable install filters one
# setuptools notice by its text: for a flat layout it warns that folders named like a package
# may shadow it, which is this repository's layout on purpose (the commands run from its root).
$(STAMP): requirements.lock pyproject.toml
	@test -x $(PY) || { echo "make venv: creating $(VENV) with $(PYTHON)"; $(PYTHON) -m venv $(VENV); }
	@echo "make venv: upgrading pip"
	@$(PY) -m pip install --quiet --upgrade pip
	@echo "make venv: installing the pinned set of requirements.lock (about 15 s from pip's cache)"
	@$(PY) -m pip install --quiet --no-compile -r requirements.lock
	@echo "make venv: installing this project in editable mode"
	@PYTHONWARNINGS="ignore:Editable installation" $(PY) -m pip install --quiet --no-compile --no-deps -e .
	@echo "make venv: compiling the modules the commands import (about 8 s)"
	@$(PY) -c "$(WARM_IMPORTS)"
	@touch $(STAMP)
	@echo "make venv: $(VENV) is ready ($(PY))"

.PHONY: venv
venv: $(STAMP) ## Create .venv from the pinned set (requirements.lock)

.PHONY: lint
lint: $(STAMP) ## ruff (lint + format check), mypy and the import contracts (pyproject.toml)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports --no-cache

.PHONY: format
format: $(STAMP) ## Apply ruff's formatter and safe fixes
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# The suite runs on pytest-xdist workers, one more than the cores: many tests wait on the
# sweeps they start, so a third worker fills the idle core (TEST_JOBS=1: in this process).
# --dist worksteal: a worker that runs out of tests takes queued ones from the others, so the
# suite does not end on one worker finishing the long tests it was dealt at the start.
TEST_JOBS ?= $(shell echo $$(( $(JOBS) + 1 )))
PYTEST_JOBS = $(if $(filter 1,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist worksteal)

.PHONY: test
test: lint ## Lint, type-check and run the test suite (what CI runs)
	$(PY) -m pytest -m "not slow" $(PYTEST_JOBS)

.PHONY: test-slow
test-slow: $(STAMP) ## The long checks (pytest -m slow)
	$(PY) -m pytest -m slow $(PYTEST_JOBS)

# Sub-steps kept in the committed compact records: those closer than this (m), just above the
# S8 collision distance of 0.05 m, so the audit recomputes every collision exactly.
CONTACT_MARGIN := 0.06

.PHONY: reproduce
reproduce: $(STAMP) ## The whole study: 1350 trials on local workers, then the analysis (results/paper/)
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS)
	$(PY) -m pipeline.run -m experiment=paper results_dir=$(RESULTS)/paper hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/paper $(RESULTS)/paper/records --force --margin $(CONTACT_MARGIN)
	$(MAKE) --no-print-directory report UPDATE=1

.PHONY: reproduce-original
reproduce-original: $(STAMP) ## The whole grid under the original's behaviour (fidelity=original, results/paper_original/)
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS) fidelity=original
	$(PY) -m pipeline.run -m experiment=paper fidelity=original results_dir=$(RESULTS)/paper_original hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/paper_original $(RESULTS)/paper_original/records --force --margin $(CONTACT_MARGIN)
	$(MAKE) --no-print-directory report UPDATE=1

# The ablation's runs whose compact records are committed (the others: per-trial summaries only).
ABLATION_RECORDS := solid_obstacles

.PHONY: ablation
ablation: $(STAMP) ## Every fidelity switch flipped alone on env1+env2 (7560 trials), summaries and report (results/ablation/)
	$(PY) -m pipeline.campaign.ablation --out $(RESULTS)/ablation/runs --jobs $(JOBS)
	$(PY) -m analysis.ablation summarise $(RESULTS)/ablation/runs $(RESULTS)/ablation/summaries
	$(PY) -m analysis.ablation baseline $(RESULTS)/paper/records $(RESULTS)/ablation/summaries/corrected.csv
	$(PY) -m analysis.ablation baseline $(RESULTS)/paper_original/records $(RESULTS)/ablation/summaries/original.csv
	for run in $(ABLATION_RECORDS); do \
	  $(PY) -m analysis.compact $(RESULTS)/ablation/runs/$$run $(RESULTS)/ablation/records/$$run --force --margin $(CONTACT_MARGIN) || exit 1; \
	done
	$(MAKE) --no-print-directory report-ablation UPDATE=1

# A report target checks before it writes: it rebuilds the report into a temporary folder and
# compares it with the committed one (text exactly, numbers within a relative 1e-9: see
# analysis/check_report.py), fails naming the first differing lines, and writes nothing. With
# UPDATE=1 (what the run targets pass) a report that differs is replaced by its rebuild; one that
# checks is left untouched either way.
CHECK = $(PY) -m analysis.check_report $(if $(UPDATE),--update)

# The checks are independent processes (each report its own temporary folder), so a report
# target runs them side by side, REPORT_JOBS at a time (default: the cores). Their lines are
# passed on as they are written (no --output-sync, which holds a job's lines until it ends), and
# each names its report: check_report says which report it starts, and ends with how long it
# took. Each check of `make report` is a target of its own (check-*).
REPORT_JOBS ?= $(JOBS)
PARALLEL = --no-print-directory -j$(REPORT_JOBS)
REPORT_CHECKS := check-paper $(if $(wildcard $(RESULTS)/paper_original/records),check-paper-original) \
  $(if $(wildcard $(RESULTS)/human_unaware/records),check-human-unaware) \
  $(if $(wildcard $(RESULTS)/ablation/summaries),check-ablation) check-omega-curve
BEYOND_CHECKS := $(if $(wildcard $(RESULTS)/stress_pn/summaries),report-stress-pn) \
  $(if $(wildcard $(RESULTS)/stress_fast/records),report-stress-fast) \
  $(if $(wildcard $(RESULTS)/baselines/records $(RESULTS)/baselines_stress/records),report-baselines)

.PHONY: report
report: $(STAMP) ## Check every committed report against its rebuild from the committed records (writes nothing; UPDATE=1 replaces one that differs)
	@$(MAKE) $(PARALLEL) $(REPORT_CHECKS)

.PHONY: report-all
report-all: $(STAMP) ## make report and report-beyond: every committed report, REPORT_JOBS checks at a time
	@$(MAKE) $(PARALLEL) $(REPORT_CHECKS) check-stress check-impacts check-noise-aware check-paired $(BEYOND_CHECKS)

.PHONY: check-paper check-paper-original check-human-unaware check-ablation
check-paper:
	$(CHECK) $(RESULTS)/paper/records $(RESULTS)/paper/report
check-paper-original:
	$(CHECK) $(RESULTS)/paper_original/records $(RESULTS)/paper_original/report
check-human-unaware:
	$(CHECK) $(RESULTS)/human_unaware/records $(RESULTS)/human_unaware/report
check-ablation:
	$(ABLATION_CHECK)

.PHONY: human-unaware
human-unaware: $(STAMP) ## The earlier human (fidelity.human_plan=unaware) on env1+env2 (540 trials), the "before" of the human's fix (results/human_unaware/)
	$(PY) -m pipeline.run -m experiment=ablation fidelity.human_plan=unaware results_dir=$(RESULTS)/human_unaware hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/human_unaware $(RESULTS)/human_unaware/records --force --margin $(CONTACT_MARGIN)
	$(MAKE) --no-print-directory report UPDATE=1

# The paths figure of the ablation report: its trials with the earlier human (human_plan: unaware),
# under corrected (the human that knows its world), without solid shapes, and under original.
ABLATION_PATHS := analysis.ablation paths --cell env2,away_robot,ca --trial 0 --trial 2 --trial 4 --trial 5 --trial 8 \
  --run human_plan=$(RESULTS)/human_unaware/records --run corrected=$(RESULTS)/paper/records \
  --run solid_obstacles=$(RESULTS)/ablation/records/solid_obstacles --run original=$(RESULTS)/paper_original/records \
  --out {out}/fig_away_paths.png

ABLATION_CHECK = $(CHECK) $(RESULTS)/ablation/report --writer "analysis.ablation report $(RESULTS)/ablation" \
  --writer "$(ABLATION_PATHS)"

.PHONY: report-ablation
report-ablation: $(STAMP) ## Check results/ablation/report against its rebuild from results/ablation/ alone (UPDATE=1 replaces it)
	@$(MAKE) --no-print-directory check-ablation

# Beyond the paper (docs/extensions.md): the stress tests of the safe-impact constraint and the
# noise-aware ellipsoids, each a sweep whose compact records and report are committed. A run
# of planner variants (the noise-aware *_pn) is paired trial by trial with the standard
# planners' run of the same seeds (analysis.variants): its baseline is a per-trial table of
# that run on the variants' environments, written by `analysis.ablation baseline` from the
# committed records and committed beside the variants, so that the pairing is rebuilt from
# the variants' folder alone. A run target creates its report folders first: a report check
# compares with a folder that exists (on a first run, an empty one, which UPDATE=1 fills).
NOISE_AWARE_PAIRS := --pair ca=ca_pn --pair casi_06=casi_06_pn --pair casi_03=casi_03_pn
NOISE_AWARE_BASELINE := $(RESULTS)/noise_aware/paper_baseline_trials.csv
STRESS_PN_BASELINE := $(RESULTS)/stress_pn/stress_baseline_trials.csv

.PHONY: stress
stress: $(STAMP) ## Stress test: a lunging human, planners none/CA/CASI (600 trials), records and report (results/stress/)
	$(PY) -m pipeline.run -m experiment=stress results_dir=$(RESULTS)/stress hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/stress $(RESULTS)/stress/records --force --margin $(CONTACT_MARGIN)
	mkdir -p $(RESULTS)/stress/report $(RESULTS)/stress/impacts
	$(MAKE) --no-print-directory report-stress UPDATE=1

.PHONY: report-stress
report-stress: $(STAMP) ## Check results/stress/report and impacts against their rebuild (UPDATE=1 replaces them)
	@$(MAKE) $(PARALLEL) check-stress check-impacts

.PHONY: check-stress check-impacts
check-stress:
	$(CHECK) $(RESULTS)/stress/records $(RESULTS)/stress/report
check-impacts:
	$(CHECK) $(RESULTS)/stress/impacts --writer "analysis.impacts $(RESULTS)/stress/records"

.PHONY: noise-aware
noise-aware: $(STAMP) ## Noise-aware ellipsoids: the *_pn planners on env1+env2, 3 behaviours (540 trials), records, report, pairing with results/paper (results/noise_aware/)
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS) --experiment noise_aware
	$(PY) -m pipeline.run -m experiment=noise_aware results_dir=$(RESULTS)/noise_aware hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/noise_aware $(RESULTS)/noise_aware/records --force --margin $(CONTACT_MARGIN)
	$(PY) -m analysis.ablation baseline $(RESULTS)/paper/records $(NOISE_AWARE_BASELINE) --envs env1,env2
	mkdir -p $(RESULTS)/noise_aware/report $(RESULTS)/noise_aware/paired
	$(MAKE) --no-print-directory report-noise-aware UPDATE=1

.PHONY: report-noise-aware
report-noise-aware: $(STAMP) ## Check results/noise_aware/report and its pairing with results/paper against their rebuild (UPDATE=1 replaces them)
	@$(MAKE) $(PARALLEL) check-noise-aware check-paired

.PHONY: check-noise-aware check-paired
check-noise-aware:
	$(CHECK) $(RESULTS)/noise_aware/records $(RESULTS)/noise_aware/report
check-paired:
	$(CHECK) $(RESULTS)/noise_aware/paired \
	  --writer "analysis.variants $(NOISE_AWARE_BASELINE) $(RESULTS)/noise_aware/records $(NOISE_AWARE_PAIRS)"

# stress_pn is committed as per-trial summaries (analysis.summaries: trials.csv, impacts.csv and
# the label tables), not records: its lunge trials run to the step limit in contact and weigh
# 80 kB a trial compacted (37 MB), its summaries 3 kB. Its pairing and IMPACTS.md are rebuilt
# from the summaries alone; `python -m analysis results/stress_pn/records` after a run gives the
# full report locally.
STRESS_PN_SUMMARIES := $(RESULTS)/stress_pn/summaries

.PHONY: stress-pn
stress-pn: $(STAMP) ## Stress test with the noise-aware planners (450 trials), summaries, impacts, pairing with results/stress (results/stress_pn/)
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS) --experiment stress_pn
	$(PY) -m pipeline.run -m experiment=stress_pn results_dir=$(RESULTS)/stress_pn hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/stress_pn $(RESULTS)/stress_pn/records --force --margin $(CONTACT_MARGIN)
	$(PY) -m analysis.ablation baseline $(RESULTS)/stress/records $(STRESS_PN_BASELINE) --envs env1,env2,env3,env4,env5
	$(PY) -m analysis.summaries $(RESULTS)/stress_pn/records $(STRESS_PN_SUMMARIES)
	mkdir -p $(RESULTS)/stress_pn/impacts $(RESULTS)/stress_pn/paired
	$(MAKE) --no-print-directory report-stress-pn UPDATE=1

.PHONY: report-stress-pn
report-stress-pn: $(STAMP) ## Check results/stress_pn/impacts and its pairing with results/stress against their rebuild from its summaries (UPDATE=1 replaces them)
	$(CHECK) $(RESULTS)/stress_pn/impacts --writer "analysis.impacts $(STRESS_PN_SUMMARIES)/impacts.csv"
	$(CHECK) $(RESULTS)/stress_pn/paired \
	  --writer "analysis.variants $(STRESS_PN_BASELINE) $(STRESS_PN_SUMMARIES)/trials.csv $(NOISE_AWARE_PAIRS)"

.PHONY: stress-fast
stress-fast: $(STAMP) ## Stress test with a fast robot (control bound 0.35, goal 3.5 m away), planners none/CA/CASI (600 trials), records and report (results/stress_fast/)
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS) --experiment stress_fast
	$(PY) -m pipeline.run -m experiment=stress_fast results_dir=$(RESULTS)/stress_fast hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/stress_fast $(RESULTS)/stress_fast/records --force --margin $(CONTACT_MARGIN)
	mkdir -p $(RESULTS)/stress_fast/report $(RESULTS)/stress_fast/impacts
	$(MAKE) --no-print-directory report-stress-fast UPDATE=1

.PHONY: report-stress-fast
report-stress-fast: $(STAMP) ## Check results/stress_fast/report and impacts against their rebuild (UPDATE=1 replaces them)
	$(CHECK) $(RESULTS)/stress_fast/records $(RESULTS)/stress_fast/report
	$(CHECK) $(RESULTS)/stress_fast/impacts --writer "analysis.impacts $(RESULTS)/stress_fast/records"

# Beyond the paper (docs/extensions.md, S13.5): ISO/TS 15066's baselines SSM and PFL, each trial
# paired with the trials of every reference planner of the same seeds (analysis.baselines: one
# reference may pair with several baselines and the reverse), from a baseline table extracted
# from the committed run as for the variants. At equal safety: CA and SSM (neither admits a
# contact), CASI (0.3) and PFL (both admit impacts up to Omega_max = 0.3).
BASELINES_PAIRS := --pair ca=ssm --pair casi_06=ssm --pair casi_03=ssm \
  --pair ca=pfl --pair casi_06=pfl --pair casi_03=pfl --equal-safety ca=ssm --equal-safety casi_03=pfl
BASELINES_STRESS_PAIRS := --pair none=ssm --pair none=pfl $(BASELINES_PAIRS)
BASELINES_ENVS := env1,env2,env3,env4,env5
# $(call baselines_table,RUN,REFERENCE_RUN): the reference run's per-trial table beside RUN.
baselines_table = $(RESULTS)/$(1)/$(2)_baseline_trials.csv
# $(call baselines_run,RUN,REFERENCE_RUN[,MORE_FOLDERS]): compile, sweep, compact, extract the
# reference, create the report folders, check (UPDATE=1).
define baselines_run
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS) --experiment $(1)
	$(PY) -m pipeline.run -m experiment=$(1) results_dir=$(RESULTS)/$(1) hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.compact $(RESULTS)/$(1) $(RESULTS)/$(1)/records --force --margin $(CONTACT_MARGIN)
	$(PY) -m analysis.ablation baseline $(RESULTS)/$(2)/records $(call baselines_table,$(1),$(2)) --envs $(BASELINES_ENVS)
	mkdir -p $(RESULTS)/$(1)/report $(RESULTS)/$(1)/paired $(3)
	$(MAKE) --no-print-directory report-baselines UPDATE=1
endef
# $(call baselines_check,RUN,REFERENCE_RUN,PAIRS): its report and its pairing, if RUN is present.
define baselines_check
	@if [ -d $(RESULTS)/$(1)/records ]; then \
	  $(CHECK) $(RESULTS)/$(1)/records $(RESULTS)/$(1)/report && \
	  $(CHECK) $(RESULTS)/$(1)/paired \
	    --writer "analysis.baselines $(call baselines_table,$(1),$(2)) $(RESULTS)/$(1)/records $(3)"; \
	else echo "report-baselines: no $(RESULTS)/$(1)/records, skipped"; fi
endef

.PHONY: baselines
baselines: $(STAMP) ## ISO/TS 15066's SSM and PFL on the paper's grid (900 trials), records, report, pairing with CA/CASI of results/paper (results/baselines/)
	$(call baselines_run,baselines,paper)

.PHONY: baselines-stress
baselines-stress: $(STAMP) ## SSM and PFL on the stress grid (300 trials), records, report, impacts, pairing with None/CA/CASI of results/stress (results/baselines_stress/)
	$(call baselines_run,baselines_stress,stress,$(RESULTS)/baselines_stress/impacts)

.PHONY: report-baselines
report-baselines: $(STAMP) ## Check results/baselines{,_stress}/report, their pairings and the stress run's impacts against their rebuild (UPDATE=1 replaces them)
	$(call baselines_check,baselines,paper,$(BASELINES_PAIRS))
	$(call baselines_check,baselines_stress,stress,$(BASELINES_STRESS_PAIRS))
	@if [ -d $(RESULTS)/baselines_stress/records ]; then \
	  $(CHECK) $(RESULTS)/baselines_stress/impacts --writer "analysis.impacts $(RESULTS)/baselines_stress/records"; \
	fi

# Every committed run beyond the paper that is present (`make report` checks the paper's runs).
BEYOND_RUNS := stress noise_aware stress_pn stress_fast

.PHONY: report-beyond
report-beyond: $(STAMP) ## Check every committed run beyond the paper that is present (report-stress, -noise-aware, -stress-pn, -stress-fast, -baselines)
	@for run in $(BEYOND_RUNS); do \
	  if [ -d $(RESULTS)/$$run/records ] || [ -d $(RESULTS)/$$run/summaries ]; then \
	    $(MAKE) --no-print-directory report-$$(echo $$run | tr _ -) || exit 1; \
	  else echo "report-beyond: no $(RESULTS)/$$run/records, skipped"; fi; \
	done
	@$(MAKE) --no-print-directory report-baselines

# Beyond the paper (docs/extensions.md, S13.4): CASI over Omega_max. The sweep runs only the
# points the paper's (or the stress test's) run lacks; the analysis checks that the reused trials
# are the same trials (seeds and configs) and copies their summaries, so the curve's report is a
# function of results/<curve>/summaries alone. Per-trial summaries are committed, not records.
# $(call omega_curve,NAME,BASELINE_RUN,BASELINE_PLANNERS)
define omega_curve
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS) --experiment $(1)
	$(PY) -m pipeline.run -m experiment=$(1) results_dir=$(RESULTS)/$(1)/run hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis.omega_curve summarise $(RESULTS)/$(1)/run $(RESULTS)/$(1)/summaries \
	  --baseline $(RESULTS)/$(2)/records --baseline-planners $(3)
	$(PY) -m analysis.omega_curve report $(RESULTS)/$(1)/summaries --out $(RESULTS)/$(1)/report
endef
OMEGA_CURVE_CHECK = $(CHECK) $(RESULTS)/$(1)/report --writer "analysis.omega_curve report $(RESULTS)/$(1)/summaries"

.PHONY: omega-curve
omega-curve: $(STAMP) ## CASI over Omega_max on the paper's grid (2250 trials; CA, 0.3, 0.6 reused from results/paper), summaries and report (results/omega_curve/)
	$(call omega_curve,omega_curve,paper,ca$(comma)casi_03$(comma)casi_06)

.PHONY: omega-curve-stress
omega-curve-stress: $(STAMP) ## CASI over Omega_max on the stress grid (750 trials; None, CA, 0.3, 0.6 reused from results/stress), summaries and report (results/omega_curve_stress/)
	$(call omega_curve,omega_curve_stress,stress,none$(comma)ca$(comma)casi_03$(comma)casi_06)

.PHONY: report-omega-curve check-omega-curve
report-omega-curve: $(STAMP) ## Check results/omega_curve{,_stress}/report against its rebuild from the committed summaries (UPDATE=1 replaces it)
	@$(MAKE) --no-print-directory check-omega-curve
check-omega-curve:
	@for curve in omega_curve omega_curve_stress; do \
	  if [ -d $(RESULTS)/$$curve/summaries ]; then \
	    $(call OMEGA_CURVE_CHECK,$$curve) || exit 1; \
	  else echo "$(RESULTS)/$$curve/summaries: absent (make $$(echo $$curve | tr _ -) runs it)"; fi; \
	done

.PHONY: smoke
smoke: $(STAMP) ## A small sweep (18 trials) and its analysis (results/smoke/)
	$(PY) -m pipeline.run -m experiment=smoke results_dir=$(RESULTS)/smoke hydra.launcher.n_jobs=$(JOBS)
	$(PY) -m analysis $(RESULTS)/smoke
	$(PY) -m analysis.audit $(RESULTS)/smoke

.PHONY: status
status: $(STAMP) ## Count the records of a sweep against its manifest (EXP=paper), also while it runs
	$(PY) -m pipeline.campaign.status $(RESULTS)/$(or $(EXP),paper)

.PHONY: nlp-cache
nlp-cache: $(STAMP) ## Compile the planners' NLPs into the on-disk cache (once per machine, ~25 s each)
	$(PY) -m pipeline.tools.nlp_cache build --jobs $(JOBS)

.PHONY: bench
bench: $(STAMP) ## Planner and trial benchmark: prints PlanTime, trial wall time, memory
	$(PY) -m pipeline.tools.bench --jobs $(JOBS)

.PHONY: bench-startup
bench-startup: $(STAMP) ## A single trial's start-up (spawn to trial start) and trial time, median of 5 runs
	$(PY) -m pipeline.tools.bench_startup

.PHONY: bench-fresh
bench-fresh: $(STAMP) ## make reproduce on a fresh clone with an empty NLP cache, timed in its parts (venv, compile, sweep, compaction, reports; 12 min on 2 cores)
	$(PY) -m pipeline.tools.bench_fresh --jobs $(JOBS)

.PHONY: bench-solver
BACKEND ?= sqp_qpoases
bench-solver: $(STAMP) ## An experiment: IPOPT against sqpmethod/qpOASES (BACKEND=fatrop: FATROP) on the 90 bench trials (shadow solves and closed loop; ~3 min)
	$(PY) -m pipeline.tools.bench_solver --backend $(BACKEND)

.PHONY: bench-sweep
bench-sweep: nlp-cache ## A fixed 90-trial sweep on 1 and 2 workers: trials/s, speed-up, overhead share
	$(PY) -m pipeline.tools.bench_sweep

.PHONY: render
render: $(STAMP) ## Draw every environment with its MDP policy and human rollouts (results/figures/)
	$(PY) -m envs2d.render --all --out $(RESULTS)/figures

.PHONY: lock
lock: $(STAMP) ## Rewrite requirements.lock from the current .venv
	{ echo "# Exact versions installed by 'make' into .venv (Python 3.11). Regenerate with 'make lock'."; \
	  $(PY) -m pip freeze --exclude-editable; } > requirements.lock

.PHONY: clean
clean: ## Remove caches (keeps .venv and results)
	rm -rf .pytest_cache .mypy_cache .ruff_cache .hypothesis
