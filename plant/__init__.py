"""PyBullet model of the compliant-framed robot (two axles, or a chain of up to
eight: CfmmrPlant(n_axles=N), plant/chains.py), its terrains
(carpet, sand, sand_rock, rough) with their wheel-terrain contact laws, and its
simulated sensors (encoders, strain gauges)."""
from .cfmmr_plant import DIAGNOSTICS, INPUTS, OUTPUTS, CfmmrPlant
from .model import PlantModel

__all__ = ["CfmmrPlant", "PlantModel", "INPUTS", "OUTPUTS", "DIAGNOSTICS"]
