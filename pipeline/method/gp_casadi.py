"""The GP posterior of :mod:`pipeline.method.gp` as CasADi expressions with the data as parameters
(S3).

Everything that changes when a pair is added (training inputs, ``alpha``, the factor of
``K + sI``, the hyper-parameters) lives in one flat parameter vector of fixed length, laid out in
padded buffers of ``max_points`` rows with a 0/1 mask, so an NLP built once is updated by
changing parameter values only (S3, S6.1, S11.8).

The factor is the inverse Cholesky factor ``L_j^-1`` (lower triangular, only its
``M (M + 1) / 2`` lower nonzeros are parameters), so that

    mu_j(z)      = k_j(z)^T alpha_j,
    sigma_j^2(z) = s_j^2 - || L_j^-1 k_j(z) ||^2,

with ``k_j(z)`` the masked cross-kernel vector. The ``||L^-1 k||^2`` form is the numerically
better one (its error grows with cond(L), not cond(K) = cond(L)^2) and it is what the numpy GP
computes too. Padded points contribute exactly zero: their kernel entries are multiplied by the
zero mask, and their ``alpha`` entries and rows/columns of ``L^-1`` are packed as zeros.

Parameter layout (``M = max_points``, column-major blocks, in this order):

============================  ==========================  ====================================
block                         length                      content
============================  ==========================  ====================================
mask                          ``M``                       1 on data rows, 0 on padding
inputs                        ``M * n_in``                ``Z`` padded with zeros, (M, n_in)
alpha (per output j)          ``M``                       ``alpha_j`` padded with zeros
inverse Cholesky (per j)      ``M (M + 1) / 2``           lower nonzeros of padded ``L_j^-1``
signal variance               ``n_out``                   ``s_j^2``
lengthscales                  ``n_out * n_in``            (n_out, n_in) column-major
noise variance                ``n_out``                   ``sn_j^2`` (used only by the
                                                          predictive std, ``predictive=True``)
============================  ==========================  ====================================

SX or MX: :meth:`CasadiGP.predict` accepts either; MX gives the faster IPOPT solve here (see
the class docstring for the measurement).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar, cast

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.method.gp import VARIANCE_FLOOR, GPPosterior

__all__ = ["CasadiGP", "CasadiGPPrediction"]

FloatArray = NDArray[np.float64]
Symbolic = TypeVar("Symbolic", ca.SX, ca.MX)

# Input layout z = [pH (2), pR (2)] (S2.5): the planner's A = d mu / d pH uses the first two.
POSITION_DIMENSIONS = 2


@dataclass(frozen=True)
class CasadiGPPrediction(Generic[Symbolic]):
    """Symbolic GP prediction at one input (S3).

    Attributes
    ----------
    mean : SX or MX, shape (n_out, 1)
        ``mu(z)``.
    std : SX or MX, shape (n_out, 1)
        Latent ``sigma(z) = sqrt(max(sigma^2(z), variance_floor))``; with ``predictive=True``
        (:meth:`CasadiGP.predict`) the predictive ``sqrt(max(sigma^2(z), variance_floor) + n)``,
        ``n`` the fitted noise variance.
    mean_jacobian_position : SX or MX, shape (n_out, 2)
        ``A = d mu / d pH`` (S4), analytic.
    """

    mean: Symbolic
    std: Symbolic
    mean_jacobian_position: Symbolic


@dataclass(frozen=True)
class _Block:
    start: int
    length: int

    @property
    def stop(self) -> int:
        return self.start + self.length


class CasadiGP:
    """CasADi twin of :class:`pipeline.method.gp.GPPosterior` with the data as NLP parameters (S3).

    Parameters
    ----------
    max_points : int
        Size of the padded buffers; the largest dataset it can hold (S3: at most ~95 points).
    n_in, n_out : int
        Input and output dimension (S3: 4 and 2).
    variance_floor : float
        Clamp of the latent variance before the square root; must equal the numpy GP's
        (default :data:`pipeline.method.gp.VARIANCE_FLOOR`).

    Notes
    -----
    SX versus MX: :meth:`predict` builds the same graph from either. For the planner, build the
    NLP in **MX** and call :meth:`predict` with MX arguments (not :attr:`function`). The cost of
    a prediction is dominated by the two ``M x M`` lower-triangular matrix-vector products
    ``L_j^-1 k_j``. In MX each is a single sparse ``mtimes`` node evaluated by a compiled loop,
    while SX unrolls it into ~M^2/2 scalar instructions (plus as many again in every derivative)
    interpreted one by one. Measured on a 4-step ellipsoid-propagation NLP with exact Hessian,
    M = 100, 95 points (IPOPT, 12 iterations, same solution to 1e-17): MX 23 ms per solve and
    0.05 s to build; SX (or MX with ``expand=True``) 37 ms and 1.4 s to build; an MX NLP calling
    the SX :attr:`function` 205 ms (its Hessian goes through generated derivative functions).
    """

    def __init__(
        self,
        max_points: int,
        n_in: int = 4,
        n_out: int = 2,
        *,
        variance_floor: float = VARIANCE_FLOOR,
    ) -> None:
        if max_points < 1:
            raise ValueError(f"max_points must be >= 1, got {max_points}")
        if n_in < POSITION_DIMENSIONS:
            raise ValueError(f"n_in must be >= {POSITION_DIMENSIONS}, got {n_in}")
        self.max_points = int(max_points)
        self.n_in = int(n_in)
        self.n_out = int(n_out)
        self.variance_floor = float(variance_floor)
        m = self.max_points
        n_tri = m * (m + 1) // 2
        lengths = [
            ("mask", m),
            ("inputs", m * n_in),
            *[(f"alpha_{j}", m) for j in range(n_out)],
            *[(f"inverse_cholesky_{j}", n_tri) for j in range(n_out)],
            ("signal_variance", n_out),
            ("lengthscales", n_out * n_in),
            ("noise_variance", n_out),
        ]
        blocks: dict[str, _Block] = {}
        offset = 0
        for name, length in lengths:
            blocks[name] = _Block(offset, length)
            offset += length
        self._blocks = blocks
        self.n_parameters = offset
        self._lower = ca.Sparsity.lower(m)
        self._function: ca.Function | None = None

    # ------------------------------------------------------------------ numeric side

    def pack(self, posterior: GPPosterior) -> FloatArray:
        """Flatten a posterior into the parameter vector (layout in the module docstring).

        Parameters
        ----------
        posterior : GPPosterior

        Returns
        -------
        ndarray, shape (n_parameters,)

        Raises
        ------
        ValueError
            If the posterior holds more than ``max_points`` points or its dimensions differ.
        """
        n = posterior.n_points
        m = self.max_points
        hp = posterior.hyperparameters
        if n > m:
            raise ValueError(
                f"the GP posterior holds {n} points but CasadiGP was built for max_points={m}; "
                "build it with a larger max_points (S3)"
            )
        if (hp.n_in, hp.n_out) != (self.n_in, self.n_out):
            raise ValueError(
                f"posterior has n_in={hp.n_in}, n_out={hp.n_out}; "
                f"CasadiGP expects n_in={self.n_in}, n_out={self.n_out}"
            )
        if posterior.variance_floor != self.variance_floor:
            raise ValueError(
                f"variance floors differ: posterior {posterior.variance_floor}, "
                f"CasadiGP {self.variance_floor}"
            )
        out = np.zeros(self.n_parameters)

        def put(name: str, values: FloatArray) -> None:
            block = self._blocks[name]
            out[block.start : block.stop] = values

        mask = np.zeros(m)
        mask[:n] = 1.0
        put("mask", mask)
        inputs = np.zeros((m, self.n_in))
        inputs[:n] = posterior.inputs
        put("inputs", inputs.ravel(order="F"))
        upper = np.triu_indices(m)
        for j in range(self.n_out):
            alpha = np.zeros(m)
            alpha[:n] = posterior.alpha[j]
            put(f"alpha_{j}", alpha)
            factor = np.zeros((m, m))
            factor[:n, :n] = posterior.inverse_cholesky[j]
            # CasADi's lower-triangular nonzeros are column-major: column c, rows c..m-1,
            # i.e. the row-major upper triangle of the transpose.
            put(f"inverse_cholesky_{j}", factor.T[upper])
        put("signal_variance", hp.signal_variance)
        put("lengthscales", hp.lengthscales.ravel(order="F"))
        put("noise_variance", hp.noise_variance)
        return out

    # ------------------------------------------------------------------ symbolic side

    def _slice(self, parameters: Symbolic, name: str) -> Symbolic:
        block = self._blocks[name]
        return parameters[block.start : block.stop]

    def predict(
        self, parameters: Symbolic, z: Symbolic | ArrayLike, *, predictive: bool = False
    ) -> CasadiGPPrediction[Symbolic]:
        """Symbolic ``mu``, ``sigma`` and ``d mu / d pH`` at the input expression ``z`` (S3, S4).

        Parameters
        ----------
        parameters : SX or MX, shape (n_parameters, 1)
            The GP parameter vector (a symbol or a slice of the NLP's parameter vector), whose
            value is :meth:`pack` of the current posterior.
        z : SX or MX, shape (n_in, 1), or array_like, shape (n_in,)
            Input ``[pH, pR]``; any expression (e.g. of decision variables) of the same type as
            ``parameters``, or numbers.
        predictive : bool
            Return the predictive standard deviation, latent plus the fitted noise variance
            (``reachability.uncertainty: predictive``), instead of the latent one (S3). With a
            zero noise variance both are the same numbers, bit for bit.

        Returns
        -------
        CasadiGPPrediction
        """
        point, matrix_type = self._checked_input(parameters, z)
        m = self.max_points
        mask = self._slice(parameters, "mask")
        inputs = ca.reshape(self._slice(parameters, "inputs"), m, self.n_in)
        signal_variance = self._slice(parameters, "signal_variance")
        lengthscales = ca.reshape(self._slice(parameters, "lengthscales"), self.n_out, self.n_in)

        # (z - z_i) for every buffer row, shared by both outputs: (M, n_in).
        differences = ca.repmat(point.T, m, 1) - inputs
        squared = differences**2
        means, stds, jacobian_rows = [], [], []
        for j in range(self.n_out):
            inverse_squared = (1.0 / lengthscales[j, :] ** 2).T  # (n_in, 1)
            # Masked cross-kernel k_j(z, Z): (M, 1); padded rows are exactly zero.
            kernel = mask * signal_variance[j] * ca.exp(-0.5 * ca.mtimes(squared, inverse_squared))
            alpha = self._slice(parameters, f"alpha_{j}")
            means.append(ca.dot(kernel, alpha))
            stds.append(self._std(j, parameters, kernel, signal_variance, matrix_type, predictive))
            # d mu_j / d z_d = -sum_i alpha_i k_i (z_d - z_{i,d}) / l_d^2
            weighted = kernel * alpha  # (M, 1)
            gradient = -ca.mtimes(differences.T, weighted) * inverse_squared  # (n_in, 1)
            jacobian_rows.append(gradient[:POSITION_DIMENSIONS].T)
        return CasadiGPPrediction(
            mean=ca.vertcat(*means),
            std=ca.vertcat(*stds),
            mean_jacobian_position=ca.vertcat(*jacobian_rows),
        )

    def _checked_input(
        self, parameters: Symbolic, z: Symbolic | ArrayLike
    ) -> tuple[Symbolic, type]:
        """``z`` as a column of the parameters' CasADi type, and that type; both checked."""
        if not isinstance(parameters, (ca.SX, ca.MX)):
            raise TypeError(f"parameters must be casadi SX or MX, got {type(parameters).__name__}")
        matrix_type = ca.SX if isinstance(parameters, ca.SX) else ca.MX
        if isinstance(z, (ca.SX, ca.MX)):
            if type(z) is not type(parameters):
                raise TypeError(
                    f"z ({type(z).__name__}) and parameters ({type(parameters).__name__}) "
                    "must be the same CasADi type"
                )
            point = cast(Symbolic, z)
        else:
            point = cast(Symbolic, matrix_type(ca.DM(np.asarray(z, dtype=np.float64))))
        if parameters.shape != (self.n_parameters, 1):
            raise ValueError(f"parameters must be ({self.n_parameters}, 1), got {parameters.shape}")
        if point.shape != (self.n_in, 1):
            raise ValueError(f"z must be ({self.n_in}, 1), got {point.shape}")
        return point, matrix_type

    def _std(
        self,
        j: int,
        parameters: Symbolic,
        kernel: Symbolic,
        signal_variance: Symbolic,
        matrix_type: type,
        predictive: bool,
    ) -> Symbolic:
        """Output ``j``'s latent ``sigma_j(z)`` (``predictive``: with the noise variance)."""
        factor = matrix_type(self._lower, self._slice(parameters, f"inverse_cholesky_{j}"))
        whitened = ca.mtimes(factor, kernel)
        variance = ca.fmax(signal_variance[j] - ca.sumsqr(whitened), self.variance_floor)
        if predictive:
            variance = variance + self._slice(parameters, "noise_variance")[j]
        return ca.sqrt(variance)

    @property
    def function(self) -> ca.Function:
        """``casadi.Function`` ``(z, p) -> (mean, std, mean_jacobian_position)`` (SX inside).

        Inputs: ``z`` (n_in, 1), ``p`` (n_parameters, 1). Outputs: ``mean`` (n_out, 1), ``std``
        (n_out, 1), ``mean_jacobian_position`` (n_out, 2). Built once, on first use. It may be
        called numerically or with SX/MX arguments; inside an MX NLP prefer :meth:`predict` with
        MX arguments (see the class notes).
        """
        if self._function is None:
            z = ca.SX.sym("z", self.n_in)
            p = ca.SX.sym("p", self.n_parameters)
            prediction = self.predict(p, z)
            self._function = ca.Function(
                "casadi_gp",
                [z, p],
                [prediction.mean, prediction.std, prediction.mean_jacobian_position],
                ["z", "p"],
                ["mean", "std", "mean_jacobian_position"],
            )
        return self._function

    def evaluate(
        self, z: ArrayLike, parameters: ArrayLike | ca.DM
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Numeric evaluation through :attr:`function`.

        Parameters
        ----------
        z : array_like, shape (n_in,)
        parameters : array_like, shape (n_parameters,), or casadi.DM
            Output of :meth:`pack`. Converting the ~10^4 numbers to a ``casadi.DM`` costs about
            1 ms per call, ~10x the evaluation itself: when evaluating many points with the same
            posterior, pass ``casadi.DM(parameters)`` once.

        Returns
        -------
        mean : ndarray, shape (n_out,)
        std : ndarray, shape (n_out,)
        mean_jacobian_position : ndarray, shape (n_out, 2)
        """
        if not isinstance(parameters, ca.DM):
            parameters = np.asarray(parameters, dtype=np.float64)
        mean, std, jacobian = self.function(np.asarray(z, dtype=np.float64), parameters)
        return (
            np.asarray(mean, dtype=np.float64).ravel(),
            np.asarray(std, dtype=np.float64).ravel(),
            np.asarray(jacobian, dtype=np.float64),
        )
