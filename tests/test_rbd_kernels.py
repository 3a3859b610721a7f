"""The rigid-body kernels of exosmc.model.rbd_kernels held against Pinocchio.

Three models: the default robot; the default robot with every link's mass, centre of mass, inertia
and armature changed, a tilted gravity vector and another end-effector offset; and a chain built
by hand with random joint placements, body placements and end-effector frame (so that no MDH
structure, no zero entry and no identity rotation can hide a transposed matrix).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import exosmc
from exosmc.jit import AVAILABLE
from exosmc.model import rbd_kernels as K
from exosmc.simd import WIDTH

# Agreement is judged on the largest error against the largest reference entry (an infinity-norm
# relative error, floored at 1): rounding in a recursion scales with its largest terms (gravity
# torques of O(10) N m, D's shoulder entries), not with each component, so a wrist torque of 1e-4
# N m that is the small difference of O(10) terms carries an absolute error of O(1e-15), and an
# elementwise relative test would demand of it what no two implementations can deliver.
RTOL = 1e-12
ROUND_TRIP_RTOL = 1e-10  # rnea(forward_dynamics(tau)) == tau: one solve with D (cond ~ 100)


def plain(fn):
    """The plain Python function behind a compiled kernel (the kernel itself without numba)."""
    return getattr(fn, "py_func", fn)


def assert_close(actual, expected, rtol=RTOL, what=""):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    scale = max(1.0, float(np.max(np.abs(expected))))
    error = float(np.max(np.abs(actual - expected)))
    assert error <= rtol * scale, f"{what}: max error {error:.3g} > {rtol:g} * {scale:.3g}"


# -- the models ----------------------------------------------------------------------------------
def _box_inertia(rng, mass):
    """A physically possible rotational inertia: a solid box of random sides, randomly turned."""
    a, b, c = rng.uniform(0.03, 0.3, 3)
    principal = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    turn = pin.exp3(rng.uniform(-np.pi, np.pi, 3))
    inertia = turn @ np.diag(principal) @ turn.T
    return 0.5 * (inertia + inertia.T)


def _reparametrised_robot():
    rng = np.random.default_rng(11)
    params = exosmc.load_robot().params
    for i, link in enumerate(params.links):
        mass = link.mass * rng.uniform(0.5, 2.0)
        params = params.replace_link(
            i,
            mass=mass,
            com=np.asarray(link.com) + rng.uniform(-0.05, 0.05, 3),
            inertia=_box_inertia(rng, mass),
            armature=link.armature * rng.uniform(0.5, 2.0),
        )
    tilt = pin.exp3(np.array([0.3, -0.2, 0.5]))
    params = dataclasses.replace(
        params, gravity=tilt @ np.asarray(params.gravity), ee_offset=np.array([0.07, -0.02, 0.03])
    )
    return exosmc.load_robot().with_parameters(params)


def _hand_built_chain(n=5, seed=3):
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    for i in range(n):
        placement = pin.SE3(pin.exp3(rng.uniform(-2.0, 2.0, 3)), rng.uniform(-0.3, 0.3, 3))
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i + 1}")
        mass = rng.uniform(0.2, 3.0)
        body = pin.Inertia(mass, rng.uniform(-0.1, 0.1, 3), _box_inertia(rng, mass))
        # a body placed away from the joint: model.inertias[joint] is the moved inertia
        model.appendBodyToJoint(joint, body, pin.SE3(pin.exp3(rng.uniform(-1, 1, 3)), rng.uniform(-0.1, 0.1, 3)))
        parent = joint
    tip = pin.SE3(pin.exp3(rng.uniform(-1, 1, 3)), rng.uniform(-0.2, 0.2, 3))
    frame = model.addFrame(pin.Frame("tip", parent, 0, tip, pin.FrameType.OP_FRAME))
    model.armature = rng.uniform(0.0, 0.05, n)
    g = rng.normal(size=3)
    model.gravity.linear = 9.81 * g / np.linalg.norm(g)
    return model, frame


@dataclasses.dataclass
class Case:
    model: pin.Model
    data: pin.Data
    ee_frame: int
    robot: object  # exosmc.Robot or None
    packed: np.ndarray
    work: np.ndarray

    @property
    def n(self):
        return self.model.nv

    def reference_ee(self, q):
        if self.robot is not None:
            return self.robot.forward_kinematics(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.ee_frame).translation.copy()

    def reference_mass_matrix(self, q):
        upper = pin.crba(self.model, self.data, q)
        return np.triu(upper) + np.triu(upper, 1).T  # Pinocchio fills the upper triangle only


CASES = ("default", "reparametrised", "hand_built")


@functools.cache
def case(name) -> Case:
    if name == "hand_built":
        model, frame = _hand_built_chain()
        robot = None
    else:
        robot = exosmc.load_robot() if name == "default" else _reparametrised_robot()
        model, frame = robot.model, robot._ee_frame
    return Case(model, model.createData(), frame, robot, K.pack_model(model, frame), K.workspace(model.nv))


def _vector(bound):
    # 7 entries; a 5-joint chain uses the first 5
    return arrays(np.float64, 7, elements=st.floats(-bound, bound, allow_nan=False, allow_infinity=False))


angles, rates, accelerations = _vector(np.pi), _vector(5.0), _vector(50.0)
examples = settings(max_examples=60, deadline=None)


def _first(n, *vectors):
    return [np.ascontiguousarray(v[:n]) for v in vectors]


# -- pack_model ----------------------------------------------------------------------------------
def test_pack_model_layout():
    c = case("hand_built")
    packed, model, n = c.packed, c.model, c.n
    assert packed.shape == (n + 1, K.PACKED_COLUMNS) == (n + 1, 26)
    assert packed.dtype == np.float64 and packed.flags.c_contiguous
    for i in range(1, n + 1):
        row = packed[i - 1]
        np.testing.assert_array_equal(row[0:9].reshape(3, 3), model.jointPlacements[i].rotation)
        np.testing.assert_array_equal(row[9:12], model.jointPlacements[i].translation)
        assert row[12] == model.inertias[i].mass
        np.testing.assert_array_equal(row[13:16], model.inertias[i].lever)
        np.testing.assert_array_equal(row[16:25].reshape(3, 3), model.inertias[i].inertia)
        assert row[25] == model.armature[i - 1]
    placement = model.frames[c.ee_frame].placement
    np.testing.assert_array_equal(packed[n, 0:3], model.gravity.linear)
    np.testing.assert_array_equal(packed[n, 3:12].reshape(3, 3), placement.rotation)
    np.testing.assert_array_equal(packed[n, 12:15], placement.translation)
    assert not packed[n, 15:].any()


def test_pack_model_is_read_only():
    packed = case("default").packed
    assert not packed.flags.writeable
    with pytest.raises(ValueError):
        packed[0, 0] = 1.0


def _chain(joints, parents=None):
    model = pin.Model()
    for i, joint in enumerate(joints):
        parent = i if parents is None else parents[i]
        jid = model.addJoint(parent, joint, pin.SE3.Identity(), f"j{i + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(1.0, np.zeros(3), np.eye(3)), pin.SE3.Identity())
    frame = model.addFrame(pin.Frame("tip", len(joints), 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return model, frame


def test_pack_model_refuses_other_joints():
    model, frame = _chain([pin.JointModelRZ(), pin.JointModelRX()])
    with pytest.raises(ValueError, match="joint 2 .*JointModelRX") as error:
        K.pack_model(model, frame)
    assert "\n" not in str(error.value)


def test_pack_model_refuses_a_tree():
    model, frame = _chain([pin.JointModelRZ(), pin.JointModelRZ()], parents=[0, 0])
    with pytest.raises(ValueError, match="not a serial chain"):
        K.pack_model(model, frame)


def test_pack_model_refuses_an_end_effector_off_the_last_joint():
    model, _ = _chain([pin.JointModelRZ(), pin.JointModelRZ()])
    frame = model.addFrame(pin.Frame("elbow", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match="not on the last joint"):
        K.pack_model(model, frame)


def test_workspace():
    assert K.workspace_size(7) == K.workspace(7).shape[0] == 7 * 23
    assert not K.workspace(3).any()


# -- against Pinocchio, over random states -------------------------------------------------------
@pytest.mark.parametrize("name", CASES)
@examples
@given(q=angles, dq=rates, ddq=accelerations)
def test_rnea_matches_pinocchio(name, q, dq, ddq):
    c = case(name)
    q, dq, ddq = _first(c.n, q, dq, ddq)
    tau = np.empty(c.n)
    K.rnea(c.packed, q, dq, ddq, tau, c.work)
    assert_close(tau, pin.rnea(c.model, c.data, q, dq, ddq), what="rnea")


@pytest.mark.parametrize("name", CASES)
@examples
@given(q=angles, dq=rates)
def test_rnea_without_acceleration_is_the_bias(name, q, dq):
    c = case(name)
    q, dq = _first(c.n, q, dq)
    bias = np.empty(c.n)
    K.rnea(c.packed, q, dq, np.zeros(c.n), bias, c.work)
    assert_close(bias, pin.nonLinearEffects(c.model, c.data, q, dq), what="nonLinearEffects")


@pytest.mark.parametrize("name", CASES)
@examples
@given(q=angles)
def test_crba_matches_pinocchio_and_is_symmetric_positive_definite(name, q):
    c = case(name)
    (q,) = _first(c.n, q)
    D = np.full((c.n, c.n), np.nan)
    K.crba(c.packed, q, D, c.work)
    assert_close(D, c.reference_mass_matrix(q), what="crba")
    np.testing.assert_array_equal(D, D.T)  # both triangles, from the same numbers
    assert np.linalg.eigvalsh(D)[0] > 0.0


@pytest.mark.parametrize("name", CASES)
@examples
@given(q=angles, dq=rates, tau=accelerations)
def test_forward_dynamics_matches_aba_and_inverts_rnea(name, q, dq, tau):
    c = case(name)
    q, dq, tau = _first(c.n, q, dq, tau)
    ddq = np.empty(c.n)
    K.forward_dynamics(c.packed, q, dq, tau, ddq, c.work)
    assert_close(ddq, pin.aba(c.model, c.data, q, dq, tau), what="aba")
    back = np.empty(c.n)
    K.rnea(c.packed, q, dq, ddq, back, c.work)
    assert_close(back, tau, ROUND_TRIP_RTOL, what="rnea(forward_dynamics(tau))")


@pytest.mark.parametrize("name", CASES)
@examples
@given(q=angles)
def test_ee_position_matches_forward_kinematics(name, q):
    c = case(name)
    (q,) = _first(c.n, q)
    x = np.empty(3)
    K.ee_position(c.packed, q, x, c.work)
    assert_close(x, c.reference_ee(q), what="ee_position")


def test_ee_positions_row_by_row(rng):
    c = case("reparametrised")
    Q = rng.uniform(-np.pi, np.pi, (9, c.n))
    X = np.empty((9, 3))
    K.ee_positions(c.packed, Q, X, c.work)
    for q, x in zip(Q, X):
        assert_close(x, c.reference_ee(q), what="ee_positions")
    K.ee_positions(c.packed, Q[:0], X[:0], c.work)  # no rows: nothing to do


@pytest.mark.parametrize("rows", [1, WIDTH - 1, WIDTH, 2 * WIDTH + 3])
def test_ee_positions_in_lanes_equal_ee_position_row_by_row_bit_for_bit(rng, rows):
    """ee_positions takes WIDTH rows at a time as lanes, the rest one by one: every row's bits are
    ee_position's on it alone, large and tiny angles among them."""
    c = case("reparametrised")
    Q = rng.uniform(-np.pi, np.pi, (rows, c.n))
    Q[0, :3] = 1e6, -1e-300, 40.0
    X = np.full((rows, 3), np.nan)
    K.ee_positions(c.packed, Q, X, c.work)
    alone = np.empty((rows, 3))
    for r in range(rows):
        K.ee_position(c.packed, np.ascontiguousarray(Q[r]), alone[r], c.work)
    assert X.tobytes() == alone.tobytes()


