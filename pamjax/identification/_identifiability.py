"""What a fit's data determine: rank, conditioning, standard errors and correlations.

Everything here works on the whitened residual Jacobian J (n samples x p parameters, each column
scaled to the parameter's own size) of a least-squares fit at its optimum:

- the columns are normalised to unit length and J's singular values give the rank and the
  condition number: a direction of parameter space along which the residuals do not change is one
  that the data cannot see, whatever the noise;
- the covariance s^2 (J^T J)^-1 is formed from the SVD, and only when the condition number is
  below `CONDITION_MAX`; for a worse-conditioned J the inverse is regularised (singular values
  clipped at sigma_max / CONDITION_MAX), which is only used to pick the parameter to drop, never
  reported as a standard error;
- a residual that is not white (output error of a model that misses something the rig does)
  carries less information than its sample count says: the standard errors are scaled by
  sqrt((1 + rho) / (1 - rho)), rho the residuals' lag-1 autocorrelation (the AR(1) effective
  sample size), which is 1 when the model is right and the noise white.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Above this condition number of the column-normalised Jacobian the fit is treated as singular.
CONDITION_MAX = 1e8
#: A coefficient is identifiable when its standard error is at most this share of its size.
RELATIVE_STD_MAX = 0.5
#: Correlations of the estimates reported (in absolute value) from this level up.
CORRELATION_REPORT = 0.9
#: Cap of the lag-1 autocorrelation used for the standard errors' inflation (a factor <= 14).
RHO_MAX = 0.99


@dataclasses.dataclass(frozen=True)
class Analysis:
    """Identifiability of the p columns of a fit's Jacobian (see the module docstring)."""

    rank: int
    condition_number: float
    std: np.ndarray  # (p,), in the columns' own units; from the regularised inverse if singular
    correlation: np.ndarray  # (p, p)
    inflation: float  # factor applied to `std` for the residuals' autocorrelation
    rho: float  # the residuals' lag-1 autocorrelation (pooled over runs)
    singular: bool  # condition number above CONDITION_MAX: `std` is not a standard error


def lag1_autocorrelation(residuals: np.ndarray, mask: np.ndarray) -> float:
    """Lag-1 autocorrelation of m residual series pooled, shape (m, n) with a 0/1 mask.

    The fit takes the larger of the angle's and the velocity's (the conservative choice)."""
    r = residuals * mask
    pairs = mask[:, 1:] * mask[:, :-1]
    num = float(np.sum(r[:, 1:] * r[:, :-1] * pairs))
    den = float(np.sum(r**2))
    return num / den if den > 0 else 0.0


def analyse(jac: np.ndarray, residuals: np.ndarray, dof: int, rho: float) -> Analysis:
    """Rank, condition number, standard errors and correlations of the columns of `jac`.

    `jac` is the whitened Jacobian (n, p) in scaled parameters, `residuals` the whitened residual
    vector at the optimum, `dof` its degrees of freedom, `rho` the residuals' autocorrelation.
    """
    norms = np.linalg.norm(jac, axis=0)
    unseen = norms <= 0
    safe = np.where(unseen, 1.0, norms)
    _, s, vt = np.linalg.svd(jac / safe, full_matrices=False)
    s_max = float(s[0]) if s.size else 0.0
    tol = s_max * max(jac.shape) * np.finfo(float).eps
    rank = int(np.sum(s > tol))
    condition = float(s_max / s[-1]) if s.size and s[-1] > 0 else float("inf")
    singular = bool(np.any(unseen) or condition > CONDITION_MAX)
    s_reg = np.maximum(s, s_max / CONDITION_MAX) if s_max > 0 else np.ones_like(s)
    cov_normalised = (vt.T / s_reg**2) @ vt
    s2 = float(residuals @ residuals) / max(dof, 1)
    rho_c = min(max(rho, 0.0), RHO_MAX)
    inflation = float(np.sqrt((1.0 + rho_c) / (1.0 - rho_c)))
    var = np.diag(cov_normalised) * s2 * inflation**2
    std = np.sqrt(np.maximum(var, 0.0)) / safe
    std = np.where(unseen, np.inf, std)
    d = np.sqrt(np.diag(cov_normalised))
    correlation = cov_normalised / np.outer(d, d)
    return Analysis(rank, condition, std, correlation, inflation, float(rho), singular)


def high_correlations(
    analysis: Analysis, names: tuple[str, ...], index: int, among: np.ndarray
) -> dict[str, float]:
    """Correlations of estimate `index` with the others in `among` (indices) above the level."""
    row = analysis.correlation[index]
    return {
        names[j]: float(row[j]) for j in among if j != index and abs(row[j]) >= CORRELATION_REPORT
    }
