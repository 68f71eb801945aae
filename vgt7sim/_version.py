"""The package version (one place: pyproject.toml, the package root and the run-directory format read it; the
CHANGELOG's newest entry names it, tested)."""

__version__ = "0.14.3"
