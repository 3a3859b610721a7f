"""Runs side by side: the vector kernels (the rigid body, the torque parts' lane forms, the
selections) equal the scalar ones bit for bit, and a run gives the same bits whatever its lane, the
lane width, the batch it is in and the order of the batches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import exosmc
from exosmc.control import registry
from exosmc.experiments.campaign import Campaign
from exosmc.experiments.campaign.worker import Run, prepared
from exosmc.model import rbd_kernels
from exosmc.plant import kernels as plant_kernels
from exosmc.sim import Fault
from exosmc.sim.batch import DEFAULT_LANES
from exosmc.simd import WIDTH
from tiers import slow_but

DURATION = 3.0


def _models(robot, rng, count):
    """``count`` packed models: the robot's with every mass, centre of mass and inertia perturbed."""
    base = robot.tables
    out = []
    for _ in range(count):
        m = base.copy()
        m[:-1, 12:26] *= 1.0 + 0.2 * rng.standard_normal((base.shape[0] - 1, 14))
        out.append(np.ascontiguousarray(m))
    return out


@pytest.mark.slow
def test_forward_dynamics_over_lanes_equals_each_lane_alone(robot):
    """The same kernel given (., WIDTH) lane arrays: each lane's ddq equal, bit for bit, to the kernel on
    that lane's arrays alone (AVX arithmetic is IEEE per lane; sines and cosines lane by lane)."""
    rng = np.random.default_rng(19)
    n = robot.n
    models = _models(robot, rng, WIDTH)
    stacked = plant_kernels.lane_models(models)[0]
    q, dq, tau = (rng.standard_normal((n, WIDTH)) * scale for scale in (1.0, 3.0, 20.0))
    ddq = np.zeros((n, WIDTH))
    rbd_kernels.forward_dynamics(stacked, q, dq, tau, ddq, np.zeros((rbd_kernels.workspace_size(n), WIDTH)))
    for lane in range(WIDTH):
        alone = np.zeros(n)
        rbd_kernels.forward_dynamics(models[lane], q[:, lane].copy(), dq[:, lane].copy(), tau[:, lane].copy(), alone,
                                     rbd_kernels.workspace(n))
        assert np.array_equal(alone, ddq[:, lane]), lane
    # and against Pinocchio's aba on lane 0's model (the robot's own, unperturbed): the same physics
    stacked = plant_kernels.lane_models([robot.tables] * WIDTH)[0]
    rbd_kernels.forward_dynamics(stacked, q, dq, tau, ddq, np.zeros((rbd_kernels.workspace_size(n), WIDTH)))
    np.testing.assert_allclose(ddq[:, 2], robot.forward_dynamics(q[:, 2], dq[:, 2], tau[:, 2]), rtol=1e-10,
                               atol=1e-10)


@pytest.mark.slow
def test_a_lane_with_a_non_positive_mass_matrix_gives_nan_in_that_lane_only(robot):
    """A lane whose D(q) is not positive definite (a negative mass) gets NaN, as the scalar kernel
    does; the other lanes are untouched."""
    rng = np.random.default_rng(3)
    n = robot.n
    models = _models(robot, rng, WIDTH)
    models[1] = models[1].copy()
    models[1][:-1, 12] = -5.0
    models[1][:-1, 25] = 0.0
    stacked = plant_kernels.lane_models(models)[0]
    q, dq, tau = rng.standard_normal((3, n, WIDTH))
    ddq = np.zeros((n, WIDTH))
    rbd_kernels.forward_dynamics(stacked, q, dq, tau, ddq, np.zeros((rbd_kernels.workspace_size(n), WIDTH)))
    assert np.isnan(ddq[:, 1]).any()
    for lane in (0, 2, 3):
        alone = np.zeros(n)
        rbd_kernels.forward_dynamics(models[lane], q[:, lane].copy(), dq[:, lane].copy(), tau[:, lane].copy(), alone,
                                     rbd_kernels.workspace(n))
        assert np.array_equal(alone, ddq[:, lane])


