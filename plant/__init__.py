"""PyBullet model of the two-axle compliant-framed robot, its terrains
(carpet, sand, sand_rock) and its simulated sensors (encoders, strain gauges)."""
from plant.cfmmr_plant import DIAGNOSTICS, INPUTS, OUTPUTS, CfmmrPlant
from plant.model import PlantModel

__all__ = ["CfmmrPlant", "PlantModel", "INPUTS", "OUTPUTS", "DIAGNOSTICS"]
