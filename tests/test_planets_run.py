"""The known-planets run ([planets]): study keys, the sample matrix, the run end to end on a small
catalog (with paper priors, where only the measurements vary, and with the default priors),
bit-identical results for 1 and 2 jobs, resume, the reduction against the stored points and in
another merge order, the grouped Sobol' design against a closed form, and the report section."""

from __future__ import annotations

import math
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sfuq import runner
from sfuq.analyses import for_run
from sfuq.analyses.base import unprefixed
from sfuq.analyses.planets import ALPHA_LAUNCH_MASS, ALPHA_PLANET, FIRST_COLUMNS, Planets
from sfuq.constants import EARTH_MASS, EARTH_RADIUS, G
from sfuq.errors import InputFileError, SfuqError
from sfuq.measurements import true_mass_cdf
from sfuq.report import build_report
from sfuq.results import iter_reductions, load_manifest, load_run, load_samples
from sfuq.runner import evaluate_chunk, run_study
from sfuq.runs.planets import ROW_COLUMNS, plan, sobol_groups
from sfuq.sampling import SaltelliDesign
from sfuq.stats.sobol import sobol_indices
from sfuq.study import RUN_NAMES, load_study

ROOT = Path(__file__).resolve().parents[1]
Z = 4.5  # standard errors allowed for a Monte Carlo check (two-sided p about 7e-6)

HEADER = ("pl_name,hostname,pl_bmasse,pl_bmasseerr1,pl_bmasseerr2,pl_bmasselim,pl_bmassprov,"
          "pl_rade,pl_radeerr1,pl_radeerr2,pl_radelim,pl_refname,sy_dist")
CATALOG = f"""\
# This file was produced by the NASA Exoplanet Archive (a test copy)
# COLUMN pl_name: Planet Name
{HEADER}
Inner b,Star A,1.20,0.10,-0.10,0,Mass,1.050,0.030,-0.020,0,Test 2020,10.1
RV c,Star B,3.00,0.40,-0.30,0,Msini,,,,,Test 2021,3.2
Big d,Star C,9.70,1.41,-1.44,0,Mass,1.868,0.066,-0.034,0,Test 2016,290
Exact RV e,Star D,2.00,,,0,Msini,,,,,Test 2019,5.0
Earth,Sun,1.0,,,0,Mass,1.0,,,0,controls,0
Nomass f,Star E,,,,,,1.11,0.14,-0.13,0,Test 2014,150
"""
PAPER_CATALOG = f"""\
{HEADER}
Low,Star A,1.000,0.001,-0.001,0,Mass,1.0000,0.001,-0.001,0,test,1
High,Star B,20.00,0.02,-0.02,0,Mass,{20**0.27:.4f},0.001,-0.001,0,test,1
Earth,Sun,1.0,,,0,Mass,1.0,,,0,controls,0
"""


def _study(base: Path, body: str, catalog: str = CATALOG, priors: str = "default") -> Path:
    base.mkdir(parents=True, exist_ok=True)
    (base / "cat.csv").write_text(catalog)
    path = base / "study.toml"
    path.write_text(textwrap.dedent(f"""\
        name = "planets-test"
        priors = "{ROOT / 'priors' / f'{priors}.toml'}"
        seed = 20261214
        """) + textwrap.dedent(body))
    return path


DEFAULT_BODY = """\
[planets]
catalog = "cat.csv"
samples = 256
sampler = "mc"
sobol = {samples = 32}

[map]
sampler = "sobol"
samples = 16
planet_mass = {start = 0.5, stop = 20.0, num = 5, spacing = "log"}
surface_pressure = [0.1, 1.0, 10.0]

[execution]
chunk_size = 700

[analyses]
num_resamples = 30
"""


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("planets")
    path = _study(base / "study", DEFAULT_BODY)
    study = load_study(path)
    out = base / "one"
    run_study(study, out, n_jobs=1, quiet=True)
    return study, out


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("paper")
    path = _study(base / "study", """\
        [planets]
        catalog = "cat.csv"
        samples = 128
        sobol = {samples = 16}
        [execution]
        chunk_size = 100
        """, catalog=PAPER_CATALOG, priors="paper")
    study = load_study(path)
    out = base / "out"
    run_study(study, out, quiet=True)
    return study, out


# --- the study file ----------------------------------------------------------------------------


