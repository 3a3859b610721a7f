"""Reading and checking robot files: the default loads with Table I's limits; bad files are refused
with a RobotFileError naming the offending key."""

from __future__ import annotations

import copy
import dataclasses
import tomllib

import numpy as np
import pytest

import exosmc
from exosmc import RobotFileError
from exosmc.model.parameters import parse_robot, read_robot_file
from exosmc.robots import DEFAULT_ROBOT_FILE


@pytest.fixture(scope="module")
def default_document():
    with open(DEFAULT_ROBOT_FILE, "rb") as f:
        return tomllib.load(f)


@pytest.fixture
def doc(default_document):
    """A fresh, mutable copy of the default robot file's document."""
    return copy.deepcopy(default_document)


def _write_toml(path, document) -> None:
    """Minimal TOML writer for the robot-file layout (tomllib cannot write)."""

    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(v)

    lines = []
    for key, v in document.items():
        if not isinstance(v, (dict, list)) or (isinstance(v, list) and not any(isinstance(x, dict) for x in v)):
            lines.append(f"{key} = {value(v)}")
    for key, v in document.items():
        if isinstance(v, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {value(x)}" for k, x in v.items()]
        elif isinstance(v, list) and any(isinstance(x, dict) for x in v):
            for table in v:
                lines.append(f"[[{key}]]")
                lines += [f"{k} = {value(x)}" for k, x in table.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# -- the default file ------------------------------------------------------------------------------
def test_default_file_loads(robot):
    assert isinstance(robot, exosmc.Robot)
    assert robot.n == 7
    assert robot.params.name == "ETS-MARSE"
    np.testing.assert_array_equal(robot.params.gravity, [0.0, 0.0, 9.81])
    assert robot.total_mass == pytest.approx(1.8 + 1.5 + 1.3 + 1.0 + 0.9 + 0.5 + 0.4)


# Table I of the paper (degrees), read as in the robot file: lower, upper.
TABLE_I_DEG = [(0, 140), (0, 140), (-85, 75), (0, 120), (-85, 85), (-50, 60), (-25, 20)]


def test_limits_are_table_I(robot):
    lower, upper = robot.joint_limits
    expected = np.radians(TABLE_I_DEG)
    # The file writes radians to 6 decimals: error <= 5e-7 rad.
    np.testing.assert_allclose(lower, expected[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(upper, expected[:, 1], rtol=0, atol=1e-6)


def test_default_file_round_trips_through_writer(doc, tmp_path):
    """Our TOML writer (used below for file-level tests) reproduces the default parameters."""
    path = tmp_path / "copy.toml"
    _write_toml(path, doc)
    a, b = read_robot_file(path), read_robot_file(DEFAULT_ROBOT_FILE)
    assert a.name == b.name and a.n == b.n
    for la, lb in zip(a.links, b.links):
        for field in dataclasses.fields(la):
            np.testing.assert_array_equal(getattr(la, field.name), getattr(lb, field.name))
    robot = exosmc.load_robot(path)
    np.testing.assert_array_equal(robot.mass_matrix(np.full(7, 0.1)), exosmc.load_robot().mass_matrix(np.full(7, 0.1)))


def test_parameters_are_immutable(robot):
    params = robot.params
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.name = "other"
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.links[0].mass = 2.0
    with pytest.raises(TypeError):
        params.links[0] = params.links[1]  # links is a tuple
    for array in (params.gravity, params.ee_offset, params.links[0].com, params.links[0].inertia):
        with pytest.raises(ValueError):
            array[0] = 1.0
    with pytest.raises(ValueError):
        params.links[2].inertia[0, 0] = 1.0
    # replace_link returns new parameters and leaves these unchanged
    heavier = params.replace_link(0, mass=5.0)
    assert heavier.links[0].mass == 5.0 and params.links[0].mass == 1.8


def test_parameters_copy_their_inputs():
    """An array passed in and changed afterwards must not change the parameters."""
    com = np.array([0.0, 0.0, -0.1])
    link = exosmc.model.parameters.LinkParameters(
        name="j", alpha=0, a=0, d=0, theta_offset=0, lower=-1, upper=1, effort=1, armature=0.0, mass=1,
        com=com, inertia=np.eye(3),
    )
    com[2] = 5.0
    assert link.com[2] == -0.1


# -- bad documents ---------------------------------------------------------------------------------
def _mutate(doc, key_path, new=None, delete=False):
    target = doc
    for k in key_path[:-1]:
        target = target[k]
    if delete:
        del target[key_path[-1]]
    else:
        target[key_path[-1]] = new
    return doc


BAD_DOCUMENTS = [
    # (id, key path in the document, new value or DELETE, words the message must contain)
    ("missing mass", ("joint", 2, "mass"), "DELETE", ["joint[2].mass", "missing"]),
    ("missing com", ("joint", 0, "com"), "DELETE", ["joint[0].com", "missing"]),
    ("missing gravity", ("gravity",), "DELETE", ["gravity", "missing"]),
    ("missing ee offset", ("end_effector", "offset"), "DELETE", ["end_effector.offset", "missing"]),
    ("com length 2", ("joint", 3, "com"), [0.0, 0.1], ["joint[3].com", "3"]),
    ("inertia length 3", ("joint", 1, "inertia"), [0.1, 0.1, 0.1], ["joint[1].inertia", "6"]),
    ("gravity length 4", ("gravity",), [0.0, 0.0, 9.81, 0.0], ["gravity"]),
    ("zero mass", ("joint", 4, "mass"), 0.0, ["joint[4].mass", "> 0"]),
    ("negative mass", ("joint", 4, "mass"), -1.0, ["joint[4].mass"]),
    ("zero effort", ("joint", 0, "effort"), 0.0, ["joint[0].effort"]),
    ("negative armature", ("joint", 6, "armature"), -0.01, ["joint[6].armature", ">= 0"]),
    ("inertia not pos def", ("joint", 5, "inertia"), [0.001, 0.001, -0.001, 0.0, 0.0, 0.0],
     ["joint[5].inertia", "positive definite"]),
    ("inertia indefinite off-diagonal", ("joint", 5, "inertia"), [0.001, 0.001, 0.001, 0.002, 0.0, 0.0],
     ["joint[5].inertia", "positive definite"]),
    ("inertia triangle", ("joint", 6, "inertia"), [1.0, 1.0, 3.0, 0.0, 0.0, 0.0],
     ["joint[6].inertia", "triangle"]),
    ("lower == upper", ("joint", 3, "lower"), 2.094395, ["joint[3].lower", "upper"]),
    ("lower > upper", ("joint", 2, "lower"), 2.0, ["joint[2].lower", "upper"]),
    ("unknown joint key", ("joint", 1, "damping"), 0.1, ["joint[1].damping", "unknown"]),
    ("unknown top key", ("colour",), "red", ["colour", "unknown"]),
    ("unknown ee key", ("end_effector", "rpy"), [0.0, 0.0, 0.0], ["end_effector.rpy", "unknown"]),
    ("string for number", ("joint", 0, "d"), "0.1", ["joint[0].d", "number"]),
    ("bool for number", ("joint", 0, "mass"), True, ["joint[0].mass", "number"]),
    ("string in vector", ("joint", 0, "com"), [0.0, "x", 0.0], ["joint[0].com[1]", "number"]),
    ("nan", ("joint", 0, "a"), float("nan"), ["joint[0].a", "finite"]),
    ("huge d", ("joint", 2, "d"), 1e300, ["joint[2].d", "out of range", "[-100, 100] m"]),
    ("huge a", ("joint", 1, "a"), -250.0, ["joint[1].a", "out of range"]),
    ("huge com", ("joint", 4, "com"), [0.0, 1e6, 0.0], ["joint[4].com[1]", "out of range"]),
    ("huge ee offset", ("end_effector", "offset"), [1e300, 0.0, 0.0], ["end_effector.offset[0]", "out of range"]),
    ("inf", ("joint", 1, "upper"), float("inf"), ["joint[1].upper", "finite"]),
    ("empty name", ("joint", 0, "name"), "", ["joint[0].name"]),
    ("duplicate names", ("joint", 1, "name"), "shoulder_flexion_extension", ["joint.name", "unique"]),
    ("no joints", ("joint",), [], ["joint"]),
]


@pytest.mark.parametrize(
    "key_path, new, words", [b[1:] for b in BAD_DOCUMENTS], ids=[b[0] for b in BAD_DOCUMENTS]
)
def test_bad_document_is_refused_naming_the_key(doc, key_path, new, words):
    _mutate(doc, key_path, new, delete=(new == "DELETE"))
    with pytest.raises(RobotFileError) as info:
        parse_robot(doc)
    message = str(info.value)
    for word in words:
        assert word in message, message


@pytest.mark.parametrize(
    "key_path, new, words",
    [b[1:] for b in BAD_DOCUMENTS if b[0] in ("missing mass", "com length 2", "inertia triangle", "unknown joint key")],
)
def test_bad_file_is_refused_naming_file_and_key(doc, tmp_path, key_path, new, words):
    _mutate(doc, key_path, new, delete=(new == "DELETE"))
    path = tmp_path / "bad_robot.toml"
    _write_toml(path, doc)
    for load in (read_robot_file, exosmc.load_robot):
        with pytest.raises(RobotFileError) as info:
            load(path)
        message = str(info.value)
        assert "bad_robot.toml" in message
        for word in words:
            assert word in message, message


def test_robot_file_error_is_a_value_error():
    assert issubclass(RobotFileError, ValueError)


def test_broken_toml_is_refused(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(DEFAULT_ROBOT_FILE.read_text(encoding="utf-8").replace("mass = 1.8", "mass = = 1.8"))
    with pytest.raises(RobotFileError, match="not valid TOML") as info:
        exosmc.load_robot(path)
    assert "broken.toml" in str(info.value)


def test_missing_file_is_refused(tmp_path):
    path = tmp_path / "no_such_robot.toml"
    with pytest.raises(RobotFileError, match="cannot read") as info:
        exosmc.load_robot(path)
    assert "no_such_robot.toml" in str(info.value)


def test_triangle_inequality_boundary_is_accepted(doc):
    """A flat plate (Ixx = Iyy + Izz exactly) is a physical body: only a strict violation is refused."""
    doc["joint"][6]["inertia"] = [0.002, 0.001, 0.001, 0.0, 0.0, 0.0]
    params = parse_robot(doc)
    np.testing.assert_array_equal(np.diag(params.links[6].inertia), [0.002, 0.001, 0.001])


def test_rotated_inertia_is_checked_on_principal_moments(doc):
    """Triangle check on the eigenvalues: principal moments 1, 1, 3 rotated about z still refused."""
    c, s = np.cos(0.4), np.sin(0.4)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    I = R @ np.diag([1.0, 3.0, 1.0]) @ R.T  # principal moments 1, 3, 1
    doc["joint"][6]["inertia"] = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    with pytest.raises(RobotFileError, match=r"joint\[6\]\.inertia.*triangle"):
        parse_robot(doc)
