"""The rectangle task (exosmc.RectangleTask): geometry by hand, joint references by finite
differences and forward kinematics, rest points, joint limits and refusals."""

from __future__ import annotations

import numpy as np
import pytest

import exosmc

H = 1e-4  # s, finite-difference step
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def grid(task):
    """Reference on a 1e-4 s grid over the whole task (80 001 samples, vectorised: ~50 ms)."""
    t = np.linspace(0.0, task.duration, 80001)
    return (t, *task.reference(t))


def _off_corner_times(task, rng, count, keep_away):
    t = rng.uniform(0.0, task.duration, 4 * count)
    away = np.min(np.abs(t[:, None] - task.corner_times[None, :]), axis=1) > keep_away
    return t[away][:count]


# -- geometry --------------------------------------------------------------------------------------
def test_rectangle_geometry_by_hand(task):
    W, Hgt = 0.15, 0.10
    u = np.array([0.0, 1.0, 0.0])
    v = np.array([0.5, 0.0, -1.0]) / np.sqrt(1.25)  # already orthogonal to u
    np.testing.assert_allclose(task.u, u, atol=1e-15)
    np.testing.assert_allclose(task.v, v, atol=1e-15)
    c = task.centre
    expected = [c - W / 2 * u - Hgt / 2 * v, c + W / 2 * u - Hgt / 2 * v, c + W / 2 * u + Hgt / 2 * v,
                c - W / 2 * u + Hgt / 2 * v, c - W / 2 * u - Hgt / 2 * v]
    np.testing.assert_allclose(task.corners, expected, atol=1e-15)
    # time per side proportional to its length: 0.15, 0.10, 0.15, 0.10 of a 0.5 m lap in 8 s
    np.testing.assert_allclose(task.corner_times, [0.0, 2.4, 4.0, 6.4, 8.0], atol=1e-12)
    for tc, corner in zip(task.corner_times, task.corners):
        np.testing.assert_allclose(task.position(tc), corner, atol=1e-15)


def test_default_centre_is_fk_of_posture(robot, task):
    np.testing.assert_allclose(task.centre, robot.forward_kinematics(np.radians(exosmc.task.DEFAULT_POSTURE_DEG)),
                               atol=1e-15)


def test_position_on_the_rectangle_boundary(task):
    t = np.linspace(0.0, task.duration, 4001)
    p = task.position(t)
    rel = p - task.centre
    normal = np.cross(task.u, task.v)
    np.testing.assert_allclose(rel @ normal, 0.0, atol=1e-15)  # in the plane
    a, b = rel @ task.u / (task.width / 2), rel @ task.v / (task.height / 2)
    # on the boundary: the larger normalised coordinate is 1, the other within [-1, 1]
    np.testing.assert_allclose(np.maximum(np.abs(a), np.abs(b)), 1.0, atol=1e-12)
    # counter-clockwise in (u, v): bottom (b = -1), right (a = 1), top, left
    for k, (lo, hi) in enumerate(zip(task.corner_times[:-1], task.corner_times[1:])):
        inside = (t > lo) & (t < hi)
        coord = [b, a, b, a][k][inside]
        np.testing.assert_allclose(coord, [-1.0, 1.0, 1.0, -1.0][k], atol=1e-12)
        moving = [a, b, a, b][k][inside]
        assert np.all(np.diff(moving) * [1, 1, -1, -1][k] > 0)  # monotone along each side


def test_position_time_law_is_the_quintic(task):
    """Half-way along a side s(1/2) = 1/2; at a quarter s(1/4) = 10/64 - 15/256 + 6/1024."""
    t0, t1 = task.corner_times[0], task.corner_times[1]
    a, b = task.corners[0], task.corners[1]
    for tau, s in ((0.5, 0.5), (0.25, 10 / 64 - 15 / 256 + 6 / 1024)):
        np.testing.assert_allclose(task.position(t0 + tau * (t1 - t0)), a + s * (b - a), atol=1e-15)