def test_defaults_and_the_configuration(tmp_path):
    path = _study(tmp_path, '[planets]\ncatalog = "cat.csv"\nsamples = 8\n')
    run = load_study(path).planets
    assert RUN_NAMES.index("planets") >= 4  # appended: the other runs keep their seeds
    assert run.sampler == "mc" and run.samples == 8 and run.keep_points
    assert run.n_replicates == 1
    assert run.surface_pressure.config() == {"dist": "loguniform", "low": 0.1, "high": 10.0}
    assert run.sobol.samples == 256 and run.sobol.output == "engine_demand"
    assert [p.name for p in run.catalog] == ["Inner b", "RV c", "Big d", "Exact RV e", "Earth"]
    assert [s.name for s in run.catalog.skipped] == ["Nomass f"]
    cfg = run.config()
    assert cfg["catalog"] == "cat.csv" and cfg["catalog_sha256"] == run.catalog.sha256
    fixed = _study(tmp_path / "b", '[planets]\ncatalog = "cat.csv"\nsamples = 8\n'
                   'surface_pressure = 1.5\nsobol = false\n')
    run = load_study(fixed).planets
    assert run.surface_pressure.config() == 1.5 and run.sobol is None
    assert run.config()["sobol"] is False


@pytest.mark.parametrize("body, key, words", [
    ('catalog = "cat.csv"\nsamples = 8\nsample = 3', "planets.sample", "unknown key"),
    ('catalog = "nope.csv"\nsamples = 8', "planets.catalog", "not found"),
    ('catalog = "cat.csv"\nsamples = 0', "planets.samples", ">= 1"),
    ('catalog = "cat.csv"\nsamples = 8\nsampler = "saltelli"', "planets.sampler", "one of"),
    ('catalog = "cat.csv"\nsamples = 8\nsurface_pressure = -1.0', "planets.surface_pressure",
     ">= 0"),
    ('catalog = "cat.csv"\nsamples = 8\nsurface_pressure = {dist = "normal", mean = 1.0, '
     'std = 0.5}', "planets.surface_pressure.dist", "not one of"),
    ('catalog = "cat.csv"\nsamples = 8\nsurface_pressure = {dist = "uniform", low = -1.0, '
     'high = 2.0}', "planets.surface_pressure", "leaves [0, inf)"),
    ('catalog = "cat.csv"\nsamples = 8\nsurface_pressure = {dist = "loguniform", low = 0.1}',
     "planets.surface_pressure.high", "missing"),
    ('catalog = "cat.csv"\nsamples = 8\nsobol = {samples = 8, output = "ceiling"}',
     "planets.sobol.output", "not one of"),
    ('catalog = "cat.csv"\nsamples = 8\nsobol = 3', "planets.sobol", "or false"),
    ('catalog = "cat.csv"\nsamples = 12\nreplicates = 8', "planets.replicates", "multiple"),
])
def test_bad_keys_give_one_line_naming_file_and_key(tmp_path, body, key, words):
    path = _study(tmp_path, "[planets]\n" + body + "\n")
    with pytest.raises(InputFileError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and key in msg and words in msg


def test_bad_catalog_row_and_empty_catalog(tmp_path):
    bad = CATALOG.replace("Inner b,Star A,1.20", "Inner b,Star A,heavy")
    path = _study(tmp_path, '[planets]\ncatalog = "cat.csv"\nsamples = 8\n', catalog=bad)
    with pytest.raises(InputFileError, match=r"cat\.csv.*line 4 \(Inner b\), column pl_bmasse"):
        load_study(path)
    none = HEADER + "\nNomass f,Star E,,,,,,1.11,0.14,-0.13,0,Test 2014,150\n"
    path = _study(tmp_path / "b", '[planets]\ncatalog = "cat.csv"\nsamples = 8\n', catalog=none)
    with pytest.raises(InputFileError, match="planets.catalog.*no planet.*usable mass"):
        load_study(path)


def test_sobol_designs_refuse_correlated_priors_but_the_probabilities_do_not(tmp_path):
    body = '[planets]\ncatalog = "cat.csv"\nsamples = 8\n'
    with pytest.raises(InputFileError, match="planets.sobol.*independent inputs"):
        load_study(_study(tmp_path, body, priors="correlated"))
    study = load_study(_study(tmp_path / "b", body + "sobol = false\n", priors="correlated"))
    m = run_study(study, tmp_path / "out", quiet=True)
    assert m["status"] == "complete"


# --- the sample matrix -------------------------------------------------------------------------


def test_sample_matrix_blocks_groups_and_measurements(tmp_path):
    study = load_study(_study(tmp_path, DEFAULT_BODY))
    run = study.planets
    values, columns, info = plan(study.priors, run, np.random.default_rng(1))
    d = study.priors.dimension
    assert columns == [*study.priors.sampled, *ROW_COLUMNS]
    assert values.shape == (run.rows(d), d + len(ROW_COLUMNS))
    col = {c: values[:, j] for j, c in enumerate(columns)}
    recs = info["planets"]
    for k, rec in enumerate(recs):
        a, b = rec["rows"]
        assert b - a == run.samples
        assert np.all(col["pl_index"][a:b] == k) and np.all(col["design"][a:b] == 0)
    # Sobol' designs: RV c varies mass, inclination and its radius (drawn from the mass-radius
    # relation), Exact RV e its inclination and radius, Earth has no planet group
    factors = {r["name"]: r["sobol"]["factors"] for r in recs}
    assert factors["RV c"] == ["planet", "pressure", "technology"]
    assert factors["Earth"] == ["pressure", "technology"]
    assert recs[1]["sobol"]["design"]["names"][:3] == ["mass", "radius", "inclination"]
    assert [r["radius_source"] for r in recs] == ["measured", "relation", "measured",
                                                  "relation", "measured"]
    for rec in recs:
        a, b = rec["sobol"]["rows"]
        assert b - a == 32 * (len(rec["sobol"]["factors"]) + 2)
        assert np.all(col["design"][a:b] == 1) and np.all(col["pl_index"][a:b] == rec["index"])
    # measurements: a radius from the relation for the m sin i planets, true mass >= m sin i
    rv = slice(*recs[1]["rows"])
    assert np.all(col["measured_radius"][rv] > 0)
    ex = slice(*recs[3]["rows"])
    assert np.all(col["planet_mass"][ex] >= 2.0)
    earth = slice(*recs[4]["rows"])
    assert np.all(col["planet_mass"][earth] == 1.0) and np.all(col["measured_radius"][earth] == 1)
    p = col["surface_pressure"][: len(recs) * run.samples]
    assert p.min() >= 0.1 and p.max() <= 10.0
    # pressure log-uniform on 0.1-10 bar (mc sampler: a KS test is valid)
    ks = stats.kstest(np.log10(p), stats.uniform(-1, 2).cdf)
    assert ks.pvalue > 1e-6
    # the probability sample does not depend on the Sobol' settings
    other = load_study(_study(tmp_path / "b", DEFAULT_BODY.replace("sobol = {samples = 32}",
                                                                   "sobol = false")))
    v2, _, _ = plan(other.priors, other.planets, np.random.default_rng(1))
    n = len(recs) * run.samples
    assert v2.shape[0] == n and np.array_equal(v2, values[:n], equal_nan=True)


def test_a_planet_with_one_uncertain_group_needs_no_design(tmp_path):
    study = load_study(_study(tmp_path, '[planets]\ncatalog = "cat.csv"\nsamples = 4\n'
                              'surface_pressure = 1.0\n', priors="paper"))
    cat = study.planets.catalog
    assert sobol_groups(cat["Earth"], (), False) == {}
    assert sobol_groups(cat["Inner b"], (), False) == {"planet": ("mass", "radius")}
    values, _, info = plan(study.priors, study.planets, np.random.default_rng(0))
    assert values.shape[0] == 4 * len(cat)
    why = {r["name"]: r["sobol"]["why"] for r in info["planets"]}
    assert "nothing" in why["Earth"] and "only one uncertain group (planet)" in why["Inner b"]


def test_grouped_saltelli_design_against_a_closed_form(tmp_path):
    """An additive output of the design's physical columns, Y = log M + log P, has the Sobol'
    shares Var(log M) / Var(Y) (planet) and Var(log P) / Var(Y) (pressure), and none from the
    technology group: the design's groups must carry the right columns in SALib's order. For a
    minimum mass, log M = log(m sin i) - log(sin i) with independent terms (cos i uniform)."""
    from scipy import integrate

    study = load_study(_study(tmp_path, DEFAULT_BODY.replace("samples = 32", "samples = 2048")))
    values, columns, info = plan(study.priors, study.planets, np.random.default_rng(5))
    col = {c: values[:, j] for j, c in enumerate(columns)}
    rec = info["planets"][1]  # RV c: m sin i = 3.00 +0.40 -0.30, no radius
    assert rec["name"] == "RV c"
    a, b = rec["sobol"]["rows"]
    y = np.log(col["planet_mass"][a:b]) + np.log(col["surface_pressure"][a:b])
    design = SaltelliDesign.from_record(rec["sobol"]["design"])
    assert design.factors == ["planet", "pressure", "technology"]
    r = sobol_indices(design.salib_problem(), y, n_base=design.n_base, second_order=False,
                      num_resamples=100, rng=3).indices.set_index("parameter")
    u = (np.arange(200000) + 0.5) / 200000
    var_msini = np.var(np.log(study.planets.catalog["RV c"].mass.ppf(u)))

    def moment(k):  # E[(-log sin i)^k], cos i uniform on [0, 1)
        return integrate.quad(lambda c: (-0.5 * math.log1p(-c * c)) ** k, 0.0, 1.0,
                              limit=200)[0]

    assert math.isclose(moment(1), 1.0 - math.log(2.0), rel_tol=1e-9)
    var_m = var_msini + moment(2) - moment(1) ** 2
    var_p = math.log(100.0) ** 2 / 12.0
    exact = {"planet": var_m / (var_m + var_p), "pressure": var_p / (var_m + var_p),
             "technology": 0.0}
    assert 0.05 < exact["planet"] < 0.95  # both groups matter: the check has something to find
    for f, want in exact.items():
        for idx in ("S1", "ST"):
            assert abs(r.loc[f, idx] - want) <= 2.5 * r.loc[f, f"{idx}_conf"] + 1e-3, (f, idx)


# --- the run end to end ------------------------------------------------------------------------


def test_paper_priors_only_the_measurements_vary(paper_run, tmp_path):
    """Every model parameter fixed: a planet 0.1% wide at 1 M_E is spacefaring in every draw,
    one at 20 M_E (ceiling about 11.6) in none, whatever the pressure in 0.1-10 bar."""
    study, out = paper_run
    t = load_run(out, "planets", "planets")
    main = t[t["design"] == 0]
    p = main.groupby("pl_name", observed=True)["spacefaring"].mean()
    assert p["Low"] == 1.0 and p["High"] == 0.0 and p["Earth"] == 1.0
    res = build_report(out, tmp_path / "rep", figures=False, n_jobs=1)
    assert not res["failures"]
    tab = pd.read_csv(tmp_path / "rep" / "tables" / "planets.csv").set_index("pl_name")
    assert tab.loc["Low", "p_spacefaring"] == 1.0 and tab.loc["High", "p_spacefaring"] == 0.0
    n = tab.loc["Low", "n"]
    z = stats.norm.ppf(0.975)
    assert math.isclose(tab.loc["Low", "p_spacefaring_low"], n / (n + z**2), rel_tol=1e-9)
    assert math.isclose(tab.loc["High", "p_spacefaring_high"], z**2 / (n + z**2), rel_tol=1e-9)
    assert tab.loc["High", "share_engines"] + tab.loc["High", "share_launch_mass"] + tab.loc[
        "High", "share_staging"] == 1.0
    sob = pd.read_csv(tmp_path / "rep" / "tables" / "planets_sobol.csv")
    low = sob[(sob["pl_name"] == "Low") & (sob["output"] == "log10_engine_demand")]
    assert set(low["factor"]) == {"planet", "pressure"}  # no technology: nothing sampled
    earth = sob[sob["pl_name"] == "Earth"]
    assert set(earth["factor"]) == {"pressure"} and (earth["ST"] == 1.0).all()
    assert earth["status"].str.contains("only one uncertain group").all()


def test_the_stored_rows_solve_the_drawn_planet(default_run):
    """Per row: g = G M / R^2 from the stored mass and radius used (measured, or R_E mu^beta),
    v_esc = sqrt(2 G M / R), spacefaring = feasible and the geophysical screen."""
    study, out = default_run
    t = load_run(out, "planets", "planets")
    m = t["planet_mass"].to_numpy() * EARTH_MASS
    r = t["planet_radius"].to_numpy() * EARTH_RADIUS
    np.testing.assert_allclose(t["surface_gravity"], G * m / r**2, rtol=1e-12)
    np.testing.assert_allclose(t["escape_velocity"], np.sqrt(2 * G * m / r), rtol=1e-12)
    model = ~t["radius_measured"]
    np.testing.assert_allclose(t.loc[model, "planet_radius"],
                               t.loc[model, "planet_mass"] ** t.loc[model, "mass_radius_exponent"],
                               rtol=1e-14)
    assert (t["spacefaring"] == (t["feasible"] & t["geophysics"])).all()
    # the composition screen, written out: at or below 1.07 M^(1/3.7) (Zeng et al. 2016)
    assert (t["rocky"] == (t["planet_radius"] <= 1.07 * t["planet_mass"] ** (1 / 3.7))).all()
    assert 0 < t["rocky"].sum() < len(t)  # both kinds of draw: the check has something to find
    assert list(t["pl_name"].cat.categories) == [p.name for p in study.planets.catalog]
    samples = load_samples(out, "planets")
    assert np.array_equal(samples["planet_mass"], t["planet_mass"])
    assert t["sample"].is_monotonic_increasing and t["sample"].iloc[-1] == len(t) - 1


def test_minimum_mass_draws_against_the_closed_form(default_run):
    """An exact m sin i = 2 M_E (no error): P(M < c) = sqrt(1 - (m/c)^2), within the binomial
    error of the run's draws."""
    _, out = default_run
    t = load_run(out, "planets", "planets")
    m = t.loc[(t["pl_name"] == "Exact RV e") & (t["design"] == 0), "planet_mass"].to_numpy()
    n = m.size
    for c in (2.1, 2.5, 4.0, 8.0):
        want = float(true_mass_cdf(c, 2.0))
        got = float(np.mean(m < c))
        assert abs(got - want) <= Z * math.sqrt(want * (1 - want) / n) + 1e-12, c


def test_bit_identical_for_one_and_two_jobs_and_resume(default_run, tmp_path):
    study, one = default_run
    two = tmp_path / "two"
    run_study(study, two, n_jobs=2, quiet=True)
    resumed = tmp_path / "resumed"

    class CrashAfter:
        def __init__(self, n):
            self.n, self.calls = n, 0

        def __call__(self, task):
            if self.calls >= self.n:
                raise RuntimeError("simulated crash")
            self.calls += 1
            return evaluate_chunk(task)

    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "evaluate_chunk", CrashAfter(2))
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_study(study, resumed, n_jobs=1, quiet=True)
    mp.undo()
    m = run_study(study, resumed, n_jobs=2, resume=True, quiet=True)
    assert m["sessions"][-1]["reused"] == 2 and m["status"] == "complete"
    ref = load_manifest(one)["runs"]["planets"]
    assert ref["n_chunks"] > 2
    for other in (two, resumed):
        rec = load_manifest(other)["runs"]["planets"]
        assert rec["samples_file"]["sha256"] == ref["samples_file"]["sha256"]
        for k, c in ref["chunks"].items():
            for table, f in c["files"].items():
                assert rec["chunks"][k]["files"][table]["sha256"] == f["sha256"], (k, table)
    pd.testing.assert_frame_equal(load_run(two, "planets", "planets"),
                                  load_run(one, "planets", "planets"), check_exact=True)


