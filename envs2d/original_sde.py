"""The original implementation's integration of the human's 1-s step (ORIGINAL 2.4).

The original integrates the human's double integrator with additive position noise,
``dp = v dt + sigma dW``, ``dv = u(t) / mH dt``, with ``sdeint.itoint`` (Rossler's SRI2 scheme)
over a grid of ``ceil(step_time / dt_env) + 1 = 51`` points, and keeps the last grid point. With
a constant noise matrix SRI2's stochastic correction terms cancel, and one grid step of length
``h`` is Heun's method for the drift plus the Wiener increment::

    p_{n+1} = p_n + h v_n + (h^2 / 2) a(t_n) + sigma dW_n
    v_{n+1} = v_n + (h / 2) (a(t_n) + a(t_{n+1}))

``a(t) = u(t) / mH`` with ``u(t)`` the plan's controls held piecewise constant through scipy's
``interp1d(kind="zero")`` on the knots ``0, D, ..., (N - 1) D`` (zero after ``(N - 1) D``), as the
original builds it: which control a grid point on a knot gets depends on the knots' rounding, and
this reproduces it. So the end velocity is not the exact ``v_0 + D sum(u_1..u_10) / mH``: it lags
by ``(h / 2) (u_1 - u_11) / mH`` plus the knots the rounding shifts (0.008 m/s in the first step
of a trial, measured against the original's traces in ``tests/fidelity``), and the end velocity
enters the next step's human plan and the original's Hermite collision judging (ORIGINAL 8.1).
"""

from __future__ import annotations

import numpy as np

from envs2d.grid import FloatArray


def original_human_path(
    position: FloatArray,
    velocity: FloatArray,
    controls: FloatArray,
    control_step: float,
    mass: float,
    duration: float,
    increments: FloatArray,
    substeps_per_interval: int,
) -> tuple[FloatArray, FloatArray]:
    """The human's states over one step, integrated as the original does (module notes).

    Parameters
    ----------
    position, velocity : ndarray, shape (2,)
        The human's state at the start of the step.
    controls : ndarray, shape (N, 2)
        The plan's forces ``u_1..u_N`` (S2.3), each held for ``control_step`` s.
    control_step : float
        ``D``, the plan's time step in s.
    mass : float
        ``mH`` in kg.
    duration : float
        The step's duration in s.
    increments : ndarray, shape (S, 2)
        The Brownian position increments of the ``S`` recorded sub-steps, each
        ``N(0, sigma^2 duration / S)`` per axis; one grid step's ``sigma dW`` is the sum of its
        ``substeps_per_interval`` consecutive increments.
    substeps_per_interval : int
        Recorded sub-steps per grid step (2: the original's 0.02-s grid, 0.01-s sub-steps).

    Returns
    -------
    positions, velocities : ndarray, shape (S + 1, 2)
        The states at the ``S + 1`` sub-step instants. Every ``substeps_per_interval``-th one is a
        grid point of the original's integration; in between, for the record only (the original
        keeps no such state), the drift part of the grid step is interpolated linearly and the
        sub-steps' own increments are added, so the recorded noise path is the drawn one.
    """
    n_sub = increments.shape[0]
    if n_sub % substeps_per_interval != 0:
        raise ValueError(
            f"{n_sub} sub-steps are not a multiple of {substeps_per_interval} per grid step"
        )
    n_grid = n_sub // substeps_per_interval
    times, accelerations = _held_accelerations(controls, control_step, mass, duration, n_grid)
    return _heun_path(position, velocity, times, accelerations, increments, substeps_per_interval)


def _held_accelerations(
    controls: FloatArray, control_step: float, mass: float, duration: float, n_grid: int
) -> tuple[FloatArray, FloatArray]:
    """The original's grid times, shape ``(n_grid + 1,)``, and the accelerations on them,
    ``(n_grid + 1, 2)``: the controls held by ``interp1d(kind="zero")`` on the knots ``0, D,
    ..., (N - 1) D`` and zero after the last knot, divided by the mass (module notes)."""
    from scipy.interpolate import interp1d  # here, not at start-up (docs/performance.md)

    horizon = controls.shape[0]
    end_time = (horizon - 1) * control_step
    hold = interp1d(
        np.linspace(0.0, end_time, horizon), controls, kind="zero", axis=0, assume_sorted=True
    )
    times = np.linspace(0.0, duration, n_grid + 1)
    # The original's dynamics return zero control after the plan's last knot (ORIGINAL 2.4).
    accelerations = np.array([hold(t) if t <= end_time else np.zeros(2) for t in times]) / mass
    return times, accelerations


def _heun_path(
    position: FloatArray,
    velocity: FloatArray,
    times: FloatArray,
    accelerations: FloatArray,
    increments: FloatArray,
    substeps_per_interval: int,
) -> tuple[FloatArray, FloatArray]:
    """SRI2 with a constant noise matrix on the grid ``times``: Heun's method for the drift
    plus each grid step's Wiener increment (module notes), with the recorded sub-steps in
    between (:func:`original_human_path`'s Returns)."""
    n_sub = increments.shape[0]
    positions = np.empty((n_sub + 1, 2))
    velocities = np.empty((n_sub + 1, 2))
    p = np.asarray(position, dtype=float).copy()
    v = np.asarray(velocity, dtype=float).copy()
    positions[0], velocities[0] = p, v
    for n in range(times.shape[0] - 1):
        h = times[n + 1] - times[n]
        drift_p = 0.5 * (v + (v + accelerations[n] * h)) * h  # sdeint's 0.5 (f(Y_n) + f(H_2)) h
        drift_v = 0.5 * (accelerations[n] + accelerations[n + 1]) * h
        noise = increments[n * substeps_per_interval : (n + 1) * substeps_per_interval]
        walked = np.cumsum(noise, axis=0)
        for j in range(1, substeps_per_interval):
            fraction = j / substeps_per_interval
            positions[n * substeps_per_interval + j] = p + fraction * drift_p + walked[j - 1]
            velocities[n * substeps_per_interval + j] = v + fraction * drift_v
        p = p + drift_p + walked[-1]
        v = v + drift_v
        positions[(n + 1) * substeps_per_interval] = p
        velocities[(n + 1) * substeps_per_interval] = v
    return positions, velocities
