"""Write hazard meshes (OBJ) and a JSON manifest under terrain_assets/."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ctaf.terrain.generators import Terrain, generate
from ctaf.terrain.levels import HAZARDS, levels

MANIFEST_FORMAT = 1


def obj_bytes(terrain: Terrain) -> bytes:
    """The mesh as a compact, deterministic Wavefront OBJ."""
    lines = [f"# ctaf terrain {terrain.course.hazard} seed {terrain.seed}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in terrain.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in terrain.faces]
    return ("\n".join(lines) + "\n").encode()


def _name(hazard: str, params: dict[str, float], seed: int) -> str:
    tags = "_".join(f"{k}{v:g}" for k, v in sorted(params.items()))
    return f"{hazard}_{tags}_s{seed}".replace(".", "p")


def build_assets(out_dir: str | Path = "terrain_assets", k: int = 5, seed: int = 0,
                 hazards: tuple[str, ...] = HAZARDS) -> dict:
    """Generate ``k`` levels of every hazard, write OBJ files and manifest.json.

    Args:
        out_dir: output directory (created).
        k: levels per hazard.
        seed: terrain seed of every mesh.
        hazards: which hazards to build.

    Returns:
        The manifest written to ``out_dir/manifest.json``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    items = []
    for hazard in hazards:
        for params in levels(hazard, k):
            terrain = generate(hazard, params, seed)
            data = obj_bytes(terrain)
            name = _name(hazard, params, seed) + ".obj"
            (out / name).write_bytes(data)
            c = terrain.course
            items.append({
                "hazard": hazard, "params": params, "seed": seed, "file": name,
                "sha256": hashlib.sha256(data).hexdigest(),
                "vertices": int(len(terrain.vertices)), "faces": int(len(terrain.faces)),
                "course": {"start_xyz": list(c.start_xyz), "goal_min": list(c.goal_min),
                           "goal_max": list(c.goal_max), "time_limit_s": c.time_limit_s,
                           "geometry": _jsonable(c.geometry)},
            })
    manifest = {"format": MANIFEST_FORMAT, "generator": "ctaf.terrain", "levels": k,
                "meshes": items}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value