def test_resume_refuses_a_changed_catalog(default_run, tmp_path):
    study, _ = default_run
    base = tmp_path / "s"
    shutil.copytree(study.path.parent, base)
    path = base / "study.toml"
    out = tmp_path / "out"
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "evaluate_chunk", lambda task: (_ for _ in ()).throw(
        RuntimeError("simulated crash")))
    with pytest.raises(RuntimeError):
        run_study(load_study(path), out, quiet=True)
    mp.undo()
    m = load_manifest(out)
    assert m["catalog"]["sha256"] == load_study(path).planets.catalog.sha256
    (base / "cat.csv").write_text(CATALOG.replace("1.20,0.10", "1.25,0.10"))
    with pytest.raises(SfuqError, match=r"cat\.csv: the catalog file changed"):
        run_study(load_study(path), out, resume=True, quiet=True)


def test_a_qmc_sampler_takes_its_error_bars_from_replicates(tmp_path):
    """sampler = "sobol": 8 independent scramblings per planet by default; the standard error
    of P(spacefaring) is the spread of the 8 replicate proportions / sqrt(8), the interval a
    Student-t one, and the iid binomial error and Wilson interval stay in their own columns."""
    from sfuq.stats.intervals import binomial_proportion, replicate_interval

    body = DEFAULT_BODY.replace('sampler = "mc"', 'sampler = "sobol"').replace(
        "samples = 256", "samples = 128")
    study = load_study(_study(tmp_path / "s", body))
    assert study.planets.n_replicates == 8
    out = tmp_path / "out"
    run_study(study, out, quiet=True)
    info = load_manifest(out)["runs"]["planets"]
    assert info["replicates"] == 8 and info["iid"] is False
    a = for_run("planets")[0]
    parts = [unprefixed(a.name, x) for x in iter_reductions(out, "planets")]
    t = a.planets_table(a.merge(iter(parts), info), info).set_index("pl_name")
    points = load_run(out, "planets", "planets")
    for rec in info["planets"]:
        start = rec["rows"][0]
        g = points[(points["pl_index"] == rec["index"]) & (points["design"] == 0)]
        r = (g["sample"] - start) // 16
        sf = g["spacefaring"] & g["rocky"]  # composition = "rocky"
        per = sf.groupby(r).mean().to_numpy()
        assert per.size == 8
        se, lo, hi = replicate_interval(per, 0.95)
        row = t.loc[rec["name"]]
        assert row["p_spacefaring_low"] < row["p_spacefaring_high"]  # never zero width
        if se > 0:  # the replicates' spread
            assert math.isclose(row["p_spacefaring_se"], se, rel_tol=1e-12, abs_tol=1e-15)
            assert math.isclose(row["p_spacefaring_low"], max(0.0, lo), abs_tol=1e-12)
            assert math.isclose(row["p_spacefaring_high"], min(1.0, hi), abs_tol=1e-12)
        else:  # every replicate agrees: the pooled count's Wilson limits
            pooled = binomial_proportion(sf.sum(), len(g))
            assert math.isclose(row["p_spacefaring_low"], float(pooled["low"]), rel_tol=1e-12)
            assert math.isclose(row["p_spacefaring_high"], float(pooled["high"]),
                                rel_tol=1e-12)
        per_rocky = g["rocky"].groupby(r).mean().to_numpy()
        se_r, lo_r, _ = replicate_interval(per_rocky, 0.95)
        if se_r > 0:  # the replicates' spread (probability_interval), else Wilson's
            assert math.isclose(row["p_rocky_se"], se_r, rel_tol=1e-12)
            assert math.isclose(row["p_rocky_low"], max(0.0, lo_r), abs_tol=1e-12)
        bp = binomial_proportion(sf.sum(), len(g))
        assert math.isclose(row["p_spacefaring_wilson_low"], float(bp["low"]), rel_tol=1e-12)
    assert t["p_spacefaring_se"].gt(0).any()  # a real spread somewhere (Big d)
    # and somewhere every replicate agrees, so the Wilson branch above was exercised too
    assert (t["p_spacefaring"].isin([0.0, 1.0])).any()
    res = build_report(out, tmp_path / "rep", figures=False, n_jobs=1)
    assert not res["failures"]
    assert "Student-t intervals from the spread of the estimates across 8" in (
        res["markdown"].read_text())