def test_position_is_c1_and_rests_at_corners(task):
    """Velocity by central differences is continuous: no jump between neighbours larger than
    the peak acceleration allows (quintic: max |s''| = 10 / sqrt(3) per side length / T^2), and
    one-sided velocities at each corner are ~0 from both sides (|v(h)| ~ 30 L h^2 / T^3)."""
    dt = 1e-4
    t = np.arange(0.0, task.duration + dt / 2, dt)
    velocity = np.gradient(task.position(t), dt, axis=0)
    sides = np.linalg.norm(np.diff(task.corners, axis=0), axis=1)
    durations = np.diff(task.corner_times)
    a_max = np.max(10 / np.sqrt(3) * sides / durations**2)
    jumps = np.linalg.norm(np.diff(velocity, axis=0), axis=1)
    assert jumps.max() <= 1.01 * a_max * dt
    for tc in task.corner_times:
        for side in (-1, 1):
            if 0 <= tc + side * H <= task.duration:
                v = (task.position(tc + side * H) - task.position(tc)) / (side * H)
                assert np.linalg.norm(v) < 1e-6


# -- joint references ------------------------------------------------------------------------------
def test_fk_of_q_d_lies_on_the_path(robot, task, rng):
    """At random times (almost all between IK nodes) and at the node times themselves."""
    times = np.concatenate([rng.uniform(0.0, task.duration, 150), task.corner_times,
                            np.arange(0.0, task.duration, 0.005)[::37], [task.duration]])
    q_d, _, _ = task.reference(times)
    errors = [np.linalg.norm(robot.forward_kinematics(q) - task.position(t)) for q, t in zip(q_d, times)]
    assert max(errors) < 1e-6


def test_dq_d_maps_to_the_workspace_velocity(robot, task, rng):
    """J(q_d) dq_d = d x_d / dt (central difference, error ~ h^2 / 6 |x'''| < 1e-8 m/s)."""
    for t in _off_corner_times(task, rng, 40, 2 * H):
        q_d, dq_d, _ = task.reference(t)
        fd = (task.position(t + H) - task.position(t - H)) / (2 * H)
        np.testing.assert_allclose(robot.jacobian(q_d) @ dq_d, fd, atol=1e-6)


def _fd_tolerance(third_max, f_max):
    """Central difference error bound: truncation h^2/6 max|f'''| plus rounding ~ eps |f| / h,
    with a factor 2 margin on the (estimated) third derivative and 10 on rounding."""
    return 2 * H**2 / 6 * third_max + 10 * EPS * f_max / H


def test_finite_differences_of_q_d_and_dq_d(task, grid, rng):
    """Test points stay 2h from the corners, where the third derivative jumps (each side's spline
    is clamped to second order only), so the derivative bounds are estimated away from them too:
    max |q'''| ~ 6 rad/s^3 and max |q''''| ~ 47 rad/s^4 give tolerances ~2e-8 and ~2e-7."""
    t, q, dq, ddq = grid
    spacing = t[1] - t[0]
    smooth = np.min(np.abs(t[:, None] - task.corner_times[None, :]), axis=1) > 3 * H
    keep = smooth[1:-1] & smooth[2:] & smooth[:-2]
    jerk = (np.abs(np.diff(ddq, axis=0))[1:] / spacing)[keep].max()
    snap = (np.abs(np.diff(ddq, n=2, axis=0)) / spacing**2)[keep].max()
    tol_dq = _fd_tolerance(jerk, np.abs(q).max())
    tol_ddq = _fd_tolerance(snap, np.abs(dq).max())
    assert tol_dq < 1e-7 and tol_ddq < 1e-6  # the bounds are meaningful
    for ti in _off_corner_times(task, rng, 60, 2 * H):
        q_d, dq_d, ddq_d = task.reference(ti)
        qp, dqp, _ = task.reference(ti + H)
        qm, dqm, _ = task.reference(ti - H)
        np.testing.assert_allclose((qp - qm) / (2 * H), dq_d, rtol=0, atol=tol_dq)
        np.testing.assert_allclose((dqp - dqm) / (2 * H), ddq_d, rtol=0, atol=tol_ddq)


