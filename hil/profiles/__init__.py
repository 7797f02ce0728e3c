"""Drive profiles behind one interface (hil.profiles.base.DriveProfile)."""