# --- the reduction -----------------------------------------------------------------------------


def test_integer_pairs_sum_and_give_exact_quantiles_for_any_size():
    from sfuq.analyses.planets import pair_quantiles, sum_pairs

    rng = np.random.default_rng(4)
    g = rng.integers(0, 4, 3000)
    v = rng.integers(0, 40, 3000) * np.where(rng.random(3000) < 0.05, 10**17, 1)
    parts = [sum_pairs(g[i::3], v[i::3], np.ones(1000, dtype=np.int64)) for i in range(3)]
    a = sum_pairs(*(np.concatenate([p[j] for p in parts]) for j in range(3)))
    b = sum_pairs(*(np.concatenate([p[j] for p in parts[::-1]]) for j in range(3)))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    probs = [0.0, 0.05, 0.5, 0.95, 1.0]
    q = pair_quantiles(*a, 5, probs)
    for i in range(4):
        assert np.array_equal(q[i], np.quantile(v[g == i], probs)), i
    assert np.isnan(q[4]).all()  # an empty group


def _exact_table(points: pd.DataFrame) -> pd.DataFrame:
    """The per-planet statistics computed plainly from the stored points."""
    main = points[points["design"] == 0]
    rows = []
    for k, g in main.groupby("pl_index", sort=True):
        veh = g[g["binding"].astype(str) != "staging"]
        sf = g["spacefaring"] & g["rocky"]
        row = {"pl_index": k, "n": len(g), "p_spacefaring": sf.mean(),
               "p_rocky": g["rocky"].mean(), "p_spacefaring_any": g["spacefaring"].mean(),
               "p_feasible": g["feasible"].mean(), "p_geophysics": g["geophysics"].mean(),
               "n_vehicle": len(veh)}
        for b in ("none", "engines", "launch_mass", "staging"):
            row[f"share_{b}"] = float(((g["binding"].astype(str) == b) & g["rocky"]).mean())
        row["share_composition"] = float((~g["rocky"]).mean())
        for q in (5, 50, 95):
            row[f"launch_mass_t_q{q:02d}"] = np.quantile(veh["launch_mass"] / 1000.0, q / 100)
            row[f"engines_q{q:02d}"] = np.quantile(veh["engines"], q / 100)
            row[f"planet_mass_q{q:02d}"] = np.quantile(g["planet_mass"], q / 100)
            row[f"planet_radius_q{q:02d}"] = np.quantile(g["planet_radius"], q / 100)
        rows.append(row)
    return pd.DataFrame(rows)


