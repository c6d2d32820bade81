"""Progress of long work (sweeps, benchmarks): done / total, elapsed time and ETA, in one line."""

from __future__ import annotations


def progress_text(done: int, total: int, elapsed: float) -> str:
    """``12/90 (13%) in 41 s, ETA 4 min 27 s``: the share done and a linear estimate of the rest.

    Parameters
    ----------
    done
        Units finished so far (trials, jobs).
    total
        Units in all.
    elapsed
        Seconds since the work started.

    Returns
    -------
    str
        The progress text; the ETA assumes the remaining units take as long as the finished ones
        on average, and is left out before the first one finishes.
    """
    share = f" ({100 * done / total:.0f}%)" if total else ""
    text = f"{done}/{total}{share} in {duration_text(elapsed)}"
    if 0 < done < total:
        text += f", ETA {duration_text(elapsed / done * (total - done))}"
    return text


def duration_text(seconds: float) -> str:
    """``41 s``, ``4 min 27 s``, ``1 h 05 min``."""
    s = max(round(seconds), 0)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"
