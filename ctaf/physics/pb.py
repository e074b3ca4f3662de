"""pybullet, imported once with its start-up banner silenced."""

from __future__ import annotations

from ctaf.physics.quiet import quiet

with quiet():
    import pybullet as p  # noqa: E402
    import pybullet_data  # noqa: E402

__all__ = ["p", "pybullet_data"]