def test_lane_models_pads_a_group_with_the_last_model(robot):
    models = _models(robot, np.random.default_rng(0), WIDTH + 1)  # one lane into a second group
    stacked = plant_kernels.lane_models(models)
    assert stacked.shape == (2, robot.n + 1, 26, WIDTH) and not stacked.flags.writeable
    for lane in range(2 * WIDTH):
        assert np.array_equal(stacked[lane // WIDTH, :, :, lane % WIDTH], models[min(lane, WIDTH)])


#: Values that meet every branch of the parts and the selections: signed zeros, tiny and huge,
#: infinite and NaN.
_EDGES = np.array([0.0, -0.0, 1e-300, -1e-300, 0.5, -0.5, 2.0, -3.0, 40.0, -40.0, 1e300, -1e300, np.inf, -np.inf, np.nan])


def _edgy(rng, shape):
    values = rng.standard_normal(shape) * rng.choice([1e-3, 1.0, 30.0], shape)
    spots = rng.random(shape) < 0.3
    values[spots] = rng.choice(_EDGES, spots.sum())
    return values


def test_the_selections_over_lanes_equal_the_scalar_ones_bit_for_bit():
    """where_positive and plus_nonzero on vectors: each lane the scalar branch's bits (NaN not > 0,
    NaN != 0; a -0.0 kept where 0.0 is not added), compiled and interpreted."""
    import numba

    from exosmc.simd import get, plus_nonzero, put, where_positive

    def combine(s, u, t, out):
        for i in range(s.shape[0]):
            put(out, i, where_positive(get(s, i), plus_nonzero(get(u, i), get(t, i)), get(t, i) - 1.0))

    compiled = numba.njit(combine)
    rng = np.random.default_rng(8)
    s, u, t = (_edgy(rng, (40, WIDTH)) for _ in range(3))
    t[::3] = 0.0
    u[::5] = -0.0
    lanes, interpreted = np.empty((40, WIDTH)), np.empty((40, WIDTH))
    compiled(s, u, t, lanes)
    combine(s, u, t, interpreted)
    for j in range(WIDTH):
        alone = np.empty(40)
        compiled(*(np.ascontiguousarray(a[:, j]) for a in (s, u, t)), alone)
        by_branch = [(u[i, j] + t[i, j] if t[i, j] != 0.0 else u[i, j]) if s[i, j] > 0.0 else t[i, j] - 1.0
                     for i in range(40)]
        assert alone.tobytes() == np.ascontiguousarray(lanes[:, j]).tobytes() == np.array(by_branch).tobytes()
        assert alone.tobytes() == np.ascontiguousarray(interpreted[:, j]).tobytes()


@pytest.mark.parametrize("kind", ["friction", "hard_stops"])
def test_a_parts_lane_form_equals_its_kernel_on_each_lane_bit_for_bit(kind):
    """The plant step runs friction and the end stops over groups of lanes from their lane tables
    (the same source as their kernels): each lane's torque is the kernel's on that lane alone, at
    signed zeros, inside and beyond the stops, at inf and NaN; the end stops are also the law of
    their docstring written here with branches."""
    from exosmc.plant.parts.friction import friction_lanes, friction_part
    from exosmc.plant.parts.hard_stops import hard_stop_part, hard_stop_torque
    from exosmc.packing import pack

    rng = np.random.default_rng(21)
    n = 7
    q, dq = _edgy(rng, (n, WIDTH)), _edgy(rng, (n, WIDTH))
    if kind == "friction":
        # smoothing velocities in (0, 1], as JointFriction allows
        tables = [np.stack([rng.uniform(0, 2, n), rng.uniform(0, 3, n), rng.uniform(1e-3, 1, n)]) for _ in range(WIDTH)]
    else:
        tables = [np.stack([rng.uniform(-1, 0, n), rng.uniform(0, 1, n), rng.choice([0.0, 500.0], n),
                            rng.choice([0.0, 2.0], n)]) for _ in range(WIDTH)]
        q[:, 0] = [5.0, -5.0, 0.5, -0.5, 2.0, -2.0, 0.0]  # beyond both limits and inside, a lane of them
    lane_table = np.zeros((4, n, WIDTH))
    for j, table in enumerate(tables):
        lane_table[:len(table), :, j] = table
    out = np.full((n, WIDTH), np.nan)
    if kind == "friction":
        friction_lanes(lane_table, dq, out)
    else:
        hard_stop_torque(lane_table, q, dq, out)
    kernel = friction_part if kind == "friction" else hard_stop_part
    for j, table in enumerate(tables):
        alone = np.full(n, np.nan)
        kernel(pack(table), np.zeros(1), 0.0, q[:, j].copy(), dq[:, j].copy(), alone)
        assert alone.tobytes() == np.ascontiguousarray(out[:, j]).tobytes(), j
        if kind == "hard_stops":
            law = np.zeros(n)
            for i in range(n):  # in Python floats
                lower, upper, stiffness, damping = (float(v) for v in table[:, i])
                qi, dqi = float(q[i, j]), float(dq[i, j])
                if stiffness > 0.0:
                    if qi - upper > 0.0:
                        push = stiffness * (qi - upper) + damping * dqi
                        law[i] = -push if push > 0.0 else 0.0
                    elif lower - qi > 0.0:
                        push = stiffness * (lower - qi) - damping * dqi
                        law[i] = push if push > 0.0 else 0.0
            assert law.tobytes() == alone.tobytes(), j


def test_the_plant_steps_work_holds_the_lane_tables_of_the_parts_with_a_lane_form(robot):
    """A device plant's friction and end stops run in their lane form, their lane tables the lanes'
    own (a group's unused lanes repeating the last lane's); a part of your own runs lane by lane."""
    from exosmc.packing import unpack
    from exosmc.plant.slots import no_torque

    plants = [exosmc.make_plant(robot, "device", rng=seed) for seed in range(WIDTH + 1)]
    parts = [p.kernel().parts for p in plants]
    kernels = [kernel for kernel, _, _ in parts[0]] + [no_torque]
    params = [[lane[p][1] for lane in parts] for p in range(len(parts[0]))] + [[np.zeros(1)] * len(plants)]
    _, _, _, tables, forms = plant_kernels.workspace(len(plants), robot.n, kernels, params)
    assert list(forms[:3]) == [plant_kernels.LANE_FORMS.get(k, (plant_kernels.BY_LANE,))[0] for k in kernels]
    assert forms[2] == plant_kernels.BY_LANE
    assert sorted(forms[:2]) == sorted([plant_kernels.FRICTION_FORM, plant_kernels.HARD_STOP_FORM])
    for p in range(2):
        rows = plant_kernels.LANE_FORMS[kernels[p]][1]
        for lane in range(2 * WIDTH):
            own = unpack(params[p][min(lane, len(plants) - 1)])[0]
            assert np.array_equal(tables[p, lane // WIDTH, :rows, :, lane % WIDTH], own)


def _population(scenario: str, controller: str, runs: int, seed: int = 2023):
    """``runs`` runs of a campaign on ``scenario`` (its default distributions): plants, generators
    and components, as a campaign worker builds them; faults in some runs and not others."""
    campaign = Campaign.create(seed=seed, controllers=[controller], scenario=scenario)
    _, base = prepared(campaign.record())
    built = [Run.build(campaign, r, base) for r in range(runs)]
    plants, rngs, per_run = [], [], []
    for r in built:
        k = r.keywords()
        components = k["components"]
        components["options"] = dataclasses.replace(components["options"], duration=DURATION)
        if r.run % 3 == 1:  # a drive fault in one run of three, an encoder fault in another
            components["faults"] = [Fault("actuator-loss", 2, 0.8, 0.5, 0.0)]
        elif r.run % 3 == 2:
            components["faults"] = [Fault("encoder-bias", 4, 1.2, 0.6, 0.02)]
        plants.append(r.setup.plant)
        rngs.append(k["rng"])
        per_run.append(components)
    return base, plants, rngs, per_run


def _copy(generator):
    if generator is None:
        return None
    twin = np.random.Generator(type(generator.bit_generator)())
    twin.bit_generator.state = generator.bit_generator.state
    return twin


def _same(a, b) -> None:
    assert a.status == b.status and a.stop_time == b.stop_time and a.message == b.message
    for name in ("t", "q", "dq", "tau", "q_meas", "dq_meas", "tau_cmd"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.counters == b.counters
    assert a.events == b.events
    assert set(a.signals) == set(b.signals)
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name], equal_nan=True), name


@pytest.mark.parametrize("scenario", slow_but(["nominal", "paper", "device"], "paper"))
@pytest.mark.parametrize("name", slow_but(registry.builtin_names(), "ppf-ftsmc"))
def test_a_run_gives_the_same_bits_in_any_lane_width_and_order(scenario, name):
    """Seven runs of a campaign (faults in some, stops and divergences where the law has them),
    alone and in batches of widths 1, 3 and the default, in order and reversed: every run equal
    bit for bit to itself alone."""
    base, plants, rngs, per_run = _population(scenario, name, 7)
    controller = base.controller(name)
    options = per_run[0]["options"]
    alone = []
    for plant, rng, own in zip(plants, rngs, per_run):
        keywords = {k: v for k, v in own.items() if k != "options"}
        alone.append(exosmc.simulate(plant, controller, base.task, options=own["options"], rng=_copy(rng),
                                     **keywords))
    for width in (1, 3, DEFAULT_LANES):
        for order in (list(range(7)), list(range(6, -1, -1))):
            batch = exosmc.simulate_batch([plants[i] for i in order], controller, base.task,
                                          rngs=[_copy(rngs[i]) for i in order], per_run=[per_run[i] for i in order],
                                          options=options, lanes=width, workers=1)
            for i, result in zip(order, batch):
                _same(alone[i], result)


def test_lanes_that_stop_early_are_masked_while_the_others_go_on(robot, task):
    """A batch mixing runs that diverge (a drive spike, at two times), that a safety monitor stops
    and that go to their end: each with its own status and stop time, equal to itself alone."""
    from exosmc.sim.safety import SafetyMonitor

    plant = exosmc.make_plant(robot, "paper", rng=2)
    controller = exosmc.make_controller("conventional-smc", robot)
    spike = [Fault("actuator-spike", 7, 0.5, 1.0, 500.0)]
    late = [Fault("actuator-spike", 7, 1.2, 1.0, 500.0)]
    per_run = [{}, {"safety": SafetyMonitor(max_error=0.002)}, {"faults": spike}, {}, {"faults": late},
               {"safety": SafetyMonitor(max_error=0.02)}]
    options = exosmc.SimOptions(duration=2.0, on_divergence="return")
    alone = [exosmc.simulate(plant, controller, task, options=options, **own) for own in per_run]
    statuses = [r.status for r in alone]
    assert {"ok", "diverged", "protective-stop"} <= set(statuses), statuses
    assert len({len(r.t) for r in alone}) >= 3
    for width in (2, 6):
        batch = exosmc.simulate_batch([plant] * len(per_run), controller, task, per_run=per_run, options=options,
                                      lanes=width, workers=1)
        for a, b in zip(alone, batch):
            _same(a, b)


def test_a_lean_record_keeps_q_and_tau_of_the_full_one_and_nothing_else(robot, task):
    """lean_record=True (a campaign's rows): q and tau equal, bit for bit, to the full record's,
    whatever stops the runs; the other records have no samples; no Result is made without them."""
    plant = exosmc.make_plant(robot, "paper", rng=4)
    controller = exosmc.make_controller("ppf-ftsmc", robot)
    spike = [Fault("actuator-spike", 7, 0.3, 1.0, 500.0)]
    per_run = [{}, {"faults": spike}, {}]
    options = exosmc.SimOptions(duration=0.6, on_divergence="return")

    def keep(i, prepared_run, lane):
        return lane.end, tuple(np.array(r) for r in lane.record)

    full, lean = (exosmc.simulate_batch([plant] * 3, controller, task, per_run=per_run, options=options, lanes=3,
                                        workers=1, finish_run=keep, lean_record=flag) for flag in (False, True))
    assert len({end for end, _ in full}) == 2  # one run diverged, two went on
    for (end_f, record_f), (end_l, record_l) in zip(full, lean):
        assert end_f == end_l
        upto = end_f[1]  # the rows written (past a run's end a record is not)
        for i in (0, 5):
            assert np.array_equal(record_f[i][:upto], record_l[i][:upto])
        assert all(record_l[i].shape[0] == 0 for i in (1, 2, 3, 4, 6))
        assert all(record_f[i].shape[0] == record_f[0].shape[0] for i in (1, 2, 3, 4, 6))
    with pytest.raises(ValueError, match="lean_record=True needs a finish_run"):
        exosmc.simulate_batch([plant], controller, task, options=options, lean_record=True)


def test_simulate_batch_checks_its_lane_width(robot, task):
    plant = exosmc.make_plant(robot, "nominal")
    controller = exosmc.make_controller("computed-torque", robot)
    for bad in (0, 257, 2.5, True):
        with pytest.raises(ValueError, match=r"lanes = .* allowed: integers in \[1, 256\]"):
            exosmc.simulate_batch([plant], controller, task, lanes=bad, duration=0.01)


@pytest.mark.parametrize("scenario", ["paper", "device"])
@pytest.mark.slow
def test_a_campaign_row_from_its_lane_equals_the_row_from_its_whole_result(scenario):
    """The rows a worker makes in lanes, without a Result (lane_row), against the rows made by
    simulate and Result.metrics (what --only does), for every built-in controller: equal, every
    cell, with runs that stop early among them on the device."""
    from exosmc.experiments.campaign.worker import rows_alone, run_share

    campaign = Campaign.create(seed=7, controllers=list(registry.builtin_names()), scenario=scenario)
    record = campaign.record()
    runs = [0, 1, 2, 3]
    share = run_share(record, [(r, list(campaign.controllers)) for r in runs])["rows"]
    alone = [row for r in runs for row in rows_alone(record, r)]
    key = lambda row: (row["run"], row["controller"])  # noqa: E731
    assert sorted(share, key=key) == sorted(alone, key=key)
    if scenario == "device":
        assert any(row["status"] != "ok" for row in share)


def test_one_compiled_controller_on_two_threads_gives_each_run_its_own_bits(robot, task):
    """Issue 24, item 8: two threads running one controller gave two "ok" runs off by 8e-3 rad. A
    compiled law now runs on arrays of each run's own: the same bits as each run alone."""
    import threading

    plants = [exosmc.make_plant(robot, "paper", rng=s) for s in (1, 2)]
    controller = exosmc.make_controller("ppf-ftsmc", robot)
    alone = [exosmc.simulate(p, controller, task, duration=2.0) for p in plants]
    for _ in range(3):
        out = [None, None]

        def go(i):
            out[i] = exosmc.simulate(plants[i], controller, task, duration=2.0)

        threads = [threading.Thread(target=go, args=(i,)) for i in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        for a, b in zip(alone, out):
            _same(a, b)


def test_a_python_controller_on_a_second_thread_is_refused(robot, task):
    """A Python controller holds its run's state in itself: a second thread running it while a
    first does is refused in one line, and the first run is untouched."""
    import threading

    started, release = threading.Event(), threading.Event()

    class Slow:
        name = "slow"

        def reset(self):
            pass

        def torque(self, t, q, dq, q_d, dq_d, ddq_d):
            started.set()
            release.wait(10.0)
            return np.zeros(7)

    controller = Slow()
    plant = exosmc.make_plant(robot, "nominal")
    first: dict = {}

    def go():
        with pytest.warns(exosmc.sim.loop.ReferenceLoopWarning):
            first["result"] = exosmc.simulate(plant, controller, task, duration=0.005)

    thread = threading.Thread(target=go)
    thread.start()
    assert started.wait(10.0)
    try:
        with pytest.raises(RuntimeError, match="controller 'slow' is running on another thread"):
            exosmc.simulate(plant, controller, task, duration=0.005)
    finally:
        release.set()
        thread.join()
    assert first["result"].status == "ok"
    with pytest.warns(exosmc.sim.loop.ReferenceLoopWarning):  # free again once the first run ended
        assert exosmc.simulate(plant, controller, task, duration=0.005).status == "ok"
