"""Robot files: the user's own URDF driven by the built-in controllers (issue 23, part 3)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ctaf import cli
from ctaf.capability import calibration as cal
from ctaf.capability.defaults import DEFAULT_CALIBRATION, load_model
from ctaf.capability.model import Hazard, RobotCapability
from ctaf.errors import InputError
from ctaf.physics.robot_file import load_robot
from ctaf.physics.runner import verify

ROBOTS = Path(__file__).resolve().parents[1] / "calibration" / "robots"
A1, RACECAR = ROBOTS / "a1.toml", ROBOTS / "racecar.toml"


def test_a1_geometry_is_measured_from_its_urdf():
    a1 = load_robot(A1)
    assert a1.type == "legged"
    assert a1.capability["leg_length_m"] == pytest.approx(0.4)
    assert a1.capability["body_mass_kg"] == pytest.approx(4.713)
    assert a1.model.hip_xy["FR"] == pytest.approx((0.183, -0.047))
    assert a1.model.hip_xy["RL"] == pytest.approx((-0.183, 0.047))
    assert a1.model.lateral == pytest.approx(0.08505)
    assert a1.model.efforts[:3] == (20.0, 33.5, 33.5)     # hip (URDF), thigh, knee ([motors])
    assert a1.model.knee_limits[1] == pytest.approx(-0.9163, abs=1e-4)
    assert len(set(a1.model.joints)) == 12 and len(a1.model.toes) == 4


def test_without_motors_the_urdf_efforts_apply(tmp_path):
    text = A1_TEXT.replace("thigh_nm = 33.5\n", "").replace("calf_nm = 33.5\n", "")
    assert load_robot(_write(tmp_path, text)).model.efforts[:3] == (20.0, 55.0, 55.0)


def test_racecar_geometry_is_measured_from_its_urdf():
    car = load_robot(RACECAR)
    assert car.type == "wheeled"
    assert car.capability["wheel_radius_m"] == pytest.approx(0.05, abs=0.005)
    assert car.capability["width_m"] == pytest.approx(0.29, abs=0.01)
    assert car.capability["wheel_speed_rad_s"] == 20.0
    assert len(car.model.left) == len(car.model.right) == 2 and len(car.model.hold) == 2
    assert car.model.mass_link == 1      # chassis_inertia (4 kg), not the 0.1 kg chassis


def _write(tmp_path, text: str, name: str = "robot.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


RACECAR_TEXT = RACECAR.read_text()
A1_TEXT = A1.read_text()


@pytest.mark.parametrize("text,field,reason", [
    (RACECAR_TEXT.replace('"left_rear_wheel_joint"', '"left_back_wheel"'), "joints.left[1]",
     "no joint 'left_back_wheel'"),
    (RACECAR_TEXT.replace('right = [', 'wrong = ['), "joints.wrong", "unknown"),
    (RACECAR_TEXT.replace('type = "wheeled"', 'type = "flying"'), "type", "no controller"),
    (RACECAR_TEXT.replace('type = "wheeled"', 'type = "tracked"'), "type", "no controller"),
    (RACECAR_TEXT.replace('name = "racecar"\n', ''), "name", "missing"),
    (RACECAR_TEXT.replace('urdf = "pybullet_data:racecar/racecar.urdf"\n', ''), "urdf",
     "missing"),
    (RACECAR_TEXT.replace('racecar/racecar.urdf', 'racecar/nope.urdf'), "urdf", "no such file"),
    (RACECAR_TEXT.replace('wheel_torque_nm = 10.0', 'wheel_torque_nm = -1'),
     "parameters.wheel_torque_nm", "> 0"),
    (RACECAR_TEXT.replace('wheel_torque_nm = 10.0', 'wheel_radius_m = 0.3'),
     "parameters.wheel_radius_m", "measured from the URDF"),
    (RACECAR_TEXT.replace('wheel_torque_nm = 10.0', 'turbo = 2'), "parameters.turbo",
     "unknown wheeled parameter"),
    (RACECAR_TEXT.replace('left = ["left_front', 'left = ["right_front'), "joints.left[0]",
     "not on the left"),
    (A1_TEXT.replace('calf = "RL_lower_joint"', 'calf = "RL_knee"'), "joints.RL.calf",
     "no joint 'RL_knee'"),
    (A1_TEXT.replace('RL = {', 'XX = {'), "joints.XX", "unknown leg"),
    (A1_TEXT.replace('hip = "FR_hip_joint"', 'hip = "FR_hip_fixed"'), "joints.FR.hip",
     "not a revolute joint"),
    (A1_TEXT.replace('hip = "FR_hip_joint", thigh = "FR_upper_joint", ', ''),
     "joints.FR.hip", "missing"),
    (A1_TEXT.replace('thigh_m = 0.2', 'thigh_m = 0.25').replace('calf_m = 0.2', 'calf_m = 0.25'),
     "links.thigh_m", "the URDF's FR leg has 0.2000 m"),
    (A1_TEXT.replace('calf_m = 0.2', 'calf_m = 0.3'), "links.calf_m", "equal thigh and calf"),
    (A1_TEXT.replace('[links]', '[lengths]'), "lengths", "unknown field"),
    (A1_TEXT.replace('FR = { hip = "FR_hip_joint"', 'FR = { hip = "FL_hip_joint"')
     .replace('FL = { hip = "FL_hip_joint"', 'FL = { hip = "FR_hip_joint"'), "joints.FR.hip",
     "is not the FR corner"),
    (A1_TEXT.replace('thigh_nm = 33.5', 'knee_nm = 33.5'), "motors.knee_nm", "unknown"),
    (A1_TEXT.replace('thigh_nm = 33.5', 'thigh_nm = 0'), "motors.thigh_nm", "> 0"),
    (RACECAR_TEXT + '[motors]\nhip_nm = 3\n', "motors", "only a legged robot"),
    ('name = "x"\ntype = "legged"\nurdf = [1', "toml", "not valid TOML"),
])
def test_bad_robot_file_exits_2_with_one_line(tmp_path, capsys, text, field, reason):
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_robot(path)
    assert exc.value.field == field and reason in exc.value.reason
    assert cli.main(["calibrate", "--robot", str(path), "--out", str(tmp_path / "t.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}: {field}: ")
    assert not (tmp_path / "t.json").exists()


def test_a_urdf_pybullet_cannot_load_exits_2(tmp_path, capsys):
    (tmp_path / "broken.urdf").write_text("<robot name='b'><link name='a'><inertial>")
    path = _write(tmp_path, RACECAR_TEXT.replace("pybullet_data:racecar/racecar.urdf",
                                                 "broken.urdf"))
    assert cli.main(["calibrate", "--robot", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}: urdf: pybullet cannot load")


def test_missing_robot_file_and_flag_conflicts_exit_2(tmp_path, capsys):
    assert cli.main(["calibrate", "--robot", str(tmp_path / "none.toml")]) == 2
    assert capsys.readouterr().err.strip() == f"{tmp_path / 'none.toml'}: file: no such file (robot file)"
    assert cli.main(["calibrate", "--robot", str(RACECAR), "--proxies", "wheeled"]) == 2
    assert capsys.readouterr().err.strip().startswith("argument: --proxies: not with --robot")
    assert cli.main(["calibrate", "--base", "calibration/default.json"]) == 2
    assert capsys.readouterr().err.strip() == "argument: --base: only with --robot"
    assert cli.main(["calibrate", "--robot", str(RACECAR), "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert cli.main(["calibrate", "--robot", str(RACECAR), "--axis-trials", "5"]) == 2
    assert capsys.readouterr().err.startswith("argument: --axis-trials: not with --robot")


def _calibrate(tmp_path, robot: Path, hazards: str, levels: int, trials: int, *extra) -> dict:
    out = tmp_path / f"{robot.stem}.json"
    assert cli.main(["calibrate", "--robot", str(robot), "--hazards", hazards, "--levels",
                     str(levels), "--trials", str(trials), "--workers", "1", "--out", str(out),
                     *extra]) == 0
    return cal.load(out)


def _p(doc: dict, proxy: str, hazard: str, x: float, robot: str | None) -> tuple[int, int]:
    param = cal.FIT_PARAMETER[hazard]
    (e,) = [e for e in doc["entries"] if e["proxy"] == proxy and e["hazard"] == hazard
            and e.get("robot") == robot and e["params"][param] == pytest.approx(x)]
    return e["successes"], e["trials"]


@pytest.mark.slow
def test_racecar_calibrates_records_and_verifies(tmp_path, capsys):
    """The racecar, from its robot file: small wheels stop at low steps; narrow, it fits
    through a 0.40 m passage Husky cannot enter; the table keeps the other types."""
    doc = _calibrate(tmp_path, RACECAR, "stairs,passage", 2, 2, "--record",
                     str(tmp_path / "rec"))
    shipped = cal.load(DEFAULT_CALIBRATION)
    assert _p(doc, "wheeled", "stairs", 0.125, "racecar")[0] == 0
    assert _p(shipped, "wheeled", "passage", 0.4, None)[0] == 0          # Husky: 0.67 m wide
    assert _p(doc, "wheeled", "passage", 0.4, "racecar")[0] >= 1
    assert {e["proxy"] for e in doc["entries"] if "robot" not in e} == {"legged", "flying"}
    assert doc["provenance"]["robot"]["name"] == "racecar"
    assert sorted(p.name for p in (tmp_path / "rec").iterdir()) == [
        "racecar_passage.gif", "racecar_passage.json", "racecar_stairs.gif",
        "racecar_stairs.json"]
    own = dict(doc, entries=[e for e in doc["entries"] if e.get("robot") == "racecar"])
    assert all(r["match"] for r in verify(own, sample=2, workers=1))
    # A scenario takes the table through --calibration: its wheeled robots are racecars.
    narrow = Hazard.make("passage", width_m=0.4)
    wheeled = RobotCapability.make("wheeled")
    as_racecar = load_model(str(tmp_path / "racecar.json")).source
    assert as_racecar.physical_success(wheeled, narrow) > \
        load_model().source.physical_success(wheeled, narrow)
    assert cli.main(["simulate", "urban", "--policy", "naive", "--episodes", "2",
                     "--calibration", str(tmp_path / "racecar.json")]) == 0
    # A rerun resumes everything from the trial log.
    capsys.readouterr()
    _calibrate(tmp_path, RACECAR, "stairs,passage", 2, 2)
    assert capsys.readouterr().out.startswith("0 trials run, 12 resumed")


@pytest.mark.slow
def test_a1_calibrates_from_its_robot_file(tmp_path):
    """A1 through the Aliengo crawl: it walks a wide passage; every entry is its own."""
    doc = _calibrate(tmp_path, A1, "passage", 2, 2)
    own = [e for e in doc["entries"] if e.get("robot") == "a1"]
    assert len(own) == 2 and all(e["proxy"] == "legged" for e in own)
    assert all(e["capability"]["leg_length_m"] == pytest.approx(0.4) for e in own)
    assert _p(doc, "legged", "passage", 1.5, "a1")[0] >= 1
    table = cal.CalibrationTable(doc)
    assert ("legged", "passage") in table.fits and ("wheeled", "stairs") in table.fits
    assert json.loads(json.dumps(doc)) == doc
