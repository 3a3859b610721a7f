"""The viewer page: one self-contained, offline HTML file of a :class:`~exosmc.viewer.scene.Scene`.

Every script is inlined: meshcat's viewer bundle (three.js, orbit controls and its scene panel;
``vendor/``, meshcat-python 0.3.2, MIT) and our player (``page.js``). The scene's arrays travel as
base64 float32, so eight controllers over 8 s at 30 frames a second stay well under 5 MB. The page
fetches nothing: it opens from ``file://``.
"""

from __future__ import annotations

import base64
import html
import json
import math
from importlib.resources import files

import numpy as np

from exosmc.files import write_text
from exosmc.viewer.scene import CAMERA_FOV, camera, floor_height, view_centre

#: The largest page that :func:`write_page` writes for eight controllers over 8 s (bytes; tested).
PAGE_BUDGET = 5 * 1024 * 1024

_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{css}</style>
</head>
<body>
<div id="panel">
<h1>{title}</h1>
<div id="controls">
<button id="play" type="button">play</button>
<input id="time" type="range" min="0" value="0" aria-label="time">
<span id="clock"></span>
<label>speed <select id="speed">
<option value="0.1">0.1x</option><option value="0.25">0.25x</option><option value="0.5">0.5x</option>
<option value="1" selected>1x</option><option value="2">2x</option><option value="4">4x</option>
</select></label>
<label>arms <select id="layout"><option value="overlay" selected>overlaid</option>
<option value="side">side by side</option></select></label>
<button id="fold" type="button" aria-expanded="true">hide table</button>
</div>
<div id="details">
<table><thead id="head"></thead><tbody id="rows"></tbody></table>
<div id="cuff-scale"></div>
<div>events <ul id="events"></ul></div>
<div id="help">{help}</div>
</div>
</div>
<div id="scene"></div>
<script type="application/json" id="exosmc-data">{data}</script>
<script>{meshcat}</script>
<script>{player}</script>
</body>
</html>
"""

_HELP = ("drag: orbit, right-drag: pan, wheel: zoom; space: play/pause, arrows: a frame; errors in degrees; "
         "the scene panel (top right) shows or hides each part")


def _floats(values) -> str:
    """Base64 of ``values`` as little-endian float32."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def _plain(event: dict) -> dict:
    """An event as JSON can hold it (a detail that is not finite: null)."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in event.items()}


def scene_json(scene) -> dict:
    """The page's data: every array of ``scene`` as base64 float32, the rest as plain data."""
    tracks = []
    for track in scene.tracks:
        poses = track.poses[:, :, :3, :]  # (F, B, 3, 4): the rows of [R | t]
        tracks.append({
            "label": track.label, "color": track.color, "status": track.status, "message": track.message,
            "stop_time": track.stop_time, "events": [_plain(e) for e in track.events], "live": [bool(v) for v in track.live],
            "poses": _floats(poses), "trace": _floats(track.trace), "errors": _floats(track.errors),
            "cuff_force": {name: _floats(values) for name, values in track.cuff_force.items()},
        })
    return {"title": scene.title, "fps": scene.fps, "times": [round(float(t), 6) for t in scene.times],
            "joint_names": list(scene.joint_names), "desired": _floats(scene.desired),
            "bodies": [{"name": b.name, "shapes": [s.to_json() for s in b.shapes]} for b in scene.bodies],
            "tracks": tracks,
            "view": {"centre": view_centre(scene).tolist(), "floor": floor_height(scene), "fov": CAMERA_FOV,
                     **{layout: {k: v.tolist() for k, v in camera(scene, layout).items()}
                        for layout in ("overlay", "side")}},
            "cuff_scale": scene.largest_cuff_force()}


def page_html(scene) -> str:
    """The page's text."""
    here = files("exosmc.viewer")
    data = json.dumps(scene_json(scene), separators=(",", ":"), allow_nan=False)
    # inside <script>, "</" could close the element: JSON may write it as "<\\/"
    data = data.replace("</", "<\\/")
    title = html.escape(scene.title or "exosmc: the runs in 3-D")
    return _TEMPLATE.format(title=title, css=(here / "page.css").read_text(encoding="utf-8"), help=html.escape(_HELP),
                            data=data, meshcat=(here / "vendor" / "meshcat.min.js").read_text(encoding="utf-8"),
                            player=(here / "page.js").read_text(encoding="utf-8"))


def write_page(scene, path):
    """Write the page of ``scene`` to ``path`` (whole or not at all); returns the path."""
    return write_text(path, page_html(scene))
