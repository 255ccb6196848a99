"""DART plant: a quadruped from its URDF on configurable terrain (physics only, no control logic).

``Plant`` simulates the robot, ``TerrainSpec`` describes the ground, ``PlantStatus`` is what ``Plant.step`` returns.
"""

from quadturn.plant.contact import ContactParameters
from quadturn.plant.plant import DETECTORS, INPUTS, SIGNALS, Plant, PlantState, PlantStatus
from quadturn.plant.terrain import Terrain, TerrainSpec

__all__ = ["DETECTORS", "INPUTS", "SIGNALS", "ContactParameters", "Plant", "PlantState", "PlantStatus", "Terrain",
           "TerrainSpec"]
