"""Robot description files (data only). ``ets_marse.toml`` is the default robot."""

from importlib.resources import files

DEFAULT_ROBOT_FILE = files(__name__) / "ets_marse.toml"

__all__ = ["DEFAULT_ROBOT_FILE"]
