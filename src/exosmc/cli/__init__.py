"""The ``exosmc`` command line, on top of the Python API."""

from exosmc.cli.main import main

__all__ = ["main"]
