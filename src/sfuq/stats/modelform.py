"""The share of an output's variance that a discrete model choice explains, from a paired design.

In a paired design every draw X_i of the parameters is evaluated under every model form
f = 1..F, giving Y[i, f]. With the form drawn independently of X with probabilities w_f, the
output Y = g(X, D) has, by the law of total variance,

    Var(Y) = Var(E[Y | D]) + E[Var(Y | D)],   E[Y | D = f] = mu_f = E_X[g(X, f)],

and the share of the variance that is model form is the first-order Sobol' index of D,

    S_D = Var(E[Y | D]) / Var(Y) = sum_f w_f (mu_f - mu)^2 / sum_f w_f E_X[(g(X, f) - mu)^2],

with mu = sum_f w_f mu_f. :func:`form_variance_share` estimates it with the sample means over
the draws (the plug-in estimator: population moments of the sample, ddof = 0) and a
percentile-bootstrap interval that resamples the draws (each draw keeps its F outputs: the
pairing). Units: those of Y for the moments; the share is dimensionless.
"""

from __future__ import annotations

import numpy as np

from ..errors import SfuqError

__all__ = ["form_moments", "form_variance_share"]


def _check(Y, weights) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(Y, dtype=float)
    if y.ndim != 2 or y.shape[0] < 2 or y.shape[1] < 2:
        raise SfuqError(f"expected outputs of shape (draws >= 2, forms >= 2), got {y.shape}")
    if not np.isfinite(y).all():
        raise SfuqError("the outputs must be finite (clip censored values first)")
    w = np.asarray(weights, dtype=float)
    if w.shape != (y.shape[1],) or not (np.isfinite(w) & (w > 0)).all():
        raise SfuqError(f"expected {y.shape[1]} positive weights, one per form, got {weights!r}")
    return y, w / w.sum()


def form_moments(Y, weights) -> dict[str, float]:
    """The plug-in moments of a paired design.

    Parameters
    ----------
    Y : array_like, shape (n, F)
        Output of draw i under form f [unit of Y], finite.
    weights : array_like, shape (F,)
        Probabilities of the forms (renormalized to sum 1).

    Returns
    -------
    dict
        ``mean`` (mu), ``variance`` (Var Y), ``between`` (Var E[Y|D]) [unit of Y, squared
        for the variances] and ``share`` (between / variance; NaN when Var Y = 0).
    """
    y, w = _check(Y, weights)
    return _moments(y, w)


def _moments(y: np.ndarray, w: np.ndarray) -> dict[str, float]:
    mu_f = y.mean(axis=0)
    mu = float(w @ mu_f)
    variance = float(w @ ((y - mu) ** 2).mean(axis=0))
    between = float(w @ (mu_f - mu) ** 2)
    return {"mean": mu, "variance": variance, "between": between,
            "share": between / variance if variance > 0 else float("nan")}


def form_variance_share(Y, weights, *, n_boot: int = 1000, conf_level: float = 0.95,
                        rng=None) -> dict[str, float]:
    """The model-form share of the variance, S_D, with a bootstrap interval.

    Parameters
    ----------
    Y : array_like, shape (n, F)
        Output of draw i under form f, finite [unit of Y].
    weights : array_like, shape (F,)
        Probabilities of the forms.
    n_boot : int
        Bootstrap resamples of the draws (>= 2).
    conf_level : float
        Coverage of the interval, in (0, 1).
    rng : None, int, SeedSequence or Generator
        Source of the resampling (SPEC 7).

    Returns
    -------
    dict
        :func:`form_moments`' entries and ``low``, ``high``: the percentile-bootstrap limits of
        ``share`` [-], ``n`` the draws.
    """
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    if int(n_boot) < 2:
        raise SfuqError(f"n_boot must be at least 2, got {n_boot!r}")
    y, w = _check(Y, weights)
    out = _moments(y, w)
    gen = np.random.default_rng(rng)
    n = y.shape[0]
    boot = np.empty(int(n_boot))
    for b in range(int(n_boot)):
        boot[b] = _moments(y[gen.integers(0, n, size=n)], w)["share"]
    boot = boot[np.isfinite(boot)]
    alpha = 1.0 - conf_level
    if boot.size:
        out["low"], out["high"] = (float(v) for v in np.quantile(boot, [alpha / 2,
                                                                      1 - alpha / 2]))
    else:
        out["low"] = out["high"] = float("nan")
    out["n"] = n
    return out