def test_reference_rests_at_start_corners_and_end(task):
    """The splines are clamped with zero first and second derivative at every corner."""
    for tc in task.corner_times:
        _, dq_d, ddq_d = task.reference(tc)
        np.testing.assert_allclose(dq_d, 0.0, atol=1e-9)
        np.testing.assert_allclose(ddq_d, 0.0, atol=1e-8)


def test_reference_outside_the_task_holds_still(task):
    q0, _, _ = task.reference(0.0)
    q_end, _, _ = task.reference(task.duration)
    for t, q_expected in ((-1.0, q0), (task.duration + 0.5, q_end)):
        q_d, dq_d, ddq_d = task.reference(t)
        np.testing.assert_array_equal(q_d, q_expected)
        np.testing.assert_array_equal(dq_d, np.zeros(7))
        np.testing.assert_array_equal(ddq_d, np.zeros(7))
    # one lap: the end posture reaches the start point (IK is a function of x, so same posture)
    np.testing.assert_allclose(q_end, q0, atol=1e-6)


def test_scalar_and_array_reference_agree(task):
    times = np.array([0.0, 1.234, 2.4, 5.0, 8.0])
    arrays = task.reference(times)
    for k, t in enumerate(times):
        for order in range(3):
            np.testing.assert_array_equal(arrays[order][k], task.reference(t)[order])


def test_q_d_inside_joint_limits(robot, grid):
    _, q, _, _ = grid
    lower, upper = robot.joint_limits
    margin = 0.1 * 0.1  # the task refuses q_d closer than a tenth of joint_margin = 0.1 rad
    assert np.all(q > lower + margin) and np.all(q < upper - margin)


def test_other_duration_scales_time(robot):
    """The same rectangle in 4 s: same joint path at half the time, twice the speed."""
    fast = exosmc.RectangleTask(robot, duration=4.0)
    slow_t = np.array([0.7, 3.3, 6.1])
    slow = exosmc.RectangleTask(robot)
    q_s, dq_s, ddq_s = slow.reference(slow_t)
    q_f, dq_f, ddq_f = fast.reference(slow_t / 2)
    np.testing.assert_allclose(q_f, q_s, atol=1e-7)
    np.testing.assert_allclose(dq_f, 2 * dq_s, atol=1e-6)
    np.testing.assert_allclose(ddq_f, 4 * ddq_s, atol=1e-5)


# -- refusals --------------------------------------------------------------------------------------
def test_unreachable_rectangle_refused(robot):
    with pytest.raises(ValueError, match=r"task: rectangle not reachable at t = 0\.000 s"):
        exosmc.RectangleTask(robot, width=0.5, centre=[0.0, 0.0, 1.0])  # 1 m below the shoulder


def test_rectangle_past_a_joint_limit_refused(robot):
    with pytest.raises(ValueError, match=r"drives joint \d to its limit"):
        exosmc.RectangleTask(robot, width=0.5, height=0.5)


def test_larger_reachable_rectangle_accepted(robot):
    """A 0.20 m x 0.12 m rectangle is followed exactly too (IK converges along the whole lap)."""
    task = exosmc.RectangleTask(robot, width=0.2, height=0.12)
    t = np.linspace(0.0, task.duration, 97)
    q_d, _, _ = task.reference(t)
    x = np.array([robot.forward_kinematics(q) for q in q_d])
    np.testing.assert_allclose(x, task.position(t), rtol=0, atol=1e-6)


def test_rectangle_reaching_the_stretched_arm_refused(robot):
    """0.3 m x 0.3 m drives the elbow to full extension (a singularity at its limit): refused."""
    with pytest.raises(ValueError, match="not reachable"):
        exosmc.RectangleTask(robot, width=0.3, height=0.3)


