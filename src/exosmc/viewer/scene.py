"""Runs as a 3-D scene: the solids of the exoskeleton's links and of the wearer's segments, and each
run's poses sampled at a frame rate. The page (:mod:`exosmc.viewer.page`) and the video
(:mod:`exosmc.viewer.video`) both draw a :class:`Scene`; neither computes kinematics of its own.

Frames. Everything is in the world frame of :func:`exosmc.model.export.world_from_base_rotation`
(z up, x forward), as in the MJCF export: ``p_world = R_world_base @ p_base``.

Solids, sized from the robot file (``robots/*.toml``) and the wearer's anthropometry:

- each link's *housing*: an aluminium cylinder (2700 kg/m^3) of the link's mass, as long as it is
  wide, on the joint's axis at the height of the link's centre of mass;
- *bars* from that housing to the next joint's housing (the last link's to the grip point), and to
  the centre of mass where it lies off the axis;
- the *handle*: a sphere at the grip point;
- the wearer's upper arm, forearm and hand: capsules between their joint centres (shoulder, elbow,
  wrist; the hand de Leva's hand length along the end-effector offset), of the radius of a uniform
  cylinder with de Leva's longitudinal radius of gyration (r = sqrt(2) r_g). The ``segments``
  wearer rides on the links that carry it; the ``strapped`` wearer is its own chain, posed by
  MuJoCo's kinematics from the run's recorded arm angles, with its three cuffs drawn on the links.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from exosmc.model.export import world_from_base_rotation
from exosmc.plant.parts.wearer import SEGMENT_LINK, segment_table
from exosmc.plots.style import series
from exosmc.viewer.sampling import FRAME_RATE, frame_times, held, sample_indices
from exosmc.viewer.strapped_poses import StrappedPoses

#: Density of the links' housings, kg/m^3 (aluminium).
ALUMINIUM = 2700.0
#: Side of the bars' square section, m.
BAR_WIDTH = 0.014
#: Radius of the handle's sphere, m.
HANDLE_RADIUS = 0.02
#: A cuff's width along the limb (m) and how far it stands off the skin (m).
CUFF_WIDTH, CUFF_CLEARANCE = 0.05, 0.008
#: Each segment: (the frame that carries it, its proximal joint centre's frame, its distal one's),
#: indices of :meth:`exosmc.model.robot.Robot.link_poses` (0 the base, i frame i); None: the hand's
#: end, de Leva's hand length along the end-effector offset.
LIMBS = {"upper_arm": (3, 1, 4), "forearm": (5, 4, 6), "hand": (7, 6, None)}
#: Where the camera starts, from the view's centre (m, world: in front of the wearer, on the side of
#: the arm, above), and its vertical field of view (degrees); the page and the video share them.
CAMERA_EYE = (0.5, -1.15, 0.42)
CAMERA_FOV = 40.0
#: Distance between arms shown side by side, m (along the camera's horizontal axis).
SIDE_STEP = 0.45
#: Width of the scene the camera frames with one arm, m (side by side, it backs off to frame them all).
VIEW_WIDTH = 0.8
#: Shape kinds and what their ``size`` holds (m).
SHAPE_KINDS = {"box": "full lengths along x, y, z", "cylinder": "radius, length along z",
               "capsule": "radius, length between the caps' centres along z", "sphere": "radius"}
#: Roles of the solids (the page and the video colour them by role).
ROLES = ("exo", "handle", "wearer", "cuff")


@dataclass(frozen=True)
class Shape:
    """One solid, centred at ``pose`` (4, 4) in its body's frame; ``size`` as :data:`SHAPE_KINDS`
    says, m; ``role`` one of :data:`ROLES`; ``name`` a cuff's name (its force colours it)."""

    kind: str
    size: tuple
    pose: np.ndarray
    role: str
    name: str = ""

    def to_json(self) -> dict:
        out = {"kind": self.kind, "size": [round(float(s), 6) for s in self.size],
               "pose": [round(float(v), 6) for v in self.pose[:3].ravel()], "role": self.role}
        return out | ({"name": self.name} if self.name else {})


@dataclass(frozen=True)
class Body:
    """A rigid body of the scene: its name and its solids."""

    name: str
    shapes: tuple


