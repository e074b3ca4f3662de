"""Aliengo body-width variants: the hips moved sideways, the trunk widened with them.

The legged proxy's ``width_m`` is the Aliengo's outer width: the y extent of the
bounding box of all its links in the URDF's zero pose (legs straight down), which is
toe sphere to toe sphere, 0.321 m (:func:`measured_width` checks it). Another width
loads a copy of aliengo.urdf in which

- the four hip-roll joints sit at y = +-(0.051 m + (width_m - 0.321 m) / 2), so the
  legs (unchanged: same links, lengths, masses, joint limits) move out or in by the
  same amount and the stance widens or narrows with them;
- the trunk's collision box and visual mesh are widened by the same (width_m -
  0.321 m), keeping their 3.8 cm gap to the hip rotors;
- the trunk's mass scales with the box's surface area (a shell of constant wall
  thickness: 9.04 kg at the reference, x0.79 at 0.27 m, x1.40 at 0.42 m). The trunk's inertia
  follows without edits: pybullet computes it from the collision box.

Files are written once per process into the temp directory (atomic rename, so
parallel workers never read a partial file); nothing is written into the repository.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import tempfile
from pathlib import Path

from ctaf.physics.pb import p, pybullet_data
from ctaf.physics.quiet import quiet

REFERENCE_WIDTH_M = 0.321     # measured_width() of aliengo.urdf
URDF_HIP_Y = 0.051            # hip-roll joint origins' |y| in aliengo.urdf
TRUNK_BOX = (0.647, 0.15, 0.112)   # the trunk's collision box (length, width, height)


def trunk_mass_scale(width_m: float) -> float:
    """Trunk mass of a ``width_m`` body over the reference's: the box's surface area ratio."""
    length, width, height = TRUNK_BOX
    wide = width + (width_m - REFERENCE_WIDTH_M)

    def area(w: float) -> float:
        return 2.0 * (length * w + length * height + w * height)

    return area(wide) / area(width)


def variant_urdf(width_m: float) -> str:
    """Path of an aliengo.urdf copy whose body is ``width_m`` wide (see the module doc)."""
    half = (width_m - REFERENCE_WIDTH_M) / 2.0
    src = Path(pybullet_data.getDataPath()) / "aliengo" / "aliengo.urdf"
    text = src.read_text().replace('filename="meshes/', f'filename="{src.parent}/meshes/')
    length, width, height = TRUNK_BOX
    wide = width + 2.0 * half
    box = f'<box size="{length} {width} {height}"/>'
    if text.count(box) != 1:
        raise RuntimeError(f"{src}: the trunk box {box} is not where the width variant expects it")
    text = text.replace(box, f'<box size="{length} {wide:.6f} {height}"/>')
    text = text.replace('meshes/trunk.obj" scale="1 1 1"',
                        f'meshes/trunk.obj" scale="1 {wide / width:.6f} 1"')
    text, hips = re.subn(r'xyz="(-?0\.2399) (-?)0\.051 0"',
                         lambda m: f'xyz="{m.group(1)} {m.group(2)}{URDF_HIP_Y + half:.6f} 0"',
                         text)
    if hips != 4:
        raise RuntimeError(f"{src}: found {hips} hip joint origins, expected 4")
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"ctaf-aliengo-{digest}.urdf"
    if not out.exists():
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, out)
    return str(out)


def width_variant(body, width_m: float):
    """``body`` (the Aliengo :class:`~ctaf.physics.legged.LeggedBody`) at ``width_m``."""
    half = (width_m - REFERENCE_WIDTH_M) / 2.0
    hip_xy = {leg: (x, y + (half if y > 0 else -half)) for leg, (x, y) in body.hip_xy.items()}
    return dataclasses.replace(body, urdf=variant_urdf(width_m), hip_xy=hip_xy,
                               trunk_mass_scale=trunk_mass_scale(width_m))


def measured_width(urdf: str) -> float:
    """Outer width of a URDF: the y extent of all its links' bounding boxes in the zero pose."""
    with quiet():
        client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(urdf, physicsClientId=client)
        boxes = [p.getAABB(body, j, physicsClientId=client)
                 for j in range(-1, p.getNumJoints(body, physicsClientId=client))]
        return max(hi[1] for _, hi in boxes) - min(lo[1] for lo, _ in boxes)
    finally:
        p.disconnect(client)