@pytest.mark.parametrize(
    "options, pattern",
    [
        ({"width": 0.0}, r"task\.width = 0 is out of range; allowed: \(0, 0\.5\] m"),
        ({"width": 0.6}, r"task\.width .*\(0, 0\.5\]"),
        ({"height": -0.1}, r"task\.height .*\(0, 0\.5\]"),
        ({"duration": 0.0}, r"task\.duration .*\(0, 120\]"),
        ({"duration": 200.0}, r"task\.duration .*\(0, 120\]"),
        ({"node_spacing": 0.1}, r"task\.node_spacing .*\[1e-05, 0\.05\]"),
        ({"joint_margin": 0.6}, r"task\.joint_margin .*\[0, 0\.5\]"),
        ({"u": (1.0, 0.0, 0.0), "v": (2.0, 0.0, 0.0)}, r"must not be parallel"),
        ({"u": (0.0, 0.0, 0.0)}, r"task\.u: expected 3 finite numbers"),
        ({"centre": (0.3, 0.2)}, r"task\.centre: expected a list of 3 numbers"),
        ({"posture": np.zeros(6)}, r"task\.posture: expected 7 numbers"),
        ({"posture": np.full(7, -1.0)}, r"task\.posture: outside the joint limits"),
    ],
)
def test_out_of_range_options_refused(robot, options, pattern):
    with pytest.raises(ValueError, match=pattern):
        exosmc.RectangleTask(robot, **options)


# -- the solved nodes kept between processes -----------------------------------------------------------

@pytest.fixture
def node_cache_dir(tmp_path, monkeypatch):
    """The task's node cache in a directory of the test's own, on."""
    from exosmc import jit

    monkeypatch.setenv("EXOSMC_TASK_CACHE", "1")
    monkeypatch.setattr(jit, "cache_directory", lambda kind: tmp_path / kind)
    return tmp_path / "task"


def _references(task):
    t = np.linspace(0.0, task.duration, 2001)
    return np.concatenate([np.ravel(a) for a in task.reference(t)])


def test_a_task_from_the_cache_is_the_task_solved_afresh_bit_for_bit(robot, node_cache_dir, monkeypatch):
    from exosmc.task.ik import PositionIK

    fresh = exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05)
    assert len(list(node_cache_dir.glob("*.npy"))) == 1
    monkeypatch.setattr(PositionIK, "solve", lambda *a, **k: pytest.fail("solved again, not read from the cache"))
    steps = []
    cached = exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05, progress=lambda done, total: steps.append((done, total)))
    assert _references(cached).tobytes() == _references(fresh).tobytes()
    assert steps and steps[-1][0] == steps[-1][1]  # the progress still ends


def test_another_task_or_robot_is_solved_afresh(robot, node_cache_dir):
    exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05)
    exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05, width=0.12)
    heavier = robot.with_parameters(robot.params.replace_link(0, mass=robot.params.links[0].mass + 1.0))
    exosmc.RectangleTask(heavier, duration=2.0, node_spacing=0.05)  # the IK does not use masses, but the key is all the robot
    assert len(list(node_cache_dir.glob("*.npy"))) == 3


def test_a_damaged_cache_file_is_solved_afresh_and_written_again(robot, node_cache_dir):
    fresh = exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05)
    (path,) = node_cache_dir.glob("*.npy")
    for damage in (b"not an array", np.lib.format.MAGIC_PREFIX):
        path.write_bytes(damage)
        again = exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05)
        assert _references(again).tobytes() == _references(fresh).tobytes()
        assert np.load(path).shape[1] == robot.n  # written again, whole
    np.save(path, np.full(np.load(path).shape, np.nan))
    assert _references(exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05)).tobytes() == _references(fresh).tobytes()


def test_the_cache_can_be_turned_off(robot, node_cache_dir, monkeypatch):
    monkeypatch.setenv("EXOSMC_TASK_CACHE", "0")
    exosmc.RectangleTask(robot, duration=2.0, node_spacing=0.05)
    assert not node_cache_dir.exists()
