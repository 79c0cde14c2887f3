"""``sfuq solve --radius``: one measured planet under the known-planets rules (the composition
screen of the pure-silicate curve, the vehicle launched from the measured radius), with and
without priors, and its refused options."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sfuq.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, *argv):
    status = main(["solve", *argv])
    out, err = capsys.readouterr()
    return status, out, err


def silicate(m: float) -> float:
    """Zeng, Sasselov & Jacobsen (2016), CMF = 0: R = 1.07 M^(1/3.7), written out here."""
    return 1.07 * m ** (1 / 3.7)


def test_volatile_rich_planet_is_screened_out_and_any_keeps_the_vehicle(capsys):
    # GJ 1214 b (Cloutier et al. 2021): 8.17 M_E, 2.742 R_E, far above 1.888 R_E
    status, out, err = run(capsys, "--mass", "8.17", "--radius", "2.742", "--json")
    assert status == 0 and err == ""
    d = json.loads(out)
    assert d["silicate_radius"] == pytest.approx(silicate(8.17), rel=1e-12)
    assert not d["rocky"] and d["binding"] == "composition" and not d["spacefaring"]
    assert d["spacefaring_any"] and d["feasible"]
    status, out, _ = run(capsys, "--mass", "8.17", "--radius", "2.742", "--composition", "any")
    assert status == 0
    assert "rocky: no" in out and "Spacefaring (composition any): yes" in out


def test_earth_twin_is_rocky_and_spacefaring(capsys):
    status, out, _ = run(capsys, "--mass", "1", "--radius", "1")
    assert status == 0
    assert "rocky: yes" in out and "Binding constraint: none" in out
    assert "Spacefaring (composition rocky): yes" in out


def test_with_priors_closed_form_cases(capsys):
    """Paper priors (fixed parameters) at 1 bar: 10% above the curve with tight errors is never
    rocky (P = 0) but spacefaring under any composition; 10% below always rocky."""
    paper = str(ROOT / "priors" / "paper.toml")
    common = ("--mass", "4", "--mass-err", "0.001", "--radius-err", "0.001", "--priors", paper,
              "--samples", "512", "--json")
    status, out, _ = run(capsys, "--radius", f"{1.1 * silicate(4):.6f}", *common)
    assert status == 0
    d = json.loads(out)
    assert d["rocky"]["p"] == 0.0 and d["spacefaring"]["p"] == 0.0
    assert d["spacefaring_if_rocky"] is None and d["spacefaring_any"]["p"] == 1.0
    assert d["binding"]["composition"] == 1.0
    status, out, _ = run(capsys, "--radius", f"{0.9 * silicate(4):.6f}", *common)
    d = json.loads(out)
    assert d["rocky"]["p"] == 1.0 and d["spacefaring"]["p"] == 1.0
    status, out, _ = run(capsys, "--radius", f"{0.9 * silicate(4):.6f}", *common[:-1])
    assert "P(rocky)" in out and "P(spacefaring | rocky)" in out


@pytest.mark.parametrize("argv, words", [
    (("--mass", "1", "--mass-err", "0.1"), "give its --radius"),
    (("--mass", "8", "--radius", "2", "--radius-err", "0.1"), "need --priors"),
    (("--mass", "8", "--radius", "-2"), "--radius must be finite and > 0"),
    (("--mass", "8", "--radius", "2", "--mass-err", "-1", "--priors",
      str(ROOT / "priors" / "paper.toml")), "--mass-err must be finite and >= 0"),
    (("--mass", "8", "--radius", "2", "--all-stages"), "does not apply with --radius"),
    (("--mass", "8", "--radius", "2", "--sampler", "lhs", "--priors",
      str(ROOT / "priors" / "paper.toml")), "--sampler does not apply with --radius"),
    (("--mass", "8", "--radius", "2", "--replicates", "4", "--priors",
      str(ROOT / "priors" / "paper.toml")), "--replicates does not apply with --radius"),
    (("--mass", "8", "--radius", "2", "--sampler", "sobol", "--replicates", "8"),
     "--sampler and --replicates do not apply with --radius"),
])
def test_bad_options_are_one_line_errors(capsys, argv, words):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == ""
    assert words in err and err.count("\n") == 1


def test_radius_refuses_the_integrated_ascent_and_warns_of_a_pressure_in_pa(capsys):
    """--radius solves the measured planet under the budget model only (the integrated ascent
    is refused by name), and a pressure that looks like pascals gets its one warning line."""
    status, _, err = run(capsys, "--mass", "1", "--radius", "1", "--pressure", "1",
                         "--ascent", "integrated")
    assert status == 2 and "--ascent integrated" in err and "--radius" in err
    assert "Traceback" not in err
    _, _, err = run(capsys, "--mass", "1", "--radius", "1", "--pressure", "101325")
    warned = [x for x in err.splitlines() if "surface_pressure" in x]
    assert len(warned) == 1 and "bar" in warned[0], err
