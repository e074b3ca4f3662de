"""Terrain generators: determinism, geometry, levels, assets; no pybullet here."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ctaf.terrain import HAZARDS, LEVEL_SPECS, generate, level_values, levels, rubble, shaft, stairs
from ctaf.terrain.build import build_assets, obj_bytes

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("hazard", HAZARDS)
def test_deterministic_from_params_and_seed(hazard):
    params = levels(hazard, 3)[1]
    a, b = generate(hazard, params, 11), generate(hazard, params, 11)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert obj_bytes(a) == obj_bytes(b)
    assert a.course == b.course


def test_rubble_and_shaft_depend_on_seed():
    assert not np.array_equal(rubble(0.2, seed=1).vertices, rubble(0.2, seed=2).vertices)
    assert not np.array_equal(shaft(0.6, seed=1).vertices, shaft(0.6, seed=2).vertices)


def test_stairs_geometry():
    t = stairs(0.15, 0.30, 6)
    geo = t.course.geometry
    assert geo["tread_z"] == pytest.approx([0.15 * (i + 1) for i in range(6)])
    assert np.diff(geo["edges_x"]) == pytest.approx([0.30] * 5)
    assert t.mesh.bounds[1, 2] == pytest.approx(0.9)
    # Goal on the landing, above the top tread.
    assert t.course.goal_min[0] > geo["edges_x"][-1] + 0.3
    assert t.course.goal_min[2] == pytest.approx(0.9 - 0.1)
    assert not t.course.reached(t.course.start_xyz)


def test_rubble_heights_and_extent():
    for h in (0.05, 0.3):
        t = rubble(h, 0.3, seed=5)
        v = t.vertices
        assert v[:, 2].max() <= h + 1e-6
        assert v[:, 2].max() > 0.4 * h
        field = t.course.geometry["field_x"]
        above = v[v[:, 2] > 1e-6]
        assert above[:, 0].min() >= field[0] - 0.3 and above[:, 0].max() <= field[1] + 0.3
    dense, sparse = rubble(0.1, 0.6, seed=0), rubble(0.1, 0.2, seed=0)
    assert dense.course.geometry["count"] > sparse.course.geometry["count"]


def test_shaft_is_open_inside():
    w, rough = 0.6, 0.03
    t = shaft(w, 3.0, rough, seed=2)
    geo = t.course.geometry
    v = t.vertices
    inside = v[(v[:, 2] > geo["bottom_z"] + 0.11) & (v[:, 2] < geo["top_z"] - 0.11)]
    # Nothing but wall bumps intrudes more than the roughness into the shaft.
    inner = np.maximum(np.abs(inside[:, 0]), np.abs(inside[:, 1]))
    assert inner.min() >= w / 2 - rough - 1e-6
    assert t.course.goal_min[2] == pytest.approx(geo["top_z"])


def test_passage_width():
    t = generate("passage", {"width_m": 0.7, "height_m": 1.0}, 0)
    v = t.vertices
    x0, x1 = t.course.geometry["span_x"]
    mid = v[(v[:, 0] > x0 - 1e-6) & (v[:, 0] < x1 + 1e-6) & (v[:, 2] > -0.01)]
    assert np.abs(mid[:, 1]).min() == pytest.approx(0.35)


def test_levels_span_ranges_and_reference():
    assert 0.15 in level_values("stairs", 5)
    for hazard in HAZARDS:
        vals = level_values(hazard, 5)
        spec = LEVEL_SPECS[hazard]
        assert len(vals) >= 5
        assert vals[0] == pytest.approx(spec.lo) and vals[-1] == pytest.approx(spec.hi)
    assert level_values("stairs", 5)[0] == 0.05 and level_values("stairs", 5)[-1] == 0.25
    assert level_values("rubble", 5)[-1] == 0.30
    assert level_values("shaft", 5)[0] == 0.30 and level_values("shaft", 5)[-1] == 1.5
    assert levels("stairs", 5)[0]["run_m"] == 0.30 and levels("stairs", 5)[0]["steps"] == 6


def test_bad_params_rejected():
    with pytest.raises(ValueError):
        stairs(-0.1)
    with pytest.raises(ValueError):
        generate("lava", {}, 0)


def test_build_assets_manifest(tmp_path):
    m = build_assets(tmp_path, k=2, seed=3)
    data = json.loads((tmp_path / "manifest.json").read_text())
    assert data == json.loads(json.dumps(m))
    assert data["format"] == 1
    assert {it["hazard"] for it in data["meshes"]} == set(HAZARDS)
    for it in data["meshes"]:
        raw = (tmp_path / it["file"]).read_bytes()
        assert hashlib.sha256(raw).hexdigest() == it["sha256"]
        assert it["seed"] == 3 and it["params"]
    again = build_assets(tmp_path / "again", k=2, seed=3)
    assert [i["sha256"] for i in again["meshes"]] == [i["sha256"] for i in m["meshes"]]


def test_terrain_and_capability_do_not_import_pybullet():
    code = ("import sys, ctaf.terrain, ctaf.terrain.build, ctaf.capability.calibration, "
            "ctaf.capability.defaults, ctaf.capability.stats; "
            "assert 'pybullet' not in sys.modules, 'pybullet imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


def test_pybullet_imported_only_under_physics():
    offenders = []
    for path in (REPO / "ctaf").rglob("*.py"):
        if "physics" in path.relative_to(REPO / "ctaf").parts:
            continue
        text = path.read_text()
        if "import pybullet" in text or "from pybullet" in text:
            offenders.append(str(path))
    assert not offenders
