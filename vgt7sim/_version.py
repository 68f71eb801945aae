"""The package version (one place; the package root and the run-directory format read it)."""

__version__ = "0.1.0"