# -- the plain Python forms ----------------------------------------------------------------------
def test_plain_python_kernels_match_pinocchio_and_the_compiled_ones(rng):
    compiled = {name: getattr(K, name) for name in ("rnea", "crba", "forward_dynamics", "ee_position")}
    with pytest.MonkeyPatch.context() as patch:
        # Every compiled function of the module replaced by its Python function, so that a
        # public kernel's py_func calls plain helpers too: the code as it runs without numba.
        for name, value in list(vars(K).items()):
            if hasattr(value, "py_func"):
                patch.setattr(K, name, plain(value))
        for name in ("default", "hand_built"):
            c = case(name)
            n, P, work = c.n, c.packed, K.workspace(c.n)
            for _ in range(3):
                q, dq, u = rng.uniform(-np.pi, np.pi, n), rng.uniform(-5, 5, n), rng.uniform(-50, 50, n)
                tau, ddq, D, x = np.empty(n), np.empty(n), np.empty((n, n)), np.empty(3)
                K.rnea(P, q, dq, u, tau, work)
                K.forward_dynamics(P, q, dq, u, ddq, work)
                K.crba(P, q, D, work)
                K.ee_position(P, q, x, work)
                assert_close(tau, pin.rnea(c.model, c.data, q, dq, u), what="plain rnea")
                assert_close(ddq, pin.aba(c.model, c.data, q, dq, u), what="plain forward_dynamics")
                assert_close(D, c.reference_mass_matrix(q), what="plain crba")
                assert_close(x, c.reference_ee(q), what="plain ee_position")
                # compiled and plain run the same IEEE operations (no fastmath): equal but for
                # the last bits of sin and cos
                tau2, ddq2, D2, x2 = np.empty(n), np.empty(n), np.empty((n, n)), np.empty(3)
                compiled["rnea"](P, q, dq, u, tau2, work)
                compiled["forward_dynamics"](P, q, dq, u, ddq2, work)
                compiled["crba"](P, q, D2, work)
                compiled["ee_position"](P, q, x2, work)
                for a, b in ((tau, tau2), (ddq, ddq2), (D, D2), (x, x2)):
                    assert_close(a, b, 1e-14, what="plain vs compiled")


