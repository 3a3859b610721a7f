"""Runs in 3-D: the scene of a set of runs (:mod:`~exosmc.viewer.scene`), an offline HTML viewer of it
(:mod:`~exosmc.viewer.page`) and a video rendered by MuJoCo (:mod:`~exosmc.viewer.video`)."""

from exosmc.viewer.page import write_page
from exosmc.viewer.sampling import FRAME_RATE
from exosmc.viewer.scene import Scene, scene_of

__all__ = ["FRAME_RATE", "Scene", "scene_of", "write_page"]
