"""Shift and spread, plausible ranges, censoring said first, the findings and the HTML tables.

The ceiling's shift (the paper's values against the priors' medians) is checked against the
model's ceiling search called directly; the share of sampled ceilings below the paper's ceiling
against the stored ceilings; plausibility warnings against the table of ranges in
:mod:`sfuq.params`, on the command line, in the manifest and at the top of the report.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses.spread import quantile_text, shift_table, spread_sentence
from sfuq.cli import main
from sfuq.envelope import ceiling
from sfuq.errors import DomainError, InputFileError
from sfuq.params import INPUTS, NOMINAL, PARAMETERS, Params, plausibility_warning
from sfuq.plausibility import config_warnings, prior_warnings
from sfuq.priors import load_priors, parse_overrides
from sfuq.report import _html_table, build_report
from sfuq.results import load_run
from sfuq.runner import run_study
from sfuq.scenario import paper_columns, paper_quantile
from sfuq.storage import validate_manifest
from sfuq.study import load_study

PRIORS = "priors/default.toml"


# --- priors: the paper's value and its quantile ---------------------------------------------


def test_priors_table_gives_the_paper_value_and_its_quantile_under_the_prior():
    priors = load_priors(PRIORS)
    t = paper_columns(pd.DataFrame(priors.table()), priors).set_index("parameter")
    assert list(t.columns[-3:]) == ["paper", "paper_quantile", "source"]
    for name in priors.sampled:
        assert t.loc[name, "paper"] == PARAMETERS[name].nominal
    # uniform priors: the CDF is (x - low) / (high - low)
    assert t.loc["isp_lower", "paper_quantile"] == pytest.approx((350 - 300) / 60, abs=1e-12)
    assert t.loc["pump_pressure_rise", "paper_quantile"] == pytest.approx(30 / 130, abs=1e-12)
    assert t.loc["structural_fraction", "paper_quantile"] == pytest.approx(0.5, abs=1e-12)


def test_paper_quantile_of_a_fixed_prior_is_undefined_and_bisection_matches_the_cdf():
    priors = load_priors(PRIORS, parse_overrides(["isp_upper=445"]))
    assert math.isnan(paper_quantile(priors.priors["isp_upper"], 450.0))
    p = priors.priors["isp_lower"]

    class NoCdf:  # a prior whose family gives only the inverse CDF
        fixed = False
        frozen = None

        @staticmethod
        def ppf(u):
            return p.ppf(u)

    assert paper_quantile(NoCdf, 350.0) == pytest.approx(p.frozen.cdf(350.0), abs=1e-12)


# --- the ceiling at the paper's values and at the priors' medians ---------------------------


def test_shift_table_moves_one_parameter_at_a_time_to_the_priors_medians():
    priors = load_priors(PRIORS)
    t = shift_table(priors, [1.0, 10.0], {"staging": "reliability"})
    med = {n: float(p.quantile(np.array([0.5]))[0]) for n, p in priors.priors.items()}
    moved = [n for n in priors.priors if med[n] != PARAMETERS[n].nominal]
    for p, g in t.groupby("surface_pressure"):
        assert list(g["parameter"]) == ["", *moved]
        assert g["ceiling_after_moves"].iloc[0] == ceiling(p).mass  # the paper's values
        # the last row: every parameter at its prior median
        at_medians = ceiling(p, Params(**{n: med[n] for n in moved})).mass
        assert g["ceiling_after_moves"].iloc[-1] == at_medians
        for r in g.iloc[1:].itertuples():
            assert r.ceiling_moved_alone == ceiling(p, NOMINAL.replace(
                **{r.parameter: r.prior_median})).mass
        # the steps add up to the whole shift
        assert g["change"].sum() == pytest.approx(at_medians - ceiling(p).mass, abs=1e-9)
    one = t[t["surface_pressure"] == 1.0]
    assert one["ceiling_after_moves"].iloc[0] == pytest.approx(11.58, abs=0.01)  # module doc
    assert one["ceiling_after_moves"].iloc[-1] < 10.0  # the priors sit below the paper


# --- plausible ranges -----------------------------------------------------------------------


def test_every_parameter_and_the_pressure_have_a_plausible_range_inside_their_domain():
    for name, spec in INPUTS.items():
        if spec.plausible is None:
            assert spec.integer, name  # only the stage count is plausible wherever allowed
            continue
        lo, hi = spec.plausible
        assert lo < hi, name
        assert plausibility_warning(name, spec.nominal) is None, name
        inside = spec.contains(np.array([lo, hi]))
        assert inside.any(), name  # the range meets the domain


def test_a_value_outside_its_plausible_range_warns_with_the_likely_cause():
    w = plausibility_warning("pump_pressure_rise", 1e7, where="--set")
    assert w.startswith("pump_pressure_rise = 1e+07 bar (--set) is outside the plausible "
                        "range 1-1000 bar (pressure in Pa? the unit is bar")
    assert "\n" not in w
    w = plausibility_warning("isp_lower", 3400.0)
    assert "exhaust speed in m/s" in w
    assert plausibility_warning("surface_pressure", 0.0) is None  # an airless body
    assert plausibility_warning("surface_pressure", -1.0) is None  # the domain's error instead
    arr = plausibility_warning("surface_pressure", [1.0, 2e5, 3e5])
    assert "2 of 3 values" in arr and "200000, 300000 bar" in arr
    # outliers on both sides: each side listed, each with its own likely cause
    both = plausibility_warning("isp_lower", [5.0, 350.0, 3400.0, 4000.0], where="--set")
    assert both.startswith("isp_lower = 5 s below and 3400, 4000 s above (--set; 3 of 4 values)")
    assert "below: an exhaust speed in km/s?" in both and "above: an exhaust speed in m/s?" in both
    assert "\n" not in both
    axis = config_warnings({"frontier": {"parameter": "isp_lower", "values": [5.0, 350.0, 3400.0]}})
    assert len(axis) == 1 and "5 s below and 3400 s above" in axis[0], axis
    # the domain stays the hard limit
    with pytest.raises(DomainError, match="pump_pressure_rise"):
        Params(pump_pressure_rise=-1.0)
    assert Params(pump_pressure_rise=1e7).pump_pressure_rise == 1e7


def test_priors_and_study_pressures_outside_the_plausible_ranges_warn():
    assert prior_warnings(load_priors(PRIORS)) == []
    bad = load_priors(PRIORS, parse_overrides(["pump_pressure_rise.low=7e6",
                                              "pump_pressure_rise.high=2e7"]))
    (w,) = prior_warnings(bad)
    assert "pump_pressure_rise" in w and "1% and 99% points" in w and "Pa?" in w
    (w,) = prior_warnings(load_priors(PRIORS, parse_overrides(["pump_pressure_rise=1e7"])))
    assert "(--set pump_pressure_rise=1e+07)" in w
    runs = {"ceiling": {"pressures": [1.0, 101325.0]},
            "map": {"surface_pressure": {"start": 0.1, "stop": 1e5, "num": 3}},
            "sobol": {"points": [[1.0, 1.0], [4.0, 5e4]]},
            "planets": {"surface_pressure": {"dist": "loguniform", "low": 0.1, "high": 10.0}},
            "frontier": {"frontiers": [{"x": {"parameter": "isp_lower",
                                              "values": [250.0, 4000.0]}}]}}
    ws = config_warnings(runs)
    assert [w.split(" (")[1].split(";")[0] for w in ws] == [
        "study key ceiling.pressures", "study key map.surface_pressure",
        "study key sobol.points", "study key frontier.frontiers[0].x"]
    assert ws[0].startswith("surface_pressure = 101325 bar") and "Pa?" in ws[0]
    assert ws[3].startswith("isp_lower = 4000 s") and "m/s?" in ws[3]
    for study in ("default", "correlated", "planets", "smoke", "paper"):
        from sfuq.plausibility import study_warnings

        assert study_warnings(load_study(f"studies/{study}.toml")) == [], study


def test_solve_warns_about_a_pressure_in_pa(capsys):
    assert main(["solve", "--pressure", "101325"]) == 0
    out, err = capsys.readouterr()
    (line,) = err.strip().splitlines()
    assert line.startswith("sfuq: warning: surface_pressure = 101325 bar (--pressure)")
    assert "0-1000 bar" in line and "pressure in Pa? the unit is bar" in line
    assert "Planet 1 M_E" in out  # used as given
    assert main(["solve", "--set", "pump_pressure_rise=1e7", "--json"]) == 0
    out, err = capsys.readouterr()
    assert "pump_pressure_rise = 1e+07 bar (--set)" in err
    json.loads(out)  # stdout stays clean JSON
    assert main(["solve", "--mass", "2"]) == 0
    assert capsys.readouterr().err == ""


def test_manifest_warnings_are_validated():
    m = {"format": 0, "kind": "sfuq-study-results", "status": "complete", "runs": {}}
    from sfuq.storage import MANIFEST_FORMAT

    m["format"] = MANIFEST_FORMAT
    validate_manifest(dict(m, warnings=["a value"]), "manifest.json")
    for bad in ("one string", [1.0], {"a": 1}):
        with pytest.raises(InputFileError, match="warnings"):
            validate_manifest(dict(m, warnings=bad), "manifest.json")


# --- censoring said first, quantiles at a bound ----------------------------------------------


def test_a_quantile_at_a_search_bound_is_written_as_a_bound():
    assert quantile_text(0.1, (0.1, 100.0)) == "at or below 0.1 Earth masses"
    assert quantile_text(math.inf, (0.1, 100.0)) == "at or above 100 Earth masses"
    assert quantile_text(9.1234, (0.1, 100.0)) == "9.12"
    row = {"surface_pressure": 1.0, "n": 100, "q05": 0.1, "q50": 0.1, "q95": 3.0,
           "std_uncensored": math.nan, "censored_share": 0.0, "censored_below_share": 0.97}
    text = spread_sentence(row, first=True, bounds=(0.1, 100.0))
    assert "at or below 0.1 Earth masses, at or below 0.1 Earth masses and 3.00" in text
    assert "0.100" not in text and "median" not in text
    row.update(q05=0.1, q50=0.1, q95=0.1, std_uncensored=0.0)  # every sample at the bound
    assert "degenerate" not in spread_sentence(row, first=True, bounds=(0.1, 100.0))


STUDY = """
name = "tiny"
priors = "{priors}"
seed = 7
staging = "reliability"

