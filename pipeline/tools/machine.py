"""What every benchmark prints about the machine it measured on: its load average, its CPU,
its platform."""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from pathlib import Path

from pipeline.campaign.provenance import environment_info


def load_average(values: Sequence[float] | None = None, separator: str = " ") -> str:
    """The 1-, 5- and 15-minute load averages at two decimals (``values``: ones taken earlier,
    else now); ``unknown`` where the system has none."""
    if values is None:
        try:
            values = os.getloadavg()
        except OSError:
            return "unknown"
    return separator.join(f"{v:.2f}" for v in values)


def cpu_description() -> str:
    """``<CPU model>, <n> cores, Python <version>`` (the model from ``/proc/cpuinfo`` on Linux)."""
    model = platform.processor() or platform.machine()
    try:
        for text in Path("/proc/cpuinfo").read_text().splitlines():
            if text.startswith("model name"):
                model = text.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def platform_description() -> str:
    """``<platform>, <n> cores, Python <version>``, the platform and Python as a record's
    provenance names them (:func:`pipeline.campaign.provenance.environment_info`)."""
    info = environment_info()
    return f"{info['platform']}, {os.cpu_count()} cores, Python {info['python']}"