def test_reduction_against_the_stored_points_and_in_another_order(default_run):
    _, out = default_run
    a = for_run("planets")[0]
    info = load_manifest(out)["runs"]["planets"]
    parts = [unprefixed(a.name, x) for x in iter_reductions(out, "planets")]
    assert len(parts) > 2
    got = a.planets_table(a.merge(iter(parts), info), info)
    rev_state = a.merge(iter(parts[::-1]), info)
    pd.testing.assert_frame_equal(a.planets_table(rev_state, info), got)
    assert list(got.columns[:2]) == list(FIRST_COLUMNS)
    points = load_run(out, "planets", "planets")
    exact = _exact_table(points)
    for col in ("n", "n_vehicle", "p_spacefaring", "p_feasible", "p_geophysics",
                "p_rocky", "p_spacefaring_any", "share_composition",
                "share_none", "share_engines", "share_launch_mass", "share_staging",
                "engines_q05", "engines_q50", "engines_q95"):
        assert np.array_equal(got[col].to_numpy(dtype=float), exact[col].to_numpy(dtype=float)), col
    for col, alpha in (("launch_mass_t", ALPHA_LAUNCH_MASS), ("planet_mass", ALPHA_PLANET),
                       ("planet_radius", ALPHA_PLANET)):
        for q in ("q05", "q50", "q95"):
            e, g = exact[f"{col}_{q}"].to_numpy(), got[f"{col}_{q}"].to_numpy()
            assert np.all(np.abs(g - e) <= alpha * e * (1 + 1e-12)), (col, q)
    assert got.set_index("pl_name").loc["Earth", "planet_mass_q50"] == 1.0  # exact, no error
    assert 0.0 < got.set_index("pl_name").loc["Big d", "p_spacefaring"] < 1.0  # a real spread
    # the Sobol' rows: every design row's output, in design order
    state = a.merge(iter(parts[::-1]), info)
    design = points[points["design"] == 1]
    assert np.array_equal(state["sobol"]["sample"], design["sample"].to_numpy())
    assert np.array_equal(state["sobol"]["value"], design["engine_demand"].to_numpy())
    # the Sobol' indicator is the composition-aware verdict (composition = "rocky")
    assert np.array_equal(state["sobol"]["spacefaring"],
                          (design["spacefaring"] & design["rocky"]).to_numpy())
    # a report computed from the points (no reduction files) gives the same tables
    assert isinstance(a, Planets)


