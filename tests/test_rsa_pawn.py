"""SALib's RSA and PAWN statistics through :mod:`sfuq.stats.rsa_pawn` against SALib's own
:func:`SALib.analyze.rsa.analyze` and :func:`SALib.analyze.pawn.analyze`: the same numbers,
bit for bit, where it answers, and no answer (SALib runs instead) where it does not follow
scipy."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from SALib.analyze import pawn, rsa

from sfuq.stats.rsa_pawn import KS_EXACT_LIMIT, fast_path_holds, pawn_statistics, rsa_statistics


def _problem(d):
    return {"num_vars": d, "names": [f"x{i}" for i in range(d)], "bounds": [[0.0, 1.0]] * d}


def _sample(n, seed, clip):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    x[:, 2] = np.round(x[:, 2] * 12.0)  # a parameter with ties
    y = np.sin(5.0 * x[:, 0]) + x[:, 1] ** 2 + 0.3 * rng.standard_normal(n)
    if clip:
        y = np.minimum(y, np.quantile(y, 0.8))  # a censored output: many equal values
    return x, y


@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("n,bins", [(300, 10), (2000, 7)])
def test_rsa_is_salibs(n, bins, clip):
    x, y = _sample(n, n + bins, clip)
    with warnings.catch_warnings(record=True):
        ref = rsa.analyze(_problem(3), x, y, bins=bins, target="Y")
    ours = rsa_statistics(x, y, bins)
    for i in range(3):
        assert ours[:, i].tobytes() == np.asarray(ref[f"x{i}"], dtype=float).tobytes()


@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("n", [500, KS_EXACT_LIMIT + 700])
def test_pawn_is_salibs(n, clip):
    """Below scipy's exact limit its own function runs, above it the sorted-sample distance."""
    x, y = _sample(n, n, clip)
    with warnings.catch_warnings(record=True):
        ref = pawn.analyze(_problem(3), x, y, S=10)
    ours = pawn_statistics(x, y, 10)
    for k in ("minimum", "median", "maximum"):
        assert ours[k].tobytes() == np.asarray(ref[k], dtype=float).tobytes()


def test_no_answer_on_non_finite_values_or_a_part_too_small():
    x, y = _sample(200, 1, False)
    y_bad = y.copy()
    y_bad[5] = np.nan
    assert rsa_statistics(x, y_bad, 10) is None
    assert pawn_statistics(x, y_bad, 10) is None
    x_bad = x.copy()
    x_bad[7, 1] = np.inf
    assert rsa_statistics(x_bad, y, 10) is None
    assert pawn_statistics(x_bad, y, 10) is None
    # the first of two bins holds all the output's values but one (scipy's too-small sample)
    y_one = np.ones(200)
    y_one[0], y_one[-1] = 0.0, 2.0
    assert rsa_statistics(x, y_one, 2) is None


def test_the_process_check_passes_here():
    assert fast_path_holds()