[ceiling]
sampler = "mc"
samples = 200
pressures = [1.0, 10.0]
"""


def _tiny(tmp_path, overrides=(), cli=None):
    from pathlib import Path

    path = tmp_path / "tiny.toml"
    path.write_text(STUDY.format(priors=Path(PRIORS).resolve()))
    out = tmp_path / "out"
    if cli is None:
        run_study(load_study(path, parse_overrides(list(overrides))), out, quiet=True)
    else:  # through the command line, whose stderr ``cli`` (capsys) captures
        sets = [a for o in overrides for a in ("--set", o)]
        assert main(["run", str(path), *sets, "--out", str(out), "--quiet"]) == 0
    res = build_report(out, figures=False, n_jobs=1, n_boot=50)
    return out, res["markdown"].read_text(), res["html"].read_text()


def _summary(md: str) -> str:
    return md.split("## Summary")[1].split("## Study settings")[0]


def test_report_places_the_paper_ceiling_among_the_sampled_ones(tmp_path):
    out, md, html = _tiny(tmp_path)
    c = load_run(out, "ceiling", "ceilings")
    paper = float(ceiling(1.0).mass)
    at1 = c[c["surface_pressure"] == 1.0]["ceiling"].to_numpy()
    share = float(np.mean(at1 < paper))  # exact: the same stored ceilings
    summary = _summary(md)
    assert (f"The paper's values give {paper:.4g} Earth masses, above {100 * share:.3g}% of "
            f"the sampled ceilings (their {share:.3g} quantile)") in summary
    assert "at the priors' medians is" in summary and "isp_lower" in summary
    assert summary.index("Main findings") < summary.index("between")
    priors = pd.read_csv(out / "tables" / "priors.csv").set_index("parameter")
    assert priors.loc["isp_lower", "paper"] == 350.0
    assert priors.loc["isp_lower", "paper_quantile"] == pytest.approx(5 / 6)
    shift = pd.read_csv(out / "tables" / "ceiling_shift.csv")
    assert sorted(shift["surface_pressure"].unique()) == [1.0, 10.0]
    assert "## Warnings" not in md  # a study inside every plausible range
    assert "Further results" not in md and "<details>" not in html  # no fold: in the sections
    # HTML: no literal backticks in headings; numbers right-aligned, text left-aligned
    heads = re.findall(r"<h(\d)>(.*?)</h\1>", html)
    assert heads and not any("`" in h for _, h in heads)
    assert "<h2>Spread of the ceiling (run <code>ceiling</code>)</h2>" in html
    assert "td.num,th.num{text-align:right" in html and "div.scroll{overflow-x:auto" in html
    assert "<td class='num'>350</td>" in html and "<td class='text'>isp_lower</td>" in html


def test_a_censored_run_says_so_first_and_never_gives_a_bound_as_a_value(tmp_path, capsys):
    out, md, _ = _tiny(tmp_path, ["pump_pressure_rise=1e7"], cli=capsys)  # Pa labelled bar
    manifest = json.loads((out / "manifest.json").read_text())
    (w,) = manifest["warnings"]
    assert "pump_pressure_rise = 1e+07 bar" in w and "Pa?" in w
    assert f"sfuq: warning: {w}\n" in capsys.readouterr().err  # also on stderr, one line
    head = md.split("## Summary")[0]
    assert "## Warnings" in head and w in head
    summary = _summary(md)
    c = load_run(out, "ceiling", "ceilings")
    assert (c["ceiling"] == 0.1).mean() > 0.01  # the premise: censored below
    first = summary.split("Main findings:")[1].strip().splitlines()[0]
    assert first.startswith("1. Censored ceilings: ")
    assert summary.index("Censored ceilings") < summary.index("quantiles")
    assert "at or below 0.1 Earth masses" in summary
    assert "median 0.1" not in summary and "0.100" not in summary


def test_html_table_aligns_numbers_right_and_text_left():
    df = pd.DataFrame({"name": ["a", "b"], "value": [1.5, math.nan], "ci": ["1 - 2", "3 - 4"],
                       "p": ["0.5 ± 0.1", "0.4 ± 0.1"]})
    h = _html_table(df)
    assert "<th class='text'>name</th><th class='num'>value</th><th class='num'>ci</th>" in h
    assert "<td class='num'>-</td>" in h and "<td class='num'>0.5 ± 0.1</td>" in h


def test_findings_link_their_figures_and_tables(tmp_path):
    from sfuq.report import Report

    rep = Report(tmp_path, figures=False)
    rep.figures["ceiling_ecdf"] = tmp_path / "figures" / "ceiling_ecdf.png"
    rep.tables["ceiling_spread"] = tmp_path / "tables" / "ceiling_spread.csv"
    rep.findings([("The ceiling lies between 6.8 and 12.2.",
                   ("ceiling_ecdf", "ceiling_spread", "not_drawn"))])
    md = rep.markdown()
    assert ("1. The ceiling lies between 6.8 and 12.2. ([Figure ceiling_ecdf]"
            "(figures/ceiling_ecdf.png); [Table ceiling_spread](tables/ceiling_spread.csv))") in md
    assert "not_drawn" not in md
    html = rep.html("t")
    assert ("<a href='#figure-ceiling_ecdf'>Figure ceiling_ecdf</a>; "
            "<a href='#table-ceiling_spread'>Table ceiling_spread</a>") in html
