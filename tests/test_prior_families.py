"""Distribution families as registered classes: a family defined here (not in src/) that a prior
file names and a study run samples, the registry's refusals, and the unknown-family message."""

from __future__ import annotations

import importlib.util
import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from sfuq.errors import InputFileError, SfuqError
from sfuq.priors import (
    DISTRIBUTIONS,
    Family,
    check_args,
    freeze,
    load_priors,
    parse_priors,
    register,
    support,
    unregister,
)
from sfuq.results import load_samples
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "sfuq"
BUILTIN = ("uniform", "loguniform", "normal", "truncnorm", "lognormal", "triangular", "beta",
           "fixed")


class HalfNormal(Family):
    """|N(0, scale^2)| shifted to start at low: support [low, inf)."""

    name = "halfnormal"
    args = ("low", "scale")
    description = "low + |N(0, scale^2)|; support [low, inf)"
    unbounded = True

    def check(self, a):
        problem = super().check(a)
        if problem is None and not a["scale"] > 0:
            return f"non-positive scale: scale = {a['scale']:g} must be > 0"
        return problem

    def support(self, a):
        return a["low"], math.inf, True, False

    def frozen(self, a):
        return stats.halfnorm(loc=a["low"], scale=a["scale"])


PRIORS = """\
[payload_mass]
dist = "halfnormal"
low = 500.0
scale = 2000.0
unit = "kg"
source = "a family defined in the tests"

[isp_upper]
dist = "uniform"
low = 420.0
high = 465.0
unit = "s"
source = "test"
"""

STUDY = """\
name = "halfnormal"
priors = "halfnormal.toml"
seed = 7

[ceiling]
sampler = "mc"
samples = 64
pressures = [1.0]
"""


@pytest.fixture
def halfnormal():
    register(HalfNormal)
    try:
        yield DISTRIBUTIONS["halfnormal"]
    finally:
        unregister("halfnormal")
    assert "halfnormal" not in DISTRIBUTIONS


