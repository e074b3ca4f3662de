"""Shared fixtures: scenarios, models, and the location of the shared SubT data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ctaf.capability.model import CapabilityModel
from ctaf.capability.prior import PriorTable
from ctaf.mission.model import MissionModel
from ctaf.world.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


def _subt_data() -> Path:
    """The shared SubT worlds: $CTAF_SUBT_DATA, else ../shared next to the repo, else /work/shared."""
    if os.environ.get("CTAF_SUBT_DATA"):
        return Path(os.environ["CTAF_SUBT_DATA"])
    for candidate in (REPO.parent / "shared" / "data" / "subt", Path("/work/shared/data/subt")):
        if candidate.is_dir():
            return candidate
    return REPO.parent / "shared" / "data" / "subt"


SUBT_DATA = _subt_data()


def require(path: Path, what: str = "SubT data") -> Path:
    """``path``, or a failure (never a skip) when shared data the tests read is missing."""
    if not path.exists():
        pytest.fail(f"{what} not found at {path} (set CTAF_SUBT_DATA)", pytrace=False)
    return path


@pytest.fixture
def subt_worlds() -> Path:
    """The SubT worlds folder; a test that uses it fails when the data is missing."""
    return require(SUBT_DATA / "worlds")


@pytest.fixture(scope="session")
def urban():
    return load_scenario("urban")


@pytest.fixture(scope="session")
def prior_model():
    return CapabilityModel(PriorTable())


@pytest.fixture(scope="session")
def urban_model(urban, prior_model):
    return MissionModel(urban, prior_model)


def write_toml(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


MINIMAL = '''
format = "ctaf-scenario/1"
name = "line"
[mission]
time_limit_s = 2000.0
search_time_s = 60.0
[base]
sector = "a"
[comms]
range_m = 25.0
[[sectors]]
id = "a"
position_m = [0.0, 0.0, 0.0]
terrain = "tunnel"
extent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]
[[sectors]]
id = "b"
position_m = [15.0, 0.0, 0.0]
terrain = "tunnel"
extent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]
artifacts = 1
[[sectors]]
id = "c"
position_m = [30.0, 0.0, 0.0]
terrain = "tunnel"
extent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]
artifacts = 2
[[passages]]
between = ["a", "b"]
[[passages]]
between = ["b", "c"]
[[robots]]
id = "w1"
type = "wheeled"
'''


# MINIMAL's line a-b-c extended by an empty sector d past c (out of radio range)
SECTOR_D = '''
[[sectors]]
id = "d"
position_m = [45.0, 0.0, 0.0]
terrain = "tunnel"
extent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]
[[passages]]
between = ["c", "d"]
'''


@pytest.fixture(scope="session")
def urban_model_factory(urban, prior_model):
    """Urban models with a given supervisor capacity (cached)."""
    from dataclasses import replace
    cache = {}

    def make(capacity: int) -> MissionModel:
        if capacity not in cache:
            cache[capacity] = MissionModel(replace(urban, supervisor_capacity=capacity),
                                           prior_model)
        return cache[capacity]
    return make


def step_until_idle(model: MissionModel, state, joint, robot: int, rng):
    """MDP steps with ``joint`` until ``robot``'s action is over: (state, reward, seconds).

    One step is one decision epoch (the next robot to be free), so an action longer
    than a teammate's takes several steps; the teammates repeat their action.
    """
    start, total = state.time_s, 0.0
    state, reward, _ = model.step(state, joint, rng)
    total += reward
    while state.tasks[robot] is not None and not model.is_terminal(state):
        state, reward, _ = model.step(state, joint, rng)
        total += reward
    return state, total, state.time_s - start
