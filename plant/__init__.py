"""PyBullet model of the two-axle compliant-framed robot, its terrains
(carpet, sand, sand_rock) and its simulated sensors (encoders, strain gauges)."""