# -- compiled use ----------------------------------------------------------------------------------
@pytest.mark.skipif(not AVAILABLE, reason="numba is not installed")
def test_compiled_callers_allocate_nothing():
    """Called from compiled code (as the closed-loop simulator does), the kernels allocate nothing:
    the number of NRT allocations does not grow with the number of calls."""
    import numba
    from numba.core.runtime import _nrt_python, rtsys

    rnea, crba, forward_dynamics, ee_position = K.rnea, K.crba, K.forward_dynamics, K.ee_position

    @numba.njit
    def loop(P, q, dq, u, tau, ddq, D, x, work, count):
        total = 0.0
        for _ in range(count):
            rnea(P, q, dq, u, tau, work)
            crba(P, q, D, work)
            forward_dynamics(P, q, dq, u, ddq, work)
            ee_position(P, q, x, work)
            total += tau[0] + D[0, 0] + ddq[0] + x[0]
        return total

    c = case("default")
    n = c.n
    args = (c.packed, np.full(n, 0.3), np.full(n, -1.0), np.full(n, 2.0), np.empty(n), np.empty(n),
            np.empty((n, n)), np.empty(3), K.workspace(n))
    loop(*args, 1)  # compile
    was_enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        start = rtsys.get_allocation_stats().alloc
        loop(*args, 1)
        once = rtsys.get_allocation_stats().alloc
        loop(*args, 500)
        many = rtsys.get_allocation_stats().alloc
    finally:
        if not was_enabled:
            _nrt_python.memsys_disable_stats()
    assert many - once == once - start  # only the boxing of the arguments at the Python call
    # and the compiled results are the kernels' own
    tau = np.empty(n)
    K.rnea(c.packed, args[1], args[2], args[3], tau, K.workspace(n))
    np.testing.assert_array_equal(args[4], tau)