@dataclass(frozen=True)
class Track:
    """One run, sampled at the scene's frames.

    Attributes
    ----------
    label, color : str
        As in the figures (:func:`exosmc.plots.style.series`); ``color`` a ``#rrggbb``.
    poses : (F, B, 4, 4) ndarray
        Each body's pose in the world frame at each frame.
    trace : (F, 3) ndarray
        m, the end effector (grip point) in the world frame.
    errors : (F, n) ndarray
        rad, q - q_d.
    live : (F,) bool ndarray
        Whether the run was still going at the frame (a stopped run holds its last sample after).
    status, message : str
    stop_time : float or None
        s.
    events : list of dict
        :attr:`exosmc.sim.Result.events` (t s, joint 1-based, kind, detail).
    cuff_force : dict of str to (F,) ndarray
        N, the magnitude of the force each cuff puts on the arm (strapped wearer only).
    """

    label: str
    color: str
    poses: np.ndarray
    trace: np.ndarray
    errors: np.ndarray
    live: np.ndarray
    status: str
    message: str
    stop_time: float | None
    events: list
    cuff_force: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Scene:
    """Bodies, the desired path and the tracks, at frames ``times`` (F,) s."""

    times: np.ndarray
    bodies: tuple
    desired: np.ndarray
    tracks: tuple
    joint_names: tuple
    title: str = ""

    @property
    def fps(self) -> float:
        return 1.0 / (self.times[1] - self.times[0]) if len(self.times) > 1 else FRAME_RATE

    @property
    def strapped(self) -> bool:
        return any(track.cuff_force for track in self.tracks)

    def largest_cuff_force(self) -> float:
        """N, the largest force any cuff of any run carries (0 without the strapped wearer)."""
        values = [v[np.isfinite(v)] for track in self.tracks for v in track.cuff_force.values()]
        values = [v for v in values if v.size]
        return float(max(v.max() for v in values)) if values else 0.0


# -- solids -------------------------------------------------------------------------------------------

def _pose(origin, z_axis=None) -> np.ndarray:
    """A frame at ``origin`` whose z axis is ``z_axis`` (any x, y; identity axes if None)."""
    T = np.eye(4)
    T[:3, 3] = origin
    if z_axis is not None:
        z = np.asarray(z_axis, dtype=float)
        z = z / np.linalg.norm(z)
        helper = np.eye(3)[int(np.argmin(np.abs(z)))]
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return T


def _bar(a, b, role="exo", width=BAR_WIDTH) -> Shape | None:
    """A square bar from point ``a`` to ``b`` (m); None where they (nearly) coincide."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.linalg.norm(b - a))
    if length < 1e-3:
        return None
    return Shape("box", (width, width, length), _pose((a + b) / 2, b - a), role)


def housing_radius(mass: float) -> float:
    """Radius (m) of an aluminium cylinder of ``mass`` kg as long as it is wide (at least 1 cm)."""
    return max(0.01, (mass / (2.0 * math.pi * ALUMINIUM)) ** (1.0 / 3.0))


def link_bodies(robot) -> list[Body]:
    """The exoskeleton's links ``link1``..``linkN`` with their housings, bars and the handle."""
    params = robot.params
    n = params.n
    poses = robot.link_poses(np.zeros(n))  # the chain's fixed geometry: joint axes in their parents
    centres = [np.array([0.0, 0.0, float(link.com[2])]) for link in params.links]
    bodies = []
    for i, link in enumerate(params.links):
        r = housing_radius(link.mass)
        shapes = [Shape("cylinder", (r, 2 * r), _pose(centres[i]), "exo")]
        if i + 1 < n:  # the next housing's centre, in this link's frame
            T = np.linalg.solve(poses[i + 1], poses[i + 2])
            nxt = T[:3, :3] @ centres[i + 1] + T[:3, 3]
        else:
            nxt = np.asarray(params.ee_offset, dtype=float)
            shapes.append(Shape("sphere", (HANDLE_RADIUS,), _pose(nxt), "handle"))
        shapes += [s for s in (_bar(centres[i], nxt), _bar(centres[i], link.com)) if s is not None]
        bodies.append(Body(f"link{i + 1}", tuple(shapes)))
    return bodies


def limb_radius(name: str, height: float) -> float:
    """Radius (m) of segment ``name`` drawn as a uniform cylinder: sqrt(2) times de Leva's
    longitudinal radius of gyration, for a wearer of stature ``height`` m."""
    table = segment_table()
    row = table[name]
    return math.sqrt(2.0) * row["radius_longitudinal"] * row["length"] * height / table["reference_stature"]


