"""ctaf.terrain: hazard mesh generators (numpy + trimesh only)."""

from ctaf.terrain.generators import Terrain, flat, generate, passage, rubble, shaft, stairs
from ctaf.terrain.levels import HAZARDS, LEVEL_SPECS, REFERENCE_STAIRS, level_values, levels

__all__ = ["Terrain", "generate", "stairs", "rubble", "shaft", "passage", "flat", "HAZARDS",
           "LEVEL_SPECS", "REFERENCE_STAIRS", "level_values", "levels"]
