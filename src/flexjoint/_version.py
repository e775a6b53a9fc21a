"""The package version (its own module so that nothing needs the package root)."""

__version__ = "0.1.0"
