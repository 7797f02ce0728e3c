"""FMU type description (see description.py)."""
