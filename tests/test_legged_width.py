"""The legged body width (width_m): Aliengo variants, the override, the passage contrast."""

from __future__ import annotations

import collections
import tempfile
from pathlib import Path

import pytest
from conftest import MINIMAL, require, write_toml

from ctaf import cli
from ctaf.capability.model import DEFAULT_CAPABILITIES
from ctaf.physics import aliengo_width
from ctaf.physics.legged import ALIENGO, LeggedProxy
from ctaf.physics.parameters import ROBOT_PARAMETERS
from ctaf.physics.pb import pybullet_data

ALIENGO_URDF = str(Path(pybullet_data.getDataPath()) / "aliengo" / "aliengo.urdf")
WIDTH = ROBOT_PARAMETERS["legged"]["width_m"]


def test_reference_width_is_measured_from_the_aliengo_urdf():
    measured = aliengo_width.measured_width(ALIENGO_URDF)
    assert round(measured, 4) == aliengo_width.REFERENCE_WIDTH_M == WIDTH.default
    assert DEFAULT_CAPABILITIES["legged"]["width_m"] == WIDTH.default
    assert "width_m" not in LeggedProxy.default_capability   # the reference entries' keys


@pytest.mark.parametrize("width", WIDTH.levels)
def test_variant_has_the_width_asked_and_lives_in_the_temp_dir(width):
    path = aliengo_width.variant_urdf(width)
    assert Path(path).parent == Path(tempfile.gettempdir())
    assert aliengo_width.measured_width(path) == pytest.approx(width, abs=1e-6)
    body = aliengo_width.width_variant(ALIENGO, width)
    moved = {leg: abs(body.hip_xy[leg][1]) - abs(ALIENGO.hip_xy[leg][1]) for leg in body.hip_xy}
    assert all(v == pytest.approx((width - WIDTH.default) / 2) for v in moved.values())
    assert (body.link, body.lateral, body.joints) == (ALIENGO.link, ALIENGO.lateral, ALIENGO.joints)


def test_trunk_mass_grows_with_width():
    scales = [aliengo_width.trunk_mass_scale(w) for w in sorted((WIDTH.default, *WIDTH.levels))]
    assert aliengo_width.trunk_mass_scale(WIDTH.default) == 1.0
    assert scales == sorted(scales) and 0.7 < scales[0] < 1.0 < scales[-1] < 1.5


def _scenario(tmp_path, width: float) -> Path:
    text = MINIMAL.replace('[[passages]]\nbetween = ["a", "b"]\n',
                           '[[passages]]\nbetween = ["a", "b"]\n'
                           '[passages.hazard]\ntype = "passage"\nwidth_m = 0.45\n')
    text = text.replace('type = "wheeled"', 'type = "legged"')
    return write_toml(tmp_path, text + f"[robots.capability]\nwidth_m = {width}\n")


@pytest.mark.parametrize("width", [0.2, 0.5])
def test_width_outside_the_calibrated_range_exits_2(tmp_path, capsys, width):
    path = _scenario(tmp_path, width)
    assert cli.main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "width_m" in err[0]
    assert "outside the calibrated range [0.27, 0.42]" in err[0]


def _successes(hazard, params, capability, n, seed=11):
    from ctaf.physics.trial import run_trial
    return collections.Counter(run_trial("legged", hazard, params, seed, i,
                                         capability=capability)["outcome"]
                               for i in range(n))["success"]


@pytest.mark.slow
def test_a_wider_body_fails_a_passage_the_reference_passes():
    passage = {"height_m": 1.2, "width_m": 0.45}
    reference = _successes("passage", passage, None, 3)
    wide = _successes("passage", passage, {"width_m": 0.42}, 3)
    narrow = _successes("passage", {"height_m": 1.2, "width_m": 0.40}, {"width_m": 0.27}, 3)
    assert reference >= 2 and wide == 0 and narrow >= 2   # the reference fails 0.40 m (0/40)


@pytest.mark.slow
def test_the_reference_width_set_explicitly_is_the_reference_robot():
    from ctaf.physics.trial import run_trial
    passage = {"height_m": 1.2, "width_m": 0.5566}
    plain = run_trial("legged", "passage", passage, 5, 0)
    explicit = run_trial("legged", "passage", passage, 5, 0,
                         capability={"width_m": WIDTH.default})
    assert explicit == plain


@pytest.mark.slow
def test_verify_reproduces_a_shipped_width_entry():
    from ctaf.capability.calibration import CalibrationTable
    from ctaf.capability.defaults import DEFAULT_CALIBRATION
    from ctaf.physics import runner
    doc = CalibrationTable.load(require(DEFAULT_CALIBRATION, "the shipped calibration table")).doc
    pick = next(e for e in doc["entries"] if e.get("axis") == "width_m" and e["proxy"] == "legged"
                and e["hazard"] == "passage" and e["capability"]["width_m"] == 0.42
                and e["params"]["width_m"] == 0.45)
    rows = runner.verify({**doc, "entries": [pick]}, workers=1)
    assert [r["match"] for r in rows] == [True] and rows[0]["axis"] == {"width_m": 0.42}