def limb_shapes(poses: np.ndarray, ee_offset, height: float) -> dict:
    """The wearer's segments as capsules, by carrying frame: ``{frame: [Shape]}``.

    Parameters
    ----------
    poses : (n + 2, 4, 4) ndarray
        A chain's frames at any one posture (0 its base, i frame i; the segments are rigid in
        their frames, so any posture gives the same shapes).
    ee_offset : (3,) m
        The grip point in the last frame (the hand lies along it).
    height : float
        The wearer's stature, m.
    """
    table = segment_table()
    out = {}
    for name, (carrier, near, far) in LIMBS.items():
        inverse = np.linalg.inv(poses[carrier])
        a = (inverse @ poses[near][:, 3])[:3]
        if far is None:
            axis = np.asarray(ee_offset, dtype=float)
            length = table[name]["length"] * height / table["reference_stature"]
            b = a + length * axis / np.linalg.norm(axis)
        else:
            b = (inverse @ poses[far][:, 3])[:3]
        r = limb_radius(name, height)
        length = float(np.linalg.norm(b - a))
        if length > 1e-3:
            out.setdefault(carrier, []).append(Shape("capsule", (r, length), _pose((a + b) / 2, b - a), "wearer"))
    return out


def cuff_shapes(cuffs, height: float) -> dict:
    """A ring around the limb at each cuff's point, by its link's frame (1-based): ``{frame: [Shape]}``."""
    out = {}
    for cuff in cuffs:
        axis = np.zeros(3)
        axis[int(np.argmin(cuff.stiffness[:3]))] = 1.0  # along the arm: a cuff is softest along it
        r = limb_radius(cuff.name, height) + CUFF_CLEARANCE
        out.setdefault(cuff.link + 1, []).append(Shape("cylinder", (r, CUFF_WIDTH), _pose(cuff.point, axis), "cuff",
                                                       cuff.name))
    return out


def view_centre(scene) -> np.ndarray:
    """What the camera looks at (3,) m: the middle of the box that holds the shoulder, the desired
    path and every hand's path."""
    points = np.vstack([scene.desired, np.zeros((1, 3)), *(track.trace for track in scene.tracks)])
    points = points[np.all(np.isfinite(points), axis=1)]
    return (points.min(axis=0) + points.max(axis=0)) / 2


def camera(scene, layout: str = "overlay") -> dict:
    """Where the camera starts: ``target`` and ``eye`` (3,) m, and ``shifts`` (T, 3) m, each run's
    offset (zero overlaid; side by side, :data:`SIDE_STEP` apart along the camera's horizontal axis,
    the camera backed off to frame them all). The page and the video both start here."""
    if layout not in ("overlay", "side"):
        raise ValueError(f"layout = {layout!r}: must be 'overlay' or 'side'")
    offset = np.asarray(CAMERA_EYE, dtype=float)
    right = np.array([-offset[1], offset[0], 0.0])  # horizontal, across the line of sight
    right /= np.linalg.norm(right)
    count = len(scene.tracks)
    steps = np.arange(count) if layout == "side" else np.zeros(count)
    spread = SIDE_STEP * (count - 1) if layout == "side" else 0.0
    target = view_centre(scene) + right * spread / 2
    return {"target": target, "eye": target + offset * (1.0 + spread / VIEW_WIDTH),
            "shifts": SIDE_STEP * steps[:, None] * right[None, :]}


def floor_height(scene) -> float:
    """Height of the floor drawn under the runs, m: 15 cm below the lowest hand and desired point."""
    heights = [scene.desired[:, 2]] + [track.trace[:, 2] for track in scene.tracks]
    values = np.concatenate(heights)
    values = values[np.isfinite(values)]
    return float(min(values.min() if values.size else 0.0, 0.0) - 0.15)


# -- sampling -----------------------------------------------------------------------------------------

def _duration(result) -> float:
    if result.info.duration:
        return float(result.info.duration)
    return float(result.t[-1]) if len(result.t) else 0.0


def _dt(result) -> float:
    if result.info.dt:
        return float(result.info.dt)
    return float(result.t[1] - result.t[0]) if len(result.t) > 1 else 1.0


