"""The composition screen of the known-planets run ([planets] composition and radius).

Closed-form cases under the paper's fixed priors at 1 bar (only the measurements vary): tight
errors 10% above the pure-silicate curve give p_rocky = 0 and P = 0 by default and the model's P
with composition "any"; 10% below gives p_rocky = 1; on the curve with a symmetric radius error
p_rocky = 0.5 within the sampling error; an Earth twin and a dense 4 Earth-mass planet keep
P = 1, while 6 M_E at 2.5 R_E and 13 M_E at 3 R_E get P = 0 (P = 1 with "any"). An m sin i
planet's radius draws follow the relation's stated scatter, and bad values are refused by name.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sfuq.errors import InputFileError
from sfuq.massradius import forecaster_log10_radius, forecaster_scatter
from sfuq.report import build_report
from sfuq.results import load_run
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
N = 1024
Z = 4.5  # standard errors allowed for a Monte Carlo check

HEADER = ("pl_name,hostname,pl_bmasse,pl_bmasseerr1,pl_bmasseerr2,pl_bmasselim,pl_bmassprov,"
          "pl_rade,pl_radeerr1,pl_radeerr2,pl_radelim,pl_refname")


def silicate(m: float) -> float:
    """Zeng, Sasselov & Jacobsen (2016), CMF = 0: R = 1.07 M^(1/3.7), written out here."""
    return 1.07 * m ** (1 / 3.7)


def row(name, m, dm, r, dr, prov="Mass"):
    r_txt = "" if r is None else f"{r:.6f}"
    dr_txt = "" if r is None or dr is None else f"{dr:.6f}"
    ndr_txt = "" if r is None or dr is None else f"-{dr:.6f}"
    dm_txt = "" if dm is None else f"{dm}"
    ndm_txt = "" if dm is None else f"-{dm}"
    return f"{name},S,{m},{dm_txt},{ndm_txt},0,{prov},{r_txt},{dr_txt},{ndr_txt},0,test"


CATALOG = "\n".join([
    "# a synthetic catalog in the archive's Planetary Systems Composite Parameters format",
    HEADER,
    row("Earth twin", 1.0, 0.001, 1.0, 0.001),
    row("Dense 4", 4.0, 0.05, 1.50, 0.01),
    row("Puffy 6", 6.0, 0.3, 2.5, 0.05),
    row("Puffy 13", 13.0, 0.5, 3.0, 0.05),
    row("Above", 4.0, 0.001, 1.1 * silicate(4.0), 0.001),
    row("Below", 4.0, 0.001, 0.9 * silicate(4.0), 0.001),
    row("On", 3.0, None, silicate(3.0), 0.05),
    row("RV", 1.2, 0.1, None, None, prov="Msini"),
]) + "\n"


def _run(tmp: Path, extra: str = "", priors: str = "paper", sobol: str = "false",
         pressure: str = "1.0"):
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "cat.csv").write_text(CATALOG)
    path = tmp / "study.toml"
    path.write_text(textwrap.dedent(f"""\
        name = "composition-test"
        priors = "{ROOT / 'priors' / f'{priors}.toml'}"
        seed = 7
        [planets]
        catalog = "cat.csv"
        samples = {N}
        surface_pressure = {pressure}
        sobol = {sobol}
        """) + extra)
    study = load_study(path)
    out = tmp / "out"
    run_study(study, out, n_jobs=1, quiet=True)
    res = build_report(out, tmp / "rep", figures=False, n_jobs=1)
    assert not res["failures"]
    table = pd.read_csv(tmp / "rep" / "tables" / "planets.csv").set_index("pl_name")
    return study, out, table, res


@pytest.fixture(scope="module")
def rocky_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("rocky"))


@pytest.fixture(scope="module")
def any_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("any"), 'composition = "any"\n')


def test_defaults_are_rocky_and_relation(rocky_run):
    study, _, _, res = rocky_run
    assert study.planets.composition == "rocky" and study.planets.radius_rule == "relation"
    cfg = study.planets.config()
    assert cfg["composition"] == "rocky" and cfg["radius"] == "relation"
    md = res["markdown"].read_text()
    assert "Composition `rocky`" in md and "Radius `relation`" in md


def test_done_when_catalog_default_and_any(rocky_run, any_run):
    _, _, t, _ = rocky_run
    _, _, a, res = any_run
    for name in ("Earth twin", "Dense 4"):
        assert t.loc[name, "p_spacefaring"] == 1.0 and t.loc[name, "p_rocky"] == 1.0, name
        assert a.loc[name, "p_spacefaring"] == 1.0, name
    for name in ("Puffy 6", "Puffy 13"):
        assert t.loc[name, "p_spacefaring"] == 0.0 and t.loc[name, "p_rocky"] == 0.0, name
        assert t.loc[name, "share_composition"] == 1.0, name
        assert math.isnan(t.loc[name, "p_spacefaring_if_rocky"])  # no rocky draw
        assert a.loc[name, "p_spacefaring"] == 1.0, name
        assert t.loc[name, "p_spacefaring_any"] == 1.0, name
        assert a.loc[name, "share_composition"] == 0.0 and a.loc[name, "p_rocky"] == 0.0
    assert "Composition `any`" in res["markdown"].read_text()


def test_ten_percent_above_and_below_the_curve(rocky_run, any_run):
    _, _, t, _ = rocky_run
    _, _, a, _ = any_run
    assert t.loc["Above", "p_rocky"] == 0.0 and t.loc["Above", "p_spacefaring"] == 0.0
    # with "any", today's verdict: the model's, which the rocky run also reports
    assert a.loc["Above", "p_spacefaring"] == t.loc["Above", "p_spacefaring_any"] == 1.0
    assert t.loc["Below", "p_rocky"] == 1.0
    assert t.loc["Below", "p_spacefaring"] == t.loc["Below", "p_spacefaring_if_rocky"] == 1.0
    # the interval of p_rocky at 0 and 1 is Wilson's: [0, z^2 / (n + z^2)], [n / (n + z^2), 1]
    z = stats.norm.ppf(0.975)
    assert math.isclose(t.loc["Above", "p_rocky_high"], z**2 / (N + z**2), rel_tol=1e-9)
    assert math.isclose(t.loc["Below", "p_rocky_low"], N / (N + z**2), rel_tol=1e-9)
    # every share, composition included, sums to 1
    shares = [c for c in t.columns if c.startswith("share_")]
    np.testing.assert_allclose(t[shares].sum(axis=1), 1.0, rtol=1e-12)


def test_on_the_curve_half_are_rocky(rocky_run):
    _, out, t, _ = rocky_run
    p = t.loc["On", "p_rocky"]
    assert abs(p - 0.5) <= Z * math.sqrt(0.25 / N)
    assert t.loc["On", "p_rocky_low"] < p < t.loc["On", "p_rocky_high"]
    # composition-aware: P = P(rocky) P(spacefaring | rocky), exactly in counts
    assert math.isclose(t.loc["On", "p_spacefaring"],
                        p * t.loc["On", "p_spacefaring_if_rocky"], rel_tol=1e-12)
    rows = load_run(out, "planets", "planets")
    on = rows[rows["pl_name"] == "On"]
    want = on["planet_radius"] <= 1.07 * on["planet_mass"] ** (1 / 3.7)
    assert (on["rocky"] == want).all()


def test_minimum_mass_radius_draws_follow_the_relation(rocky_run):
    _, out, t, _ = rocky_run
    rows = load_run(out, "planets", "planets")
    rv = rows[rows["pl_name"] == "RV"]
    m, r = rv["planet_mass"].to_numpy(), rv["planet_radius"].to_numpy()
    assert t.loc["RV", "radius_source"] == "relation"
    # standardized log radius ~ N(0, 1) (Chen & Kipping 2017: sigma 0.0403 dex below 2.04 M_E,
    # 0.146 dex above); mc draws, so a KS test is valid
    zs = (np.log10(r) - forecaster_log10_radius(m)) / forecaster_scatter(m)
    assert stats.kstest(zs, "norm").pvalue > 1e-5
    assert abs(zs.mean()) < Z / math.sqrt(zs.size)
    terran = m < 2.04
    lr = np.log10(r[terran]) - forecaster_log10_radius(m[terran])
    assert abs(lr.std(ddof=1) - 0.0403) < Z * 0.0403 / math.sqrt(2 * (lr.size - 1))
    assert 0.0 < t.loc["RV", "p_rocky"] < 1.0


def test_model_radius_keeps_the_old_rows(tmp_path):
    """radius = "model": no radius is drawn (NaN in the sample matrix, R_E mu^beta in the rows)
    and every such draw is rocky by assumption."""
    _, out, t, _ = _run(tmp_path, 'radius = "model"\ncomposition = "any"\n')
    rows = load_run(out, "planets", "planets")
    rv = rows[rows["pl_name"] == "RV"]
    assert not rv["radius_measured"].any() and rv["rocky"].all()
    # the paper's priors fix the mass-radius exponent at 0.27
    np.testing.assert_allclose(rv["planet_radius"], rv["planet_mass"] ** 0.27, rtol=1e-14)
    assert t.loc["RV", "radius_source"] == "model" and t.loc["RV", "p_rocky"] == 1.0


def test_sobol_indicator_is_composition_aware(tmp_path):
    """The Sobol' designs analyse the composition-aware indicator: for a planet whose radius
    lies above the curve in every draw it is 0 throughout (indices undefined), while the
    model's indicator varies with the technology."""
    _run(tmp_path, "", priors="default", sobol="{samples = 64}",
         pressure='{dist = "loguniform", low = 0.1, high = 10.0}')
    sob = pd.read_csv(tmp_path / "rep" / "tables" / "planets_sobol.csv")
    puffy = sob[(sob["pl_name"] == "Puffy 13") & (sob["output"] == "spacefaring")]
    assert len(puffy) and puffy["status"].str.startswith("constant").all()


@pytest.mark.parametrize("body, key, words", [
    ('composition = "gas"', "planets.composition", "'gas' is not one of: rocky, any"),
    ('radius = "measured"', "planets.radius", "'measured' is not one of: relation, model"),
    ("composition = 1", "planets.composition", "expected a string"),
])
def test_bad_values_are_refused_by_name(tmp_path, body, key, words):
    (tmp_path / "cat.csv").write_text(CATALOG)
    path = tmp_path / "study.toml"
    path.write_text(f'name = "x"\nseed = 1\npriors = "{ROOT / "priors" / "paper.toml"}"\n'
                    f'[planets]\ncatalog = "cat.csv"\nsamples = 8\n{body}\n')
    with pytest.raises(InputFileError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and key in msg and words in msg
