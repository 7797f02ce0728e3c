"""Example gateway files (package data)."""
