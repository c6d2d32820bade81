"""Exact Gaussian-process model of the human's one-step displacement (S3), numpy/scipy only.

Two independent exact GPs, one per output axis, over the 4-D input ``z = [pH, pR]``: zero prior
mean, ARD squared-exponential kernel

    k_j(z, z') = s_j^2 exp(-0.5 sum_d (z_d - z'_d)^2 / l_{j,d}^2),

Gaussian observation noise of variance ``sn_j^2``. Hyper-parameters are fitted once per trial by
maximising the log marginal likelihood (L-BFGS-B over log-parameters, analytic gradients); after
that only the posterior is updated as data arrive (S3, S7 e).

The CasADi twin of the posterior is :mod:`pipeline.method.gp_casadi`; both use
:data:`VARIANCE_FLOOR`.
"""

from __future__ import annotations

# scipy.linalg and scipy.optimize are imported in the functions that use them, not here: they
# take a third of a trial's start-up to import, and a sweep's main process never fits a GP
# (docs/performance.md).
import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "INITIAL_LENGTHSCALE",
    "INITIAL_NOISE_VARIANCE",
    "INITIAL_SIGNAL_VARIANCE",
    "NOISE_JITTER",
    "VARIANCE_FLOOR",
    "GPHyperparameters",
    "GPPosterior",
    "PosteriorJitter",
    "fit_hyperparameters",
    "fit_hyperparameters_gpy",
    "gpy_negative_log_likelihood",
    "log_marginal_likelihood",
    "negative_log_marginal_likelihood",
    "squared_exponential",
]

FloatArray = NDArray[np.float64]

# S3: starting values of the marginal-likelihood maximisation and the noise jitter added after it.
INITIAL_SIGNAL_VARIANCE = 1.0
INITIAL_LENGTHSCALE = 1.0
INITIAL_NOISE_VARIANCE = 1.0
NOISE_JITTER = 1e-5

# Not in S3: the latent variance k(z,z) - k^T (K + sI)^-1 k can come out slightly negative
# by round-off; it is clamped to this floor before the square root, here and in
# pipeline.method.gp_casadi
# (same constant), so sigma is finite and has a finite derivative everywhere. It is far below any
# variance that occurs in practice (the latent variance at a training point is of the order of
# the noise variance, >= NOISE_JITTER), so it never binds except against round-off.
VARIANCE_FLOOR = 1e-12

# scipy's own L-BFGS-B defaults, written out (S3 does not fix them).
LBFGSB_MAX_ITERATIONS = 15000
LBFGSB_GRADIENT_TOLERANCE = 1e-5
LBFGSB_FUNCTION_TOLERANCE = 2.220446049250313e-09

# A line-search trial point of L-BFGS-B can land where K + sn^2 I is numerically singular (the
# unbounded log-parameters are pushed far, e.g. the noise variance to exp(-50)), or so far out
# that exp() overflows (seen on env1/indep with the dataset of default_rng(0)). There the fit's
# objective returns this large finite value with a zero gradient, so the Moré-Thuente line search
# backs off; an infinite value would make L-BFGS-B stop and report (false) convergence instead.
FAILED_FACTORISATION_PENALTY = 1e10

_LOG_2PI = math.log(2.0 * math.pi)


