"""The names of the files in which a report records its analysis run (written by
:mod:`analysis.report`, never compared by :mod:`analysis.check_report`).

A module of their own, importing nothing, so that ``python -m analysis.check_report --writer``
(which runs its writers in subprocesses) does not load pandas, scipy and matplotlib for them.
"""

RUN_FILE = "analysis_run.json"
"""How the report was built (command, options, records, package versions): not a function of the
records alone, but the same on every rebuild with the same code, so a committed copy stays
clean."""
MACHINE_FILE = "analysis_machine.json"
"""When, where and from which commit the analysis ran: different on every rebuild, so never
committed (``.gitignore``) and never compared (:mod:`analysis.check_report`)."""
