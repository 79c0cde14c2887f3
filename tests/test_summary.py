"""The report reads like a results section: three to five main findings lead the summary, each
with its numbers and the figure that shows it, and every summary sentence opens the section of
the analysis it belongs to (nothing folded away)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import sfuq.report as report
from sfuq.analyses import analyses
from sfuq.report import build_report
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]

STUDY = f"""
name = "small"
priors = "{ROOT / 'priors' / 'default.toml'}"
seed = 3
staging = "reliability"

[ceiling]
sampler = "mc"
samples = 400
pressures = [1.0, 10.0]

[sobol]
samples = 64

[[sobol.outputs]]
quantity = "ceiling"
surface_pressure = 1.0

[[sobol.outputs]]
quantity = "launch_mass"
planet_mass = 4.0
surface_pressure = 1.0
transform = "log10"

[map]
sampler = "mc"
samples = 16
planet_mass = {{start = 2.0, stop = 16.0, num = 6, spacing = "log"}}
surface_pressure = [1.0, 10.0]

[analyses]
delta_samples = 200
delta_resamples = 4
"""

# the level-2 heading of each built-in analysis's section in this study
HEADINGS = {"spread": "Spread of the ceiling (run `ceiling`)",
            "sobol": "Sobol' sensitivity indices (run `sobol`)",
            "map": "Probability-of-spacefaring maps (run `map`)",
            "boundaries": "Envelope boundaries (run `ceiling`)",
            "regional": "Regional sensitivity of the ceiling (run `ceiling`)"}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The small study's report (figures drawn: the findings link them) and the summary
    entries the report was built from."""
    tmp = tmp_path_factory.mktemp("summary")
    (tmp / "small.toml").write_text(STUDY)
    out = tmp / "out"
    run_study(load_study(tmp / "small.toml"), out, n_jobs=1, quiet=True)
    seen = {}
    real = report.main_findings

    def spy(summary):
        seen["summary"] = summary
        return real(summary)

    mp = pytest.MonkeyPatch()
    mp.setattr(report, "main_findings", spy)
    try:
        res = build_report(out, n_jobs=1, n_boot=40, num_resamples=20, dpi=40)
    finally:
        mp.undo()
    return res, seen["summary"]


def _sections(md: str) -> dict[str, str]:
    """Level-2 heading -> the text under it, up to the next level-2 heading."""
    parts = re.split(r"^## (.+)$", md, flags=re.M)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def test_the_summary_leads_with_three_to_five_findings_each_with_number_and_figure(built):
    res, _ = built
    md = res["markdown"].read_text()
    summary = _sections(md)["Summary"]
    items = re.findall(r"^(\d+)\. (.+)$", summary, flags=re.M)
    assert 3 <= len(items) <= 5
    assert [int(n) for n, _ in items] == list(range(1, len(items) + 1))
    for _, text in items:
        assert re.search(r"\d\.\d", text.split(" ([")[0]), text  # its number
        links = re.findall(r"\[Figure (\w+)\]\(figures/(\w+)\.png\)", text)
        assert links, f"no figure: {text}"
        for name, file in links:
            assert name == file and (res["figures"] / f"{file}.png").is_file()
    # nothing else in the summary: no bullets, no fold
    assert not re.search(r"^- ", summary, flags=re.M)
    assert "Further results" not in md
    html = res["html"].read_text()
    assert "<details>" not in html and html.count("<ol class='findings'><li>") == 1
    assert all(f"<a href='#figure-{n}'>" in html for _, t in items
               for n, _ in re.findall(r"\[Figure (\w+)\]\(figures/(\w+)\.png\)", t))


def test_every_summary_sentence_opens_its_own_section(built):
    """Each analysis's summary sentences (those the summary used to list) stand in the lead
    paragraph of its section, right under its heading, and in no other section."""
    res, summary = built
    md = res["markdown"].read_text()
    sections = _sections(md)
    found = 0
    for a in analyses():
        lines = a.summary_lines(summary)
        if not lines:
            continue
        assert a.name in HEADINGS, f"{a.name} has sentences but no section in this test"
        body = sections[HEADINGS[a.name]]
        lead = body.strip().split("\n\n")[0]
        for line in lines:
            assert line in lead, f"{a.name}: {line!r} not in the lead of its section"
            others = [h for h, b in sections.items()
                      if h not in (HEADINGS[a.name], "Summary") and line in b]
            assert not others, f"{line!r} also in {others}"
            found += 1
    assert found >= 8  # the premise: the study has sentences from every analysis above
    # the non-finite rules each analysis applied open its section too
    spread = sections[HEADINGS["spread"]].strip().split("\n\n")[0]
    assert "Non-finite rules applied: ceiling spread: a ceiling above the search bound" in spread
    sobol = sections[HEADINGS["sobol"]].strip().split("\n\n")[0]
    assert "Non-finite rules applied: " in sobol and "Sobol' design was censored" in sobol