def _as_readonly(array: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    out = np.array(array, dtype=np.float64, copy=True)
    if out.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {out}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class GPHyperparameters:
    """Hyper-parameters of the two independent GPs (S3).

    Attributes
    ----------
    signal_variance : ndarray, shape (n_out,)
        Kernel amplitude ``s_j^2`` per output.
    lengthscales : ndarray, shape (n_out, n_in)
        ARD lengthscales ``l_{j,d}`` per output and input dimension.
    noise_variance : ndarray, shape (n_out,)
        Observation-noise variance per output, as used by the posterior (i.e. after the S3 jitter).
    """

    signal_variance: FloatArray
    lengthscales: FloatArray
    noise_variance: FloatArray

    def __post_init__(self) -> None:
        lengthscales = np.asarray(self.lengthscales, dtype=np.float64)
        if lengthscales.ndim != 2:
            raise ValueError(f"lengthscales must be 2-D (n_out, n_in), got {lengthscales.shape}")
        n_out = lengthscales.shape[0]
        values = {
            "signal_variance": _as_readonly(self.signal_variance, (n_out,), "signal_variance"),
            "lengthscales": _as_readonly(lengthscales, lengthscales.shape, "lengthscales"),
            "noise_variance": _as_readonly(self.noise_variance, (n_out,), "noise_variance"),
        }
        for name, value in values.items():
            if np.any(value <= 0.0):
                raise ValueError(f"{name} must be positive, got {value}")
            object.__setattr__(self, name, value)

    @property
    def n_out(self) -> int:
        """Number of outputs (independent GPs)."""
        return int(self.lengthscales.shape[0])

    @property
    def n_in(self) -> int:
        """Input dimension."""
        return int(self.lengthscales.shape[1])

    def to_dict(self) -> dict[str, list[Any]]:
        """Plain JSON-ready dictionary (the ``gp.hyperparameters`` of the trial record).

        Returns
        -------
        dict
            ``{"signal_variance": [n_out], "lengthscales": [n_out][n_in],
            "noise_variance": [n_out]}`` as Python floats (exact JSON round trip).
        """
        return {
            "signal_variance": self.signal_variance.tolist(),
            "lengthscales": self.lengthscales.tolist(),
            "noise_variance": self.noise_variance.tolist(),
        }

    @classmethod
    def from_dict(cls, mapping: dict[str, Any]) -> GPHyperparameters:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        mapping : dict
            With keys ``signal_variance``, ``lengthscales``, ``noise_variance``.

        Returns
        -------
        GPHyperparameters
        """
        expected = {"signal_variance", "lengthscales", "noise_variance"}
        if set(mapping) != expected:
            raise ValueError(f"expected keys {sorted(expected)}, got {sorted(mapping)}")
        return cls(
            signal_variance=np.asarray(mapping["signal_variance"], dtype=np.float64),
            lengthscales=np.asarray(mapping["lengthscales"], dtype=np.float64),
            noise_variance=np.asarray(mapping["noise_variance"], dtype=np.float64),
        )


def squared_exponential(
    a: FloatArray, b: FloatArray, signal_variance: float, lengthscales: FloatArray
) -> FloatArray:
    """ARD squared-exponential kernel matrix (S3), noise-free.

    Parameters
    ----------
    a : ndarray, shape (m, n_in)
    b : ndarray, shape (n, n_in)
    signal_variance : float
        ``s^2``.
    lengthscales : ndarray, shape (n_in,)

    Returns
    -------
    ndarray, shape (m, n)
        ``s^2 exp(-0.5 sum_d (a_d - b_d)^2 / l_d^2)``.
    """
    scaled_a = a / lengthscales
    scaled_b = b / lengthscales
    sq = np.sum((scaled_a[:, None, :] - scaled_b[None, :, :]) ** 2, axis=-1)
    return signal_variance * np.exp(-0.5 * sq)


def _check_data(inputs: ArrayLike, targets: ArrayLike) -> tuple[FloatArray, FloatArray]:
    z = np.asarray(inputs, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    if z.ndim != 2 or y.ndim != 2 or z.shape[0] != y.shape[0] or z.shape[0] == 0:
        raise ValueError(
            f"inputs must be (n, n_in) and targets (n, n_out) with n >= 1, got {z.shape}, {y.shape}"
        )
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(y))):
        raise ValueError("inputs and targets must be finite")
    return z, y


def negative_log_marginal_likelihood(
    log_parameters: FloatArray, squared_differences: FloatArray, target: FloatArray
) -> tuple[float, FloatArray]:
    """Negative log marginal likelihood of one output's GP and its analytic gradient (S3).

    Parameters
    ----------
    log_parameters : ndarray, shape (n_in + 2,)
        ``[log s^2, log l_1, ..., log l_{n_in}, log sn^2]``.
    squared_differences : ndarray, shape (n_in, n, n)
        ``(z_{i,d} - z_{k,d})^2`` of the training inputs, per dimension ``d``.
    target : ndarray, shape (n,)
        Training outputs of this GP.

    Returns
    -------
    value : float
        ``0.5 y^T K^-1 y + 0.5 log|K| + 0.5 n log(2 pi)`` with ``K = K_f + sn^2 I``.
    gradient : ndarray, shape (n_in + 2,)
        Its gradient with respect to ``log_parameters``. A dimension along which the inputs never
        vary has ``squared_differences[d] == 0`` and thus an exactly zero gradient (S3).
    """
    import scipy.linalg

    n_in = squared_differences.shape[0]
    n = target.shape[0]
    signal_variance = math.exp(log_parameters[0])
    inverse_squared_lengthscales = np.exp(-2.0 * log_parameters[1 : 1 + n_in])
    noise_variance = math.exp(log_parameters[1 + n_in])

    scaled = np.tensordot(inverse_squared_lengthscales, squared_differences, axes=1)
    kernel = signal_variance * np.exp(-0.5 * scaled)
    covariance = kernel + noise_variance * np.eye(n)
    try:
        factor = scipy.linalg.cho_factor(covariance, lower=True, check_finite=False)
    except np.linalg.LinAlgError as error:
        raise np.linalg.LinAlgError(
            f"K + sn^2 I is not positive definite at log-parameters {log_parameters.tolist()}"
        ) from error
    alpha = scipy.linalg.cho_solve(factor, target, check_finite=False)
    half_log_det = float(np.sum(np.log(np.diag(factor[0]))))
    value = 0.5 * float(target @ alpha) + half_log_det + 0.5 * n * _LOG_2PI

    # d(-LML)/d theta = -0.5 tr((alpha alpha^T - K^-1) dK/d theta)   (Rasmussen & Williams, 5.9)
    inverse = scipy.linalg.cho_solve(factor, np.eye(n), check_finite=False)
    weight = np.outer(alpha, alpha) - inverse
    weighted_kernel = weight * kernel
    gradient = np.empty(n_in + 2)
    gradient[0] = -0.5 * float(np.sum(weighted_kernel))  # dK/dlog s^2 = K_f
    # dK/dlog l_d = K_f * (z_d - z'_d)^2 / l_d^2
    gradient[1 : 1 + n_in] = (
        -0.5
        * np.tensordot(squared_differences, weighted_kernel, axes=([1, 2], [0, 1]))
        * inverse_squared_lengthscales
    )
    gradient[1 + n_in] = -0.5 * noise_variance * float(np.trace(weight))  # dK/dlog sn^2 = sn^2 I
    return value, gradient


def _squared_differences(inputs: FloatArray) -> FloatArray:
    differences = inputs[:, None, :] - inputs[None, :, :]
    return np.ascontiguousarray(np.moveaxis(differences**2, -1, 0))


def log_marginal_likelihood(
    inputs: ArrayLike, targets: ArrayLike, hyperparameters: GPHyperparameters
) -> FloatArray:
    """Log marginal likelihood of each output's GP at given hyper-parameters (S3).

    Parameters
    ----------
    inputs : array_like, shape (n, n_in)
    targets : array_like, shape (n, n_out)
    hyperparameters : GPHyperparameters

    Returns
    -------
    ndarray, shape (n_out,)
    """
    z, y = _check_data(inputs, targets)
    squared_differences = _squared_differences(z)
    values = np.empty(hyperparameters.n_out)
    for j in range(hyperparameters.n_out):
        log_parameters = np.log(
            np.concatenate(
                (
                    [hyperparameters.signal_variance[j]],
                    hyperparameters.lengthscales[j],
                    [hyperparameters.noise_variance[j]],
                )
            )
        )
        values[j] = -negative_log_marginal_likelihood(log_parameters, squared_differences, y[:, j])[
            0
        ]
    return values


def _parameter_vector(
    signal_variance: float, lengthscale: float, noise_variance: float, n_in: int
) -> FloatArray:
    """One output's parameters in the fit's layout ``[s^2, l_1..l_n_in, sn^2]``."""
    return np.concatenate(([signal_variance], np.full(n_in, lengthscale), [noise_variance]))


def _hyperparameters(parameters: FloatArray, noise_jitter: float) -> GPHyperparameters:
    """Fitted ``[s^2, l_1..l_n_in, sn^2]`` per output (rows) -> hyper-parameters, the noise
    variance fixed at its optimum + ``noise_jitter`` (S3)."""
    n_in = parameters.shape[1] - 2
    return GPHyperparameters(
        signal_variance=parameters[:, 0],
        lengthscales=parameters[:, 1 : 1 + n_in],
        noise_variance=parameters[:, 1 + n_in] + noise_jitter,
    )


def fit_hyperparameters(
    inputs: ArrayLike,
    targets: ArrayLike,
    *,
    initial_signal_variance: float = INITIAL_SIGNAL_VARIANCE,
    initial_lengthscale: float = INITIAL_LENGTHSCALE,
    initial_noise_variance: float = INITIAL_NOISE_VARIANCE,
    noise_jitter: float = NOISE_JITTER,
    log_parameter_bounds: tuple[float, float] | None = None,
    max_iterations: int = LBFGSB_MAX_ITERATIONS,
    gradient_tolerance: float = LBFGSB_GRADIENT_TOLERANCE,
    function_tolerance: float = LBFGSB_FUNCTION_TOLERANCE,
) -> GPHyperparameters:
    """Fit the hyper-parameters of the two independent GPs by maximum marginal likelihood (S3).

    Each output's GP is fitted on its own: L-BFGS-B over ``[log s^2, log l_1..l_n_in, log sn^2]``
    with analytic gradients, one start at the S3 values (a line-search trial point where
    ``K + sn^2 I`` is numerically singular gets :data:`FAILED_FACTORISATION_PENALTY`). The
    returned noise variance is the optimum plus ``noise_jitter`` (S3). Input dimensions that
    never vary in the data (``pR`` in the initial dataset) receive an exactly zero gradient, so
    their lengthscales stay exactly at ``initial_lengthscale`` (S3, intended).

    Parameters
    ----------
    inputs : array_like, shape (n, n_in)
        Training inputs ``[pH, pR]`` (S2.5).
    targets : array_like, shape (n, n_out)
        Training outputs, the 1-s displacements of the human (S2.5).
    initial_signal_variance, initial_lengthscale, initial_noise_variance : float
        Starting values (S3: all 1).
    noise_jitter : float
        Added to the optimal noise variance (S3: 1e-5).
    log_parameter_bounds : (float, float) or None
        Optional common box on every log-parameter; None (default) = unbounded, as S3 states.
    max_iterations, gradient_tolerance, function_tolerance
        L-BFGS-B options ``maxiter``, ``gtol``, ``ftol`` (defaults: scipy's own).

    Returns
    -------
    GPHyperparameters

    Warns
    -----
    RuntimeWarning
        If L-BFGS-B reports that it did not converge for an output.
    """
    z, y = _check_data(inputs, targets)
    n_in = z.shape[1]
    squared_differences = _squared_differences(z)
    initial = (initial_signal_variance, initial_lengthscale, initial_noise_variance)
    start = np.log(_parameter_vector(*initial, n_in))
    bounds = None if log_parameter_bounds is None else [log_parameter_bounds] * (n_in + 2)
    options = {"maxiter": max_iterations, "gtol": gradient_tolerance, "ftol": function_tolerance}
    optimum = np.empty((y.shape[1], n_in + 2))
    for j in range(y.shape[1]):
        optimum[j] = _fit_output(j, start, squared_differences, y[:, j], bounds, options)
    parameters = np.exp(optimum)
    return _hyperparameters(parameters, noise_jitter)


def _guarded_objective(
    log_parameters: FloatArray, squared_differences: FloatArray, target: FloatArray
) -> tuple[float, FloatArray]:
    """:func:`negative_log_marginal_likelihood` for L-BFGS-B, a failure as a large value.

    A trial point so far out that ``exp()`` overflows, or where ``K + sn^2 I`` cannot be
    factorised, is treated like a failed factorisation: :data:`FAILED_FACTORISATION_PENALTY`
    and a zero gradient.
    """
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            value, gradient = negative_log_marginal_likelihood(
                log_parameters, squared_differences, target
            )
    except (np.linalg.LinAlgError, OverflowError):
        return FAILED_FACTORISATION_PENALTY, np.zeros_like(log_parameters)
    if not (math.isfinite(value) and np.all(np.isfinite(gradient))):
        return FAILED_FACTORISATION_PENALTY, np.zeros_like(log_parameters)
    return value, gradient


def _fit_output(
    j: int,
    start: FloatArray,
    squared_differences: FloatArray,
    target: FloatArray,
    bounds: list[tuple[float, float]] | None,
    options: dict[str, float],
) -> FloatArray:
    """L-BFGS-B over output ``j``'s log-parameters from ``start`` (S3); warns if it did not
    converge (on behalf of :func:`fit_hyperparameters`'s caller)."""
    import scipy.optimize

    result = scipy.optimize.minimize(
        _guarded_objective,
        start,
        args=(squared_differences, target),
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options=dict(options),
    )
    if not result.success:
        warnings.warn(
            f"GP hyper-parameter fit of output {j} did not converge: {result.message}",
            RuntimeWarning,
            stacklevel=3,
        )
    return np.asarray(result.x, dtype=np.float64)


# ------------------------------------------------------------------ the original's GPy fit

#: GPy's positivity transform "Logexp" (paramz): ``theta = log(1 + exp(x))``, linear above 36.
LOGEXP_LINEAR_ABOVE = 36.0
_LOG_FLOAT_MAX = math.log(np.finfo(np.float64).max)
#: GPy's exact inference adds this to the noise variance in every factorisation (ORIGINAL 3).
GPY_INFERENCE_JITTER = 1e-8
#: GPy's ``optimize(max_iters=1000)``: L-BFGS-B ``maxiter`` and ``maxfun`` (ORIGINAL 3).
GPY_MAX_ITERATIONS = 1000
#: GPy's ``jitchol``: on a failed Cholesky, add ``mean(diag) * 1e-6``, times 10 per retry.
GPY_JITCHOL_START = 1e-6
GPY_JITCHOL_TRIES = 5


def _logexp(x: FloatArray) -> FloatArray:
    """GPy's Logexp transform, optimiser space -> positive parameters."""
    clipped = np.clip(x, -_LOG_FLOAT_MAX, LOGEXP_LINEAR_ABOVE)
    return np.asarray(np.where(x > LOGEXP_LINEAR_ABOVE, x, np.log1p(np.exp(clipped))), np.float64)


def _logexp_inverse(theta: FloatArray) -> FloatArray:
    """Inverse of :func:`_logexp`."""
    return np.where(theta > LOGEXP_LINEAR_ABOVE, theta, np.log(np.expm1(theta)))


def _logexp_gradient_factor(theta: FloatArray) -> FloatArray:
    """``d theta / d x`` at ``theta`` (chain rule from parameters to optimiser space)."""
    return np.where(theta > LOGEXP_LINEAR_ABOVE, 1.0, -np.expm1(-theta))


def _gpy_cholesky(matrix: FloatArray) -> FloatArray:
    """GPy's ``jitchol``: LAPACK ``dpotrf``, then growing diagonal jitter on failure."""
    import scipy.linalg

    factor, info = scipy.linalg.lapack.dpotrf(matrix, lower=1)
    if info == 0:
        return np.tril(factor)
    diagonal = np.diag(matrix)
    if np.any(diagonal <= 0.0):
        raise np.linalg.LinAlgError("not positive definite: non-positive diagonal elements")
    jitter = float(diagonal.mean()) * GPY_JITCHOL_START
    for _ in range(GPY_JITCHOL_TRIES):
        try:
            return np.asarray(
                np.linalg.cholesky(matrix + jitter * np.eye(matrix.shape[0])), np.float64
            )
        except np.linalg.LinAlgError:
            jitter *= 10.0
    raise np.linalg.LinAlgError("not positive definite, even with jitter")


def _gpy_scaled_distance(inputs: FloatArray, lengthscales: FloatArray) -> FloatArray:
    """GPy's stationary-kernel distance ``r``: expanded squares, zero diagonal, clipped at 0."""
    import scipy.linalg

    scaled = inputs / lengthscales
    squares = np.sum(np.square(scaled), axis=1)
    gram = scipy.linalg.blas.dsyrk(1.0, scaled)  # upper triangle of X X^T, as GPy's tdot
    gram = np.triu(gram) + np.triu(gram, 1).T
    r2 = -2.0 * gram + (squares[:, None] + squares[None, :])
    np.fill_diagonal(r2, 0.0)
    return np.sqrt(np.clip(r2, 0.0, np.inf))


def gpy_negative_log_likelihood(
    optimizer_array: FloatArray, inputs: FloatArray, target: FloatArray
) -> tuple[float, FloatArray, FloatArray]:
    """GPy's objective of one output's GP and its gradient in optimiser space (ORIGINAL 3).

    The parameters are ``theta = Logexp(x) = [s^2, l_1..l_n_in, sn^2]`` (GPy's order: kernel
    variance, ARD lengthscales, likelihood noise). The covariance is
    ``K + (sn^2 + 1e-8) I`` (GPy's exact inference) and the distance is computed as GPy does.

    Parameters
    ----------
    optimizer_array : ndarray, shape (n_in + 2,)
        ``x``, the Logexp-transformed parameters.
    inputs : ndarray, shape (n, n_in)
    target : ndarray, shape (n,)

    Returns
    -------
    value : float
        ``-log p(y | theta)``.
    gradient : ndarray, shape (n_in + 2,)
        ``d value / d x``.
    parameter_gradient : ndarray, shape (n_in + 2,)
        ``d log p / d theta`` (GPy keeps it to answer a failed next evaluation).

    Raises
    ------
    numpy.linalg.LinAlgError
        If the covariance cannot be factorised even with GPy's jitter.
    """
    import scipy.linalg

    n, n_in = inputs.shape
    theta = _logexp(optimizer_array)
    signal_variance, lengthscales, noise = theta[0], theta[1 : 1 + n_in], theta[1 + n_in]
    distance = _gpy_scaled_distance(inputs, lengthscales)
    kernel = signal_variance * np.exp(-0.5 * distance**2)
    covariance = kernel.copy()
    covariance[np.diag_indices(n)] += noise + GPY_INFERENCE_JITTER
    factor = _gpy_cholesky(covariance)
    inverse, _ = scipy.linalg.lapack.dpotri(factor, lower=1)
    inverse = np.tril(inverse) + np.tril(inverse, -1).T
    alpha, _ = scipy.linalg.lapack.dpotrs(factor, target[:, None], lower=1)
    log_det = 2.0 * float(np.sum(np.log(np.diag(factor))))
    log_likelihood = 0.5 * (-n * _LOG_2PI - log_det - float(np.sum(alpha * target[:, None])))
    gram = scipy.linalg.blas.dsyrk(1.0, alpha)
    d_kernel = 0.5 * ((np.triu(gram) + np.triu(gram, 1).T) - inverse)  # d log p / d K
    parameter_gradient = np.empty(n_in + 2)
    parameter_gradient[0] = float(np.sum(kernel * d_kernel)) / signal_variance
    with np.errstate(divide="ignore"):
        inverse_distance = np.where(distance != 0.0, 1.0 / distance, 0.0)
    weighted = -distance * kernel * d_kernel * inverse_distance  # dL/dr / r
    for q in range(n_in):
        difference = np.square(inputs[:, q : q + 1] - inputs[:, q : q + 1].T)
        parameter_gradient[1 + q] = -float(np.sum(weighted * difference)) / lengthscales[q] ** 3
    parameter_gradient[1 + n_in] = float(np.sum(np.diag(d_kernel)))
    gradient = -parameter_gradient * _logexp_gradient_factor(theta)
    return -log_likelihood, gradient, parameter_gradient


def _fit_output_gpy(
    inputs: FloatArray, target: FloatArray, start: FloatArray, max_iterations: int
) -> FloatArray:
    """One output's GPy fit (:func:`fit_hyperparameters_gpy`); returns ``theta`` at the optimum."""
    import scipy.optimize

    last_parameter_gradient = np.zeros_like(start)

    def objective(x: FloatArray) -> tuple[float, FloatArray]:
        nonlocal last_parameter_gradient
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                value, gradient, parameter_gradient = gpy_negative_log_likelihood(x, inputs, target)
        except np.linalg.LinAlgError:
            # paramz: a failed evaluation is inf with the last gradient, clipped.
            stale = -last_parameter_gradient * _logexp_gradient_factor(_logexp(x))
            return math.inf, np.clip(stale, -1e10, 1e10)
        last_parameter_gradient = parameter_gradient
        return value, gradient

    optimum, _, _ = scipy.optimize.fmin_l_bfgs_b(
        objective, start, maxfun=max_iterations, maxiter=max_iterations
    )
    return np.asarray(_logexp(optimum), dtype=np.float64)


def fit_hyperparameters_gpy(
    inputs: ArrayLike,
    targets: ArrayLike,
    *,
    initial_signal_variance: float = INITIAL_SIGNAL_VARIANCE,
    initial_lengthscale: float = INITIAL_LENGTHSCALE,
    initial_noise_variance: float = INITIAL_NOISE_VARIANCE,
    noise_jitter: float = NOISE_JITTER,
    max_iterations: int = GPY_MAX_ITERATIONS,
) -> GPHyperparameters:
    """The original implementation's hyper-parameter fit: GPy's procedure (ORIGINAL 3).

    Per output, GPy 1.10's ``GPRegression(RBF(ARD)).optimize(max_iters=1000)`` re-implemented:
    L-BFGS-B (``scipy.optimize.fmin_l_bfgs_b`` with ``maxiter = maxfun = 1000`` and scipy's
    defaults ``m = 10``, ``factr = 1e7``, ``pgtol = 1e-5``) over GPy's Logexp-transformed
    parameters, started at the transform of the S3 values, on GPy's objective
    (:func:`gpy_negative_log_likelihood`). An evaluation whose covariance cannot be factorised
    returns ``inf`` and the previous parameter gradient, clipped to ``+-1e10``, as paramz does.
    The noise variance is then fixed at its optimum + ``noise_jitter``.

    The objective equals GPy's own to rounding (tested against GPy's recorded evaluations). The
    optimiser's path is not reproducible bit for bit across numpy/BLAS builds: on a flat
    likelihood ridge L-BFGS-B stops where its relative-reduction test first fires, and that point
    moves with the last bits of the objective (docs/fidelity.md).

    Parameters
    ----------
    inputs : array_like, shape (n, n_in)
    targets : array_like, shape (n, n_out)
    initial_signal_variance, initial_lengthscale, initial_noise_variance : float
        GPy's starting values (all 1, as S3).
    noise_jitter : float
        Added to the optimal noise variance (1e-5).
    max_iterations : int
        GPy's ``max_iters``.

    Returns
    -------
    GPHyperparameters
    """
    z, y = _check_data(inputs, targets)
    n_in, n_out = z.shape[1], y.shape[1]
    start = _logexp_inverse(
        _parameter_vector(
            initial_signal_variance, initial_lengthscale, initial_noise_variance, n_in
        )
    )
    parameters = np.stack(
        [_fit_output_gpy(z, y[:, j], start, max_iterations) for j in range(n_out)]
    )
    return _hyperparameters(parameters, noise_jitter)


@dataclass(frozen=True)
class PosteriorJitter:
    """Extra diagonal terms in the posterior's two factorisations (S3; ORIGINAL 3).

    The corrected profile uses none: mean and variance share ``K + sn^2 I``. The original
    implementation factorised twice, inconsistently: its mean weights ``alpha`` always come from
    GPy's exact inference, which adds ``1e-8`` to the noise; its latent variance uses GPy's
    inverse (the same ``1e-8``) right after the fit, but after every online update its own
    inverse of ``K + (sn^2 + 1e-5) I``, i.e. one more ``1e-5`` (ORIGINAL 3, 11.1 item 5).

    Attributes
    ----------
    mean : float
        Added to the noise variance in ``alpha = (K + (sn^2 + mean) I)^-1 y``.
    variance : float
        Added to the noise variance in the latent variance's factor.
    variance_after_update : float or None
        ``variance`` of the posteriors that :meth:`GPPosterior.with_data` returns (None: the
        same as ``variance``).
    """

    mean: float = 0.0
    variance: float = 0.0
    variance_after_update: float | None = None

    def __post_init__(self) -> None:
        values = (self.mean, self.variance, self.variance_after_update)
        if any(v is not None and not (math.isfinite(v) and v >= 0.0) for v in values):
            raise ValueError(f"jitters must be finite and >= 0, got {values}")

    def after_update(self) -> PosteriorJitter:
        """The jitter of a posterior after an online update (hyper-parameters fixed)."""
        if self.variance_after_update is None:
            return self
        return PosteriorJitter(self.mean, self.variance_after_update, self.variance_after_update)


@dataclass(frozen=True, eq=False)
class GPPosterior:
    """Exact GP posterior for fixed hyper-parameters (S3).

    Parameters
    ----------
    inputs : array_like, shape (n, n_in)
        Training inputs ``Z``.
    targets : array_like, shape (n, n_out)
        Training outputs ``Y``.
    hyperparameters : GPHyperparameters
    variance_floor : float
        Clamp of the latent variance before the square root (see :data:`VARIANCE_FLOOR`).
    jitter : PosteriorJitter
        Extra diagonal terms of the mean's and the variance's factorisation (none by default;
        the ``original`` fidelity profile uses the original's, ORIGINAL 3).

    Attributes
    ----------
    cholesky : ndarray, shape (n_out, n, n)
        Lower Cholesky factor ``L_j`` of ``K_j + (sn_j^2 + jitter.mean) I``.
    alpha : ndarray, shape (n_out, n)
        ``(K_j + (sn_j^2 + jitter.mean) I)^-1 y_j``.
    variance_cholesky : ndarray, shape (n_out, n, n)
        Lower Cholesky factor of ``K_j + (sn_j^2 + jitter.variance) I``, the factor of the
        latent variance (the same array as ``cholesky`` when both jitters are equal).
    """

    inputs: FloatArray
    targets: FloatArray
    hyperparameters: GPHyperparameters
    variance_floor: float = VARIANCE_FLOOR
    jitter: PosteriorJitter = field(default_factory=lambda: PosteriorJitter())
    cholesky: FloatArray = field(init=False, repr=False)
    alpha: FloatArray = field(init=False, repr=False)
    variance_cholesky: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        import scipy.linalg

        z, y = _check_data(self.inputs, self.targets)
        hp = self.hyperparameters
        if z.shape[1] != hp.n_in or y.shape[1] != hp.n_out:
            raise ValueError(
                f"data shapes {z.shape}, {y.shape} do not match hyper-parameters "
                f"(n_in={hp.n_in}, n_out={hp.n_out})"
            )
        n = z.shape[0]
        jitter = self.jitter
        cholesky = np.empty((hp.n_out, n, n))
        variance_cholesky = cholesky
        if jitter.variance != jitter.mean:
            variance_cholesky = np.empty((hp.n_out, n, n))
        alpha = np.empty((hp.n_out, n))
        for j in range(hp.n_out):
            kernel = squared_exponential(z, z, hp.signal_variance[j], hp.lengthscales[j])
            noise = hp.noise_variance[j]
            cholesky[j] = np.linalg.cholesky(kernel + (noise + jitter.mean) * np.eye(n))
            alpha[j] = scipy.linalg.cho_solve((cholesky[j], True), y[:, j], check_finite=False)
            if variance_cholesky is not cholesky:
                variance_cholesky[j] = np.linalg.cholesky(
                    kernel + (noise + jitter.variance) * np.eye(n)
                )
        for name, value in (
            ("inputs", z),
            ("targets", y),
            ("cholesky", cholesky),
            ("alpha", alpha),
            ("variance_cholesky", variance_cholesky),
        ):
            value = np.array(value, copy=True)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n_points(self) -> int:
        """Number of training points."""
        return int(self.inputs.shape[0])

    @cached_property
    def inverse_cholesky(self) -> FloatArray:
        """Inverse of the variance's Cholesky factors (lower triangular), shape (n_out, n, n)."""
        import scipy.linalg

        identity = np.eye(self.n_points)
        out = np.stack(
            [
                scipy.linalg.solve_triangular(factor, identity, lower=True, check_finite=False)
                for factor in self.variance_cholesky
            ]
        )
        out.setflags(write=False)
        return out

    def _cross_kernel(self, query: FloatArray, j: int) -> FloatArray:
        hp = self.hyperparameters
        return squared_exponential(query, self.inputs, hp.signal_variance[j], hp.lengthscales[j])

    def _query(self, query: ArrayLike) -> FloatArray:
        q = np.asarray(query, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self.hyperparameters.n_in:
            raise ValueError(f"query must be (m, {self.hyperparameters.n_in}), got {q.shape}")
        return q

    def _point(self, z: ArrayLike) -> FloatArray:
        point = np.asarray(z, dtype=np.float64)
        if point.shape != (self.hyperparameters.n_in,):
            raise ValueError(f"z must have shape ({self.hyperparameters.n_in},), got {point.shape}")
        return point[None, :]

    def _predict(self, query: FloatArray) -> tuple[FloatArray, FloatArray]:
        import scipy.linalg

        hp = self.hyperparameters
        mean = np.empty((query.shape[0], hp.n_out))
        variance = np.empty((query.shape[0], hp.n_out))
        for j in range(hp.n_out):
            cross = self._cross_kernel(query, j)
            mean[:, j] = cross @ self.alpha[j]
            v = scipy.linalg.solve_triangular(
                self.variance_cholesky[j], cross.T, lower=True, check_finite=False
            )
            variance[:, j] = hp.signal_variance[j] - np.sum(v * v, axis=0)
        return mean, np.maximum(variance, self.variance_floor)

    def mean(self, z: ArrayLike) -> FloatArray:
        """Posterior mean ``mu(z)`` (S3).

        Parameters
        ----------
        z : array_like, shape (n_in,)

        Returns
        -------
        ndarray, shape (n_out,)
        """
        return self._predict(self._point(z))[0][0]

    def variance(self, z: ArrayLike) -> FloatArray:
        """Latent posterior variance ``sigma^2(z)``, clamped below at ``variance_floor`` (S3).

        Parameters
        ----------
        z : array_like, shape (n_in,)

        Returns
        -------
        ndarray, shape (n_out,)
        """
        return self._predict(self._point(z))[1][0]

    def std(self, z: ArrayLike) -> FloatArray:
        """Latent posterior standard deviation ``sigma(z)`` (S3).

        Parameters
        ----------
        z : array_like, shape (n_in,)

        Returns
        -------
        ndarray, shape (n_out,)
        """
        return np.sqrt(self.variance(z))

    def predict(self, query: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and latent standard deviation at many points (S3).

        Parameters
        ----------
        query : array_like, shape (m, n_in)

        Returns
        -------
        mean : ndarray, shape (m, n_out)
        std : ndarray, shape (m, n_out)
        """
        mean, variance = self._predict(self._query(query))
        return mean, np.sqrt(variance)

    def mean_jacobian(self, z: ArrayLike) -> FloatArray:
        """Analytic Jacobian of the posterior mean, ``d mu_j / d z_d`` (S3, S4).

        ``d mu_j/d z_d = -sum_i alpha_{j,i} k_j(z, z_i) (z_d - z_{i,d}) / l_{j,d}^2``. The
        planner's ``A = d mu / d pH`` is the first two columns.

        Parameters
        ----------
        z : array_like, shape (n_in,)

        Returns
        -------
        ndarray, shape (n_out, n_in)
        """
        point = self._point(z)
        hp = self.hyperparameters
        jacobian = np.empty((hp.n_out, hp.n_in))
        differences = point - self.inputs  # (n, n_in)
        for j in range(hp.n_out):
            weights = self._cross_kernel(point, j)[0] * self.alpha[j]
            jacobian[j] = -(weights @ differences) / hp.lengthscales[j] ** 2
        return jacobian

    def with_data(self, new_inputs: ArrayLike, new_targets: ArrayLike) -> GPPosterior:
        """Posterior on the data with new pairs appended, hyper-parameters fixed (S3, S7 e).

        The dataset stays below ~100 points (S3), so the Cholesky factor is simply recomputed.

        Parameters
        ----------
        new_inputs : array_like, shape (n_in,) or (m, n_in)
        new_targets : array_like, shape (n_out,) or (m, n_out)

        Returns
        -------
        GPPosterior
            A new posterior; ``self`` is unchanged.
        """
        z_new = np.atleast_2d(np.asarray(new_inputs, dtype=np.float64))
        y_new = np.atleast_2d(np.asarray(new_targets, dtype=np.float64))
        return GPPosterior(
            np.vstack((self.inputs, z_new)),
            np.vstack((self.targets, y_new)),
            self.hyperparameters,
            variance_floor=self.variance_floor,
            jitter=self.jitter.after_update(),
        )