def _reference():
    spec = importlib.util.spec_from_file_location(
        "docs_reference", ROOT / "docs" / "scripts" / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_family_defined_outside_src_is_read_checked_sampled_and_documented(tmp_path,
                                                                           halfnormal):
    assert not any("halfnormal" in p.read_text() for p in SRC.rglob("*.py"))
    (tmp_path / "halfnormal.toml").write_text(PRIORS)
    (tmp_path / "study.toml").write_text(STUDY)
    priors = load_priors(tmp_path / "halfnormal.toml")
    p = priors["payload_mass"]
    assert p.family is halfnormal and not p.fixed and priors.sampled == ("isp_upper",
                                                                         "payload_mass")
    ref = stats.halfnorm(loc=500.0, scale=2000.0)
    q = np.array([0.001, 0.1, 0.5, 0.9, 0.999])
    np.testing.assert_allclose(p.ppf(q), ref.ppf(q), rtol=1e-12)
    assert p.mean() == pytest.approx(500.0 + 2000.0 * math.sqrt(2.0 / math.pi), rel=1e-12)
    assert p.support == (500.0, math.inf, True, False)
    assert check_args("halfnormal", {"low": 0.0, "scale": -1.0}).startswith("non-positive")
    assert support("halfnormal", p.args)[0] == 500.0
    assert freeze("halfnormal", p.args).ppf(0.5) == ref.ppf(0.5)

    run_study(load_study(tmp_path / "study.toml"), tmp_path / "out", n_jobs=1, quiet=True)
    drawn = load_samples(tmp_path / "out", "ceiling")["payload_mass"].to_numpy()
    assert drawn.size == 64 and drawn.min() >= 500.0 and np.unique(drawn).size == 64
    # the run drew the family's distribution (a fixed seed: this p-value is fixed, and a
    # wrong family, e.g. an unshifted or a uniform one, gives p < 1e-10)
    assert stats.kstest(drawn, ref.cdf).pvalue > 1e-3
    assert "`halfnormal` | `low`, `scale` |" in _reference().distributions()

    # the family's own checks: its arguments, and its support against the parameter's domain
    bad = PRIORS.replace("scale = 2000.0", "scale = 0.0")
    with pytest.raises(InputFileError, match=r"payload_mass.*scale = 0 must be > 0"):
        parse_priors(tomllib.loads(bad), "bad.toml")
    negative = PRIORS.replace("low = 500.0", "low = -5.0")
    with pytest.raises(InputFileError, match=r"leaves the physical domain .*use truncnorm"):
        parse_priors(tomllib.loads(negative), "negative.toml")


def test_without_its_family_the_file_is_refused_naming_the_families(tmp_path):
    path = tmp_path / "halfnormal.toml"
    path.write_text(PRIORS)
    with pytest.raises(InputFileError) as exc:
        load_priors(path)
    message = str(exc.value)
    assert "payload_mass.dist" in message and "unknown distribution 'halfnormal'" in message
    assert message.endswith("valid distributions are: " + ", ".join(BUILTIN))


def test_an_unknown_dist_is_refused_with_the_list_of_families():
    data = {"isp_lower": {"dist": "weibull", "low": 1.0, "unit": "s", "source": "t"}}
    with pytest.raises(InputFileError, match=r"isp_lower\.dist.*unknown distribution "
                       r"'weibull'; valid distributions are: uniform, loguniform, normal, "
                       r"truncnorm, lognormal, triangular, beta, fixed"):
        parse_priors(data, "x.toml")
    with pytest.raises(SfuqError, match="unknown distribution 'weibull'"):
        check_args("weibull", {})


def test_the_registry_refuses_a_taken_name_and_malformed_families(halfnormal):
    assert tuple(DISTRIBUTIONS) == (*BUILTIN, "halfnormal")
    with pytest.raises(SfuqError, match="'halfnormal' is already registered"):
        register(HalfNormal)

    class Uniform(HalfNormal):
        name = "uniform"

    with pytest.raises(SfuqError, match="'uniform' is already registered"):
        register(Uniform)
    for attrs, match in (({"name": "Half Normal"}, "lower-case identifier"),
                         ({"name": "h2", "args": ["low"]}, "tuple of distinct names"),
                         ({"name": "h3", "args": ("low", "low")}, "tuple of distinct names"),
                         ({"name": "h4", "args": ("low", "unit")}, "'unit' is a key"),
                         ({"name": "h5", "description": None}, "description")):
        with pytest.raises(SfuqError, match=match):
            register(type("Bad", (HalfNormal,), attrs))
    with pytest.raises(SfuqError, match="not a subclass"):
        register(object)
    with pytest.raises(SfuqError, match="no distribution family 'h2'"):
        unregister("h2")
    assert tuple(DISTRIBUTIONS) == (*BUILTIN, "halfnormal")


def test_every_builtin_family_is_a_class_of_its_own():
    assert tuple(DISTRIBUTIONS) == BUILTIN
    classes = [type(f) for f in DISTRIBUTIONS.values()]
    assert len(set(classes)) == len(classes)
    for name, fam in DISTRIBUTIONS.items():
        assert fam.name == name and fam.description and set(fam.units) <= set(fam.args)
    assert [n for n, f in DISTRIBUTIONS.items() if not f.sampled] == ["fixed"]


def test_a_prior_keeps_its_family_after_the_family_is_unregistered(tmp_path):
    register(HalfNormal)
    try:
        priors = load_priors(_write(tmp_path, PRIORS))
    finally:
        unregister("halfnormal")
    x = priors.ppf(np.full((3, priors.dimension), 0.5))
    assert np.all(x[:, priors.sampled.index("payload_mass")] > 500.0)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "p.toml"
    path.write_text(textwrap.dedent(text))
    return path
