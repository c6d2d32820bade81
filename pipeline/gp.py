"""Exact Gaussian-process model of the human's one-step displacement (S3), numpy/scipy only.

Two independent exact GPs, one per output axis, over the 4-D input ``z = [pH, pR]``: zero prior
mean, ARD squared-exponential kernel

    k_j(z, z') = s_j^2 exp(-0.5 sum_d (z_d - z'_d)^2 / l_{j,d}^2),

Gaussian observation noise of variance ``sn_j^2``. Hyper-parameters are fitted once per trial by
maximising the log marginal likelihood (L-BFGS-B over log-parameters, analytic gradients); after
that only the posterior is updated as data arrive (S3, S7 e).

The CasADi twin of the posterior is :mod:`pipeline.gp_casadi`; both use :data:`VARIANCE_FLOOR`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "INITIAL_LENGTHSCALE",
    "INITIAL_NOISE_VARIANCE",
    "INITIAL_SIGNAL_VARIANCE",
    "NOISE_JITTER",
    "VARIANCE_FLOOR",
    "GPHyperparameters",
    "GPPosterior",
    "fit_hyperparameters",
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
# by round-off; it is clamped to this floor before the square root, here and in pipeline.gp_casadi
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
    n_out = y.shape[1]
    squared_differences = _squared_differences(z)
    start = np.log(
        np.concatenate(
            (
                [initial_signal_variance],
                np.full(n_in, initial_lengthscale),
                [initial_noise_variance],
            )
        )
    )
    bounds = None if log_parameter_bounds is None else [log_parameter_bounds] * (n_in + 2)
    optimum = np.empty((n_out, n_in + 2))

    def objective(log_parameters: FloatArray, target: FloatArray) -> tuple[float, FloatArray]:
        # A trial point so far out that exp() overflows, or where K + sn^2 I cannot be
        # factorised, is treated like a failed factorisation: large value, zero gradient.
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

    for j in range(n_out):
        result = scipy.optimize.minimize(
            objective,
            start,
            args=(y[:, j],),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={
                "maxiter": max_iterations,
                "gtol": gradient_tolerance,
                "ftol": function_tolerance,
            },
        )
        if not result.success:
            warnings.warn(
                f"GP hyper-parameter fit of output {j} did not converge: {result.message}",
                RuntimeWarning,
                stacklevel=2,
            )
        optimum[j] = result.x
    parameters = np.exp(optimum)
    return GPHyperparameters(
        signal_variance=parameters[:, 0],
        lengthscales=parameters[:, 1 : 1 + n_in],
        noise_variance=parameters[:, 1 + n_in] + noise_jitter,
    )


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

    Attributes
    ----------
    cholesky : ndarray, shape (n_out, n, n)
        Lower Cholesky factor ``L_j`` of ``K_j + sn_j^2 I``.
    alpha : ndarray, shape (n_out, n)
        ``(K_j + sn_j^2 I)^-1 y_j``.
    """

    inputs: FloatArray
    targets: FloatArray
    hyperparameters: GPHyperparameters
    variance_floor: float = VARIANCE_FLOOR
    cholesky: FloatArray = field(init=False, repr=False)
    alpha: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        z, y = _check_data(self.inputs, self.targets)
        hp = self.hyperparameters
        if z.shape[1] != hp.n_in or y.shape[1] != hp.n_out:
            raise ValueError(
                f"data shapes {z.shape}, {y.shape} do not match hyper-parameters "
                f"(n_in={hp.n_in}, n_out={hp.n_out})"
            )
        n = z.shape[0]
        cholesky = np.empty((hp.n_out, n, n))
        alpha = np.empty((hp.n_out, n))
        for j in range(hp.n_out):
            covariance = squared_exponential(
                z, z, hp.signal_variance[j], hp.lengthscales[j]
            ) + hp.noise_variance[j] * np.eye(n)
            cholesky[j] = np.linalg.cholesky(covariance)
            alpha[j] = scipy.linalg.cho_solve((cholesky[j], True), y[:, j], check_finite=False)
        for name, value in (
            ("inputs", z),
            ("targets", y),
            ("cholesky", cholesky),
            ("alpha", alpha),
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
        """Inverse Cholesky factors ``L_j^-1`` (lower triangular), shape (n_out, n, n)."""
        identity = np.eye(self.n_points)
        out = np.stack(
            [
                scipy.linalg.solve_triangular(factor, identity, lower=True, check_finite=False)
                for factor in self.cholesky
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
        hp = self.hyperparameters
        mean = np.empty((query.shape[0], hp.n_out))
        variance = np.empty((query.shape[0], hp.n_out))
        for j in range(hp.n_out):
            cross = self._cross_kernel(query, j)
            mean[:, j] = cross @ self.alpha[j]
            v = scipy.linalg.solve_triangular(
                self.cholesky[j], cross.T, lower=True, check_finite=False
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
        )
