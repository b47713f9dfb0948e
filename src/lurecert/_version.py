"""The package version (one place: pyproject reads it, so import costs no metadata scan)."""

__version__ = "0.1.0"
