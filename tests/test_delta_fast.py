"""The compiled delta estimator (:mod:`sfuq.stats.delta`) against SALib's own
:func:`SALib.analyze.delta.analyze`: the same numbers, bit for bit, where it answers, and no
answer (SALib runs instead) where it does not follow SALib."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from SALib.analyze import delta

from sfuq.stats.delta import _pairwise_sum, delta_analyze, fast_path_holds


def _salib(x, y, resamples, seed):
    problem = {"num_vars": 1, "names": ["x"], "bounds": [[float(x.min()), float(x.max())]]}
    with warnings.catch_warnings(record=True):
        return delta.analyze(problem, x[:, None], y, num_resamples=resamples,
                             conf_level=0.95, seed=seed, method="delta")


def _ours(x, y, resamples, seed):
    with warnings.catch_warnings(record=True):
        return delta_analyze(x, y, resamples, 0.95, seed)


CASES = {
    # an output that depends on the parameter, with noise
    "smooth": lambda r, n: (r.random(n), None),
    # a clipped output (many equal values, as a censored ceiling gives) and a parameter with
    # ties: the classes and the resamples hold repeated values
    "clipped": lambda r, n: ((np.round(r.random(n) * 20) + 1) / 21, 0.6),
    # balanced and raw differ by more than 0.1: SALib's note
    "skewed": lambda r, n: (r.random(n) ** 6, None),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("n", [180, 700])
def test_same_numbers_as_salib(case, n):
    rng = np.random.default_rng(n + len(case))
    x, clip = CASES[case](rng, n)
    y = np.sin(5.0 * x) + 0.4 * rng.standard_normal(n)
    if clip is not None:
        y = np.minimum(y, clip)
    ref = _salib(x, y, 4, 11)
    ours = _ours(x, y, 4, 11)
    assert ours is not None
    assert ours["delta_raw"].tobytes() == np.asarray(ref["delta_raw"]).tobytes()
    assert ours["delta_raw_conf"].tobytes() == np.asarray(ref["delta_raw_conf"]).tobytes()
    assert ours["notes"] == list(ref["notes"])


def test_the_generator_is_left_where_salib_leaves_it():
    """Both draw the same numbers from numpy's global generator: the next draw agrees."""
    rng = np.random.default_rng(5)
    x, y = rng.random(300), rng.random(300)
    _salib(x, y, 3, 9)
    after_salib = np.random.random()  # noqa: NPY002
    _ours(x, y, 3, 9)
    assert np.random.random() == after_salib  # noqa: NPY002


def test_no_answer_where_salib_runs_its_step_variant_or_cannot_estimate():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(400)  # values on both sides of 0: SALib's "step" variant runs
    assert _ours(x, x + rng.random(400), 3, 4) is None
    assert _ours(np.ones(400), rng.random(400), 3, 4) is None  # a constant parameter
    assert _ours(rng.random(400), np.full(400, 2.0), 3, 4) is None  # a constant output
    y = rng.random(400)
    y[3] = np.nan
    assert _ours(rng.random(400), y, 3, 4) is None


def test_the_process_check_passes_here():
    assert fast_path_holds()


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 99, 128, 129, 255, 256, 1000, 2048, 4099])
def test_pairwise_sum_is_numpys(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal(n + 5) * 10.0 ** rng.uniform(-4, 4, n + 5)
    assert _pairwise_sum(a, 5, n) == np.sum(a[5:5 + n])


@pytest.mark.parametrize("case", sorted(CASES))
def test_without_the_comparison_the_raw_variant_keeps_its_bits(case):
    """``compare=False`` leaves out the balanced variant's kernel sums but takes its draws:
    the raw estimate and half-width are SALib's, and the generator ends where SALib's does."""
    rng = np.random.default_rng(40 + len(case))
    x, clip = CASES[case](rng, 400)
    y = np.sin(5.0 * x) + 0.4 * rng.standard_normal(400)
    if clip is not None:
        y = np.minimum(y, clip)
    ref = _salib(x, y, 4, 13)
    after_salib = np.random.random()  # noqa: NPY002
    with warnings.catch_warnings(record=True):
        ours = delta_analyze(x, y, 4, 0.95, 13, compare=False)
    assert np.random.random() == after_salib  # noqa: NPY002
    assert ours["delta_raw"].tobytes() == np.asarray(ref["delta_raw"]).tobytes()
    assert ours["delta_raw_conf"].tobytes() == np.asarray(ref["delta_raw_conf"]).tobytes()
    assert ours["notes"] == [n.split(" Raw delta differs")[0] for n in ref["notes"]]



def test_the_checks_without_kernel_sums_fail_where_the_bandwidths_do():
    """Without the kernel sums (the balanced variant drawn but not computed) a resample still
    fails where a bandwidth of SALib's would: a constant resample of a regular output (one
    whose mean is exact, so that SALib's covariance is 0 too), with or without the shortcut.
    (Where a constant's mean rounds, SALib's covariance is not 0 and it does not fail; failing
    there is safe: SALib then runs and gives its own numbers.)"""
    from sfuq.stats.delta import _calc_delta, _regular, _Unlike

    y = np.arange(64) / 64.0
    assert _regular(y)
    assert not _regular(np.array([0.0, 1e-120, 1.0]))  # distinct values too close
    assert not _regular(np.array([0.0, 1e120]))
    rank_x = (np.arange(64, dtype=np.int64), 64)
    m = np.linspace(0, 64, 5)
    grid = np.linspace(0.0, 1.0, 100)
    dgrid = np.diff(grid)
    same = np.full(64, 32, dtype=np.int64)  # y = 0.5
    for regular in (True, False):
        with pytest.raises(_Unlike):
            _calc_delta(y, same, rank_x, m, grid, dgrid, value=False, regular=regular)
        assert np.isnan(_calc_delta(y, np.arange(64), rank_x, m, grid, dgrid, value=False,
                                    regular=regular))