def scene_of(results: dict, robot, wearer=None, fps: float = FRAME_RATE, title: str = "", progress=None) -> Scene:
    """The scene of ``results`` (``{name: Result}``, each run of ``robot``), sampled at ``fps``.

    Parameters
    ----------
    results : dict of str to exosmc.sim.Result
        The runs, in the order they are drawn; labels and colours as in the figures.
    robot : exosmc.model.Robot
        The nominal model of the runs (the solids' sizes, the kinematics).
    wearer : exosmc.plant.parts.wearer.WearerArm or None
        The runs' wearer, if any: ``segments`` rides on the links, ``strapped`` needs each run's
        recorded ``arm_q`` (and MuJoCo, for its chain's kinematics).
    fps : float
        Frames per second.
    progress : callable or None
        ``progress("page", done, total)`` after each run.

    Raises
    ------
    ValueError
        For no results, a run without samples, or a strapped wearer whose run has no arm record.
    """
    if not results:
        raise ValueError("no runs to animate")
    empty = [name for name, r in results.items() if len(r.t) == 0]
    if empty:
        raise ValueError(f"run {empty[0]!r} has no samples (it stopped at t = 0): nothing to animate")
    R = world_from_base_rotation(robot.params.gravity)
    times = frame_times(max(_duration(r) for r in results.values()), fps)
    bodies = link_bodies(robot)
    strapped = wearer is not None and getattr(wearer, "model", "segments") == "strapped"
    human = None
    if wearer is not None and wearer.scale > 0:
        if strapped:
            human = StrappedPoses(robot, wearer)
            for frame, shapes in cuff_shapes(human.arm.cuffs, wearer.height).items():
                bodies[frame - 1] = Body(bodies[frame - 1].name, bodies[frame - 1].shapes + tuple(shapes))
            limbs = limb_shapes(human.poses_at_rest(), robot.params.ee_offset, wearer.height)
            bodies += [Body(f"human{frame}", tuple(shapes)) for frame, shapes in limbs.items()]
            human_frames = list(limbs)
        else:
            for frame, shapes in limb_shapes(robot.link_poses(np.zeros(robot.n)), robot.params.ee_offset,
                                             wearer.height).items():
                bodies[frame - 1] = Body(bodies[frame - 1].name, bodies[frame - 1].shapes + tuple(shapes))
    world = np.eye(4)
    world[:3, :3] = R
    tracks, longest = [], None
    for label, color, result in series(results):
        k = sample_indices(result.t, times, _dt(result))
        q = held(result.q[k])
        poses = np.array([world @ robot.link_poses(row)[1:robot.n + 1] for row in q])
        if human is not None:
            if "arm_q" not in result.interaction:
                raise ValueError(f"run {label!r}: no record of the strapped arm (interaction arm_q); "
                                 "was it run with the strapped wearer?")
            arm_q = result.interaction["arm_q"][k]
            poses = np.concatenate([poses, human.poses(q, arm_q, human_frames)], axis=1)
        end = _duration(result) if result.ok else float(result.stop_time if result.stop_time is not None
                                                          else result.t[-1])
        cuffs = {name[len("cuff_"):]: np.linalg.norm(values[k, :3], axis=1)
                 for name, values in result.interaction.items()
                 if name.startswith("cuff_") and not name.endswith("_measured")}
        tracks.append(Track(label=label, color=_hex(color), poses=poses, trace=held(result.x[k]) @ R.T,
                            errors=(result.q - result.q_d)[k], live=times <= end + 1e-9, status=result.status,
                            message=result.message, stop_time=result.stop_time, events=list(result.events),
                            cuff_force=cuffs))
        if longest is None or len(result.t) > len(longest.t):
            longest = result
        if progress is not None:
            progress("page", len(tracks), len(results))
    desired = longest.x_d[sample_indices(longest.t, times, _dt(longest))] @ R.T
    names = tuple(link.name for link in robot.params.links)
    return Scene(times=times, bodies=tuple(bodies), desired=desired, tracks=tuple(tracks), joint_names=names,
                 title=title)


def _hex(color) -> str:
    from matplotlib.colors import to_hex

    return to_hex(color)


__all__ = ["ALUMINIUM", "FRAME_RATE", "LIMBS", "ROLES", "SEGMENT_LINK", "Body", "Scene", "Shape", "Track",
           "cuff_shapes", "frame_times", "housing_radius", "limb_shapes", "link_bodies", "sample_indices",
           "scene_of"]
