"""Emulated drives (one drive core, ODrive / CiA 402 / DBC faces), plants, rig, harness and an SLCAN TCP hub."""
