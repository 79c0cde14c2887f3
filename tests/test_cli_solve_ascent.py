"""``sfuq solve --ascent integrated``: the integrated losses beside the budget's."""

from __future__ import annotations

import json
import re

import pytest

from sfuq.ascent import ASCENT_MODELS, solve_integrated
from sfuq.cli import main
from sfuq.commands.solve_command import ASCENT_CHOICES
from sfuq.model import Params, solve


def run(capsys, *argv):
    status = main(["solve", *argv])
    out, err = capsys.readouterr()
    return status, out, err


def row(out, label):
    m = re.search(rf"^  {re.escape(label)}\s+(\S+)\s+(\S+)$", out, re.M)
    assert m, f"no row {label!r} in\n{out}"
    return m.group(1), m.group(2)


def test_choices_are_the_models():
    assert ASCENT_CHOICES == ASCENT_MODELS


def test_integrated_losses_printed_beside_the_budget(capsys):
    status, out, err = run(capsys, "--mass", "1", "--pressure", "1", "--ascent", "integrated")
    assert status == 0 and err == ""
    budget = solve(1.0, 1.0)
    flown = solve_integrated(1.0, 1.0)
    grav = row(out, "gravity loss")
    drag = row(out, "drag loss")
    assert float(grav[0]) == pytest.approx(float(budget.gravity_loss) / 1e3, abs=5e-4)
    assert float(grav[1]) == pytest.approx(float(flown.gravity_loss) / 1e3, abs=5e-4)
    assert float(drag[0]) == pytest.approx(float(budget.drag_loss) / 1e3, abs=5e-4)
    assert float(drag[1]) == pytest.approx(float(flown.drag_loss) / 1e3, abs=5e-4)
    assert row(out, "steering loss")[0] == "n/a"
    assert float(row(out, "total delta-v")[1]) == pytest.approx(float(flown.delta_v) / 1e3,
                                                                 abs=5e-4)


def test_without_the_option_nothing_is_flown(capsys):
    status, out, _ = run(capsys, "--mass", "1", "--pressure", "1")
    assert status == 0 and "integrated" not in out


def test_no_drag_high_thrust_losses_below_300_m_s(capsys):
    status, out, _ = run(capsys, "--mass", "1", "--pressure", "1", "--ascent", "integrated",
                         "--set", "drag_coefficient=0", "thrust_to_weight=50", "--json")
    assert status == 0
    i = json.loads(out)["integrated"]
    losses = i["gravity_loss_kms"] + i["drag_loss_kms"] + i["steering_loss_kms"]
    assert 0.0 < losses < 0.3
    assert i["drag_loss_kms"] == 0.0
    assert i["delta_v_kms"] == pytest.approx(i["escape_velocity_kms"] + losses, abs=1e-4)
    s = solve_integrated(1.0, 1.0, Params(drag_coefficient=0.0, thrust_to_weight=50.0))
    assert i["gravity_loss_kms"] == pytest.approx(float(s.gravity_loss) / 1e3, rel=1e-12)


def test_not_with_priors(capsys):
    status, _, err = run(capsys, "--mass", "1", "--priors", "priors/default.toml", "--ascent",
                         "integrated")
    assert status == 2 and "--ascent integrated" in err and "Traceback" not in err
