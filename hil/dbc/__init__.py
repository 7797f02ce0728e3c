"""DBC files shipped with the gateway (package data)."""