def test_report_from_points_equals_report_from_reductions(default_run, tmp_path,
                                                         without_reductions):
    _, out = default_run
    ra = build_report(out, tmp_path / "a", figures=False, n_jobs=1)
    legacy = without_reductions(out, tmp_path / "legacy")
    rb = build_report(legacy, tmp_path / "b", figures=False, n_jobs=2)
    assert not ra["failures"] and not rb["failures"]
    for name in ("planets.csv", "planets_sobol.csv", "planets_skipped.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "a" / "tables" / name),
                                      pd.read_csv(tmp_path / "b" / "tables" / name), obj=name)


# --- the report --------------------------------------------------------------------------------


def test_report_section_tables_figures_and_summary(default_run):
    study, out = default_run
    res = build_report(out, n_jobs=2)
    assert not res["failures"]
    t = pd.read_csv(out / "tables" / "planets.csv")
    assert list(t.columns[:2]) == ["pl_name", "p_spacefaring"]
    assert list(t["pl_name"]) == [p.name for p in study.planets.catalog]
    row = t.set_index("pl_name").loc["RV c"]
    assert row["mass_provenance"] == "Msini" and row["minimum_mass"]
    assert row["radius_source"] == "relation"
    assert t.set_index("pl_name").loc["Big d", "flags"] == "large_radius"
    assert bool(t.set_index("pl_name").loc["Big d", "volatile_rich"])
    skipped = pd.read_csv(out / "tables" / "planets_skipped.csv")
    assert list(skipped["name"]) == ["Nomass f"] and "no mass" in skipped["reason"].iloc[0]
    sob = pd.read_csv(out / "tables" / "planets_sobol.csv")
    assert set(sob["output"]) == {"log10_engine_demand", "spacefaring"}
    big = sob[(sob["pl_name"] == "Big d") & (sob["output"] == "log10_engine_demand")]
    assert set(big["factor"]) == {"planet", "pressure", "technology"}
    assert (big["status"] == "analysed").all() and big["ST"].notna().all()
    for name in ("planets_map", "planets_forest", "planets_sobol", "planets_mass_radius"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000, name
    md = res["markdown"].read_text()
    summary = md.split("## Summary")[1].split("## Study settings")[0]
    assert "Known planets (5 of catalog `cat.csv`" in summary  # a main finding
    # the section opens with every summary sentence of the planets
    lead = md.split("## Known planets (run `planets`)")[1].strip().split("\n\n")[0]
    assert "Known planets (5 of catalog `cat.csv`" in lead and "Nomass f" in lead
    assert "Composition screen `rocky` (radius rule `relation`)" in lead
    assert "The probability-of-spacefaring map of the study's `map` run (above)" in md
    assert "The catalog on a mass-radius diagram" in md


def test_no_planets_figure_is_cut_by_its_edges(default_run, tmp_path, report_figures_inside):
    _, out = default_run
    drawn = report_figures_inside(out, tmp_path / "rep", n_boot=20)
    assert {"planets_map.png", "planets_forest.png", "planets_sobol.png",
            "planets_mass_radius.png"} <= set(drawn)


def test_reductions_only_run_gives_the_same_tables(default_run, tmp_path):
    study, out = default_run
    text = study.path.read_text().replace('samples = 256\n', 'samples = 256\nkeep_points = false\n')
    path = study.path.parent / "only.toml"
    path.write_text(text)
    only = tmp_path / "only"
    run_study(load_study(path), only, quiet=True)
    assert not list(only.glob("runs/planets/chunk-*.parquet"))
    build_report(only, figures=False, n_jobs=1)
    build_report(out, tmp_path / "full", figures=False, n_jobs=1)
    for name in ("planets.csv", "planets_sobol.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(only / "tables" / name),
                                      pd.read_csv(tmp_path / "full" / "tables" / name))


def test_shipped_planets_study(tmp_path):
    """studies/planets.toml runs planets/known.csv under the default priors; here with few
    samples, reported without figures."""
    study = load_study(ROOT / "studies" / "planets.toml")
    assert study.planets.catalog_file.endswith("planets/known.csv")
    assert study.priors_path == (ROOT / "priors" / "default.toml").resolve()
    assert len(study.planets.catalog) >= 15
    small = study.with_samples(32)
    run_study(small, tmp_path / "out", quiet=True)
    res = build_report(tmp_path / "out", figures=False, n_jobs=1)
    assert not res["failures"]
    t = pd.read_csv(tmp_path / "out" / "tables" / "planets.csv").set_index("pl_name")
    assert t.loc["Earth", "p_spacefaring"] == 1.0
    assert "Kepler-186 f" in pd.read_csv(tmp_path / "out" / "tables" /
                                          "planets_skipped.csv")["name"].tolist()


def test_draws_without_a_vehicle_are_missing_and_report_the_same_from_points(
        tmp_path, without_reductions):
    """At most three stages: no vehicle lifts off from 20 Earth masses. The stored rows of
    `High` have no stage or engine count (NA, as Solution.to_frame gives them), the engine
    count the Sobol' designs analyse is +inf there (then the cap), and a report from the
    points equals the one from the reductions."""
    path = _study(tmp_path / "study", """\
        [planets]
        catalog = "cat.csv"
        samples = 64
        sobol = {samples = 16, output = "engines", log10 = false, cap = 1.0e4}
        [execution]
        chunk_size = 100
        """, catalog=PAPER_CATALOG)
    out = tmp_path / "out"
    run_study(load_study(path, {"max_stages": 3}), out, n_jobs=1, quiet=True)
    t = load_run(out, "planets", "planets")
    high = (t["pl_name"] == "High").to_numpy()
    assert high.any() and (t.loc[high, "binding"] == "staging").all()
    assert t.loc[~high, "stages"].notna().all()
    for name in ("stages", "engines", "delta_v", "drag_loss", "mission_reliability"):
        np.testing.assert_array_equal(t[name].isna(), high, err_msg=name)
    assert t["stages"].dtype == "Int64" and t["engines"].dtype == "Int64"
    ra = build_report(out, tmp_path / "a", figures=False, n_jobs=1)
    legacy = without_reductions(out, tmp_path / "legacy")
    rb = build_report(legacy, tmp_path / "b", figures=False, n_jobs=1)
    assert not ra["failures"] and not rb["failures"]
    for name in ("planets.csv", "planets_sobol.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "a" / "tables" / name),
                                      pd.read_csv(tmp_path / "b" / "tables" / name), obj=name)
    tab = pd.read_csv(tmp_path / "a" / "tables" / "planets.csv").set_index("pl_name")
    assert tab.loc["High", "share_staging"] == 1.0 and tab.loc["Low", "share_staging"] == 0.0
    sob = pd.read_csv(tmp_path / "a" / "tables" / "planets_sobol.csv")
    high_sob = sob[(sob["pl_name"] == "High") & (sob["output"] == "engines")]
    assert len(high_sob) and high_sob["status"].str.startswith("constant").all()  # all capped


def test_the_planets_map_legend_covers_no_planet():
    """The legend of the planets' rows sits in rows of its own above them: no planet's marker
    lies inside its box, whichever planet is lightest (the top row, at the left edge)."""
    from sfuq.analyses.planets import plot_planets_map

    k = 12
    m = np.geomspace(0.1, 12.0, k)
    planets = pd.DataFrame({
        "pl_name": [f"P{i}" for i in range(k)], "p_spacefaring": np.linspace(1, 0, k),
        "planet_mass_q05": m / 1.05, "planet_mass_q50": m, "planet_mass_q95": m * 1.05,
        "p_rocky": 1.0, "minimum_mass": False, "mass_provenance": "Mass",
    })
    fig = plot_planets_map(planets)
    fig.canvas.draw()
    ax = fig.axes[0]
    box = ax.get_legend().get_window_extent()
    points = np.vstack([c.get_offsets() for c in ax.collections])
    assert len(points) == k
    inside = [box.contains(*ax.transData.transform(p)) for p in points]
    assert not any(inside), f"the legend covers planets {np.flatnonzero(inside)}"
