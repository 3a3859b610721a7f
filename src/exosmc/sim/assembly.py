"""A run's components packed into the slots of the closed loop (:mod:`exosmc.sim.slots`), runs
side by side in lanes, and the loop run over them in chunks.

:func:`assemble` asks each component for its slot (a kernel, read-only parameters and a state made
fresh for this run) or, for one without a kernel, wraps it in its adapter
(:mod:`exosmc.sim.adapters`, :mod:`exosmc.plant.adapters`); the run then takes the compiled body
when every slot is a kernel, and the same body interpreted otherwise (or when asked).
:class:`Lanes` lays the slots of runs that share their kernels (:func:`batch_key`) side by side: a
lane axis on every state and record, each lane's parameters and states as rows of one array
(:func:`exosmc.packing.lane_rows`, so every kernel gets exactly its own arrays), the true rigid
bodies over groups of WIDTH lanes. :func:`run` calls the body a chunk of samples at a time, with a
safe point for Ctrl-C and the progress between chunks; :meth:`Lanes.lane` reads one run back.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numba.core.errors import NumbaExperimentalFeatureWarning

from exosmc.control.kernel import HasKernel, LawKernel
from exosmc.failures import ComponentError, calling
from exosmc.interrupts import checkpoint
from exosmc.jit import python_function, ready
from exosmc.packing import lane_rows, pack, row
from exosmc.plant import kernels as plant_kernels
from exosmc.plant.adapters import interpreted_plant_step, plant_step_adapter
from exosmc.plant.kernels import no_perturbation, pack_perturbation
from exosmc.plant.slots import no_torque, padded_parts
from exosmc.sim import closed_loop as body
from exosmc.sim.adapters import LawAdapter, MonitorAdapter, actuator_adapter, sensor_adapter
from exosmc.sim.closed_loop import GOING, LOOP_STATE
from exosmc.sim.safety import SafetyMonitor
from exosmc.sim.slots import MONITORS, no_monitor, no_safety
from exosmc.sim.torque_sensor import feedback_slot_of, torque_table

#: Samples per call of the compiled body: progress is reported and Ctrl-C is seen between calls.
COMPILED_CHUNK = 4096
#: Samples per call of the interpreted body (a fraction of a second at its speed).
REFERENCE_CHUNK = 256

_NOTHING = pack(0.0)
#: Where a slot's state is in the body's ``states`` (see :func:`exosmc.sim.closed_loop.closed_loop`).
STATE_PLACES = {"law": 0, "safety": 6, "actuator": 8, "loop": 13}


@dataclass
class Assembly:
    """One run's slots, before it runs in :class:`Lanes`.

    ``slots``, ``params``, ``states`` and ``buffers`` are one lane's part of the body's arguments
    (:func:`exosmc.sim.closed_loop.closed_loop`), without the lane axis; ``why_not`` names the first
    component without a kernel (None: every slot has one); ``compiled`` whether the compiled body
    runs.
    """

    slots: tuple
    params: tuple
    states: tuple
    grid: tuple
    reference: tuple
    buffers: tuple
    dt: float
    max_speed: float
    why_not: str | None
    compiled: bool = False
    law_adapter: LawAdapter | None = None
    #: The monitors in their places (a kernel one, or the adapter of a Python one): which stopped a run.
    monitors: list = field(default_factory=list)
    #: The controller's own (state, signals, previous torque, work), written back after a single run.
    own_law: tuple | None = None
    #: What the plant keeps for this run (a MuJoCo plant's session: its data and records), or None.
    plant_session: object = None


def why_not_compiled(plant, controller, components: dict) -> str | None:
    """Why the run cannot take the compiled body (one line naming the first component without a
    kernel), or None."""
    if not (isinstance(controller, HasKernel) and controller.law_kernel.compiled):
        return (f"controller {getattr(controller, 'name', '?')!r} ({type(controller).__name__}) has no compiled "
                "law kernel")
    if not callable(getattr(plant, "kernel_blocker", None)):
        return f"the plant ({type(plant).__name__}) has no compiled kernel"
    reason = plant.kernel_blocker()
    if reason is not None:
        return reason
    if not callable(getattr(components["sensor"], "slot", None)):
        return f"sensor {type(components['sensor']).__name__} has no compiled kernel"
    if not callable(getattr(components["actuator"], "slot", None)):
        return f"actuator {type(components['actuator']).__name__} has no compiled kernel"
    monitors = components.get("monitors", ())
    for monitor in monitors:
        if not callable(getattr(monitor, "slot", None)):
            return f"monitor {type(monitor).__name__} has no compiled kernel"
    if len(monitors) > MONITORS:
        return f"{len(monitors)} monitors; the compiled loop takes at most {MONITORS}"
    return None


def _law(controller, run, own_arrays: bool):
    """(kernel, model, gains, (state, signals, applied, work), adapter or None, the controller's own
    arrays or None). A compiled law always runs on arrays of its own, made from its initial state,
    so that runs of one controller on several threads never read each other's; ``own_arrays``: the
    controller's arrays are given back, to receive the run's final state."""
    n = run.n
    if isinstance(controller, HasKernel) and controller.law_kernel.compiled:
        k: LawKernel = controller.law_kernel
        start = controller.initial_state(n) if callable(getattr(controller, "initial_state", None)) else k.state
        own = (k.state, k.signals, k.applied, k.work) if own_arrays else None
        return ready(k.function), k.model, k.gains, k.run_arrays(start), None, own
    adapter = LawAdapter(controller, n, run.samples, run.dt)
    nominal = getattr(controller, "robot", None)
    model = nominal.tables if nominal is not None else np.zeros((n + 1, 26))
    arrays = (np.zeros(1), np.zeros((0, n)), np.zeros(n), np.zeros(1))
    return adapter, _frozen(model), _frozen(np.zeros((0, n))), arrays, adapter, None


def _frozen(array: np.ndarray) -> np.ndarray:
    """A read-only contiguous float64 view of ``array`` (the caller's array keeps its flags)."""
    view = np.ascontiguousarray(array, dtype=float).view()
    view.setflags(write=False)
    return view


def _sensor(sensor, run):
    """(sensor slot, feedback slot): the sensor's (its kernel, or its adapter after ``reset``), then
    its feedback slot if it has one, else the law's own command."""
    if callable(getattr(sensor, "slot", None)):
        found = sensor.slot(run)
    else:
        with calling(f"sensor {type(sensor).__name__} reset()"):
            sensor.reset(run.n, run.rng)
        found = sensor_adapter(sensor), _NOTHING, np.zeros(1)
    if callable(getattr(sensor, "feedback_slot", None)):
        return found, sensor.feedback_slot(run)
    return found, feedback_slot_of(torque_table(run.n), np.zeros((1, run.n)), run.n)


def _actuator(actuator, run):
    if callable(getattr(actuator, "slot", None)):
        return actuator.slot(run)
    with calling(f"actuator {type(actuator).__name__} reset()"):
        actuator.reset(run.n, run.rng)
    return actuator_adapter(actuator), _NOTHING, np.zeros(1)


def _safety(safety, run):
    if safety is None:
        return (ready(no_safety), _NOTHING, np.zeros(1)), np.zeros(1)
    return safety.slot(run), np.zeros(SafetyMonitor.work_size(run.n))


def _monitors(monitors, run):
    """(kernels, params, states, objects), padded to MONITORS (in the reference mode more may run);
    ``objects`` the monitor or its adapter, in order (which one stopped a run)."""
    kernels, params, states, objects = [], [], [], []
    for monitor in monitors:
        if callable(getattr(monitor, "slot", None)):
            kernel, p, s = monitor.slot(run)
            objects.append(monitor)
        else:
            with calling(f"monitor {type(monitor).__name__} reset()"):
                monitor.reset()
            kernel, p, s = MonitorAdapter(monitor), _NOTHING, np.zeros(1)
            objects.append(kernel)
        kernels.append(kernel)
        params.append(p)
        states.append(s)
    while len(kernels) < MONITORS:
        kernels.append(ready(no_monitor))
        params.append(_NOTHING)
        states.append(np.zeros(1))
    return tuple(kernels), tuple(params), tuple(states), objects


def _plant(plant, run):
    """(plant step, model, parts (kernels, params, states), tau_p, step state, session): the plant's
    slot for one run (its scratch is the lanes'); ``session`` is what a plant with a step of its
    own keeps for the run (its MuJoCo data), else None."""
    n, substeps = run.n, run.substeps
    state = np.zeros(plant_kernels.step_state_size(n, substeps))
    if callable(getattr(plant, "step_slot", None)):  # a plant with a step of its own (on MuJoCo)
        step, state, session = plant.step_slot(run)
        pk = plant.kernel()
        return step, pk.model, padded_parts([]), pk.perturbation, state, session
    if not callable(getattr(plant, "kernel", None)):  # a plant that is only acceleration(t, q, dq, tau)
        parts = padded_parts([])
        return plant_step_adapter(plant), plant.robot.tables, parts, pack_perturbation(*no_perturbation(n)), state, None
    compiled = plant.kernel_blocker() is None
    pk = plant.kernel()
    listed = [(kernel, params, np.zeros(size)) for kernel, params, size in pk.parts]
    if len(listed) > len(padded_parts([])[0]):  # more than the compiled loop's places: interpreted, as a list
        kernels, params, states = (tuple(x) for x in zip(*listed))
        parts = (kernels, params, states)
    else:
        parts = padded_parts(listed)
    step = ready(plant_kernels.plant_step) if compiled else interpreted_plant_step
    return step, pk.model, parts, pk.perturbation, state, None


def assemble(plant, controller, components: dict, run, grid: tuple, start: tuple, options,
             own_law_arrays: bool = True):
    """The run's :class:`Assembly` (its slots; it runs in :class:`Lanes`, alone or beside others).

    components : ``sensor``, ``actuator``, ``safety``, ``monitors``; run : its
    :class:`~exosmc.sim.slots.RunFacts`; grid : (times, q_d, dq_d, ddq_d); start : (q0, dq0);
    options : its :class:`~exosmc.sim.SimOptions`; own_law_arrays : the law's final state, signals
    and previous torque are copied back into the controller's own arrays after the run (a single
    run, so the controller reads it back), or not (a run of a batch).
    """
    law, nominal, gains, law_arrays, adapter, own = _law(controller, run, own_law_arrays)
    sensor, feedback = _sensor(components["sensor"], run)
    actuator = _actuator(components["actuator"], run)
    safety, safety_work = _safety(components.get("safety"), run)
    monitor_kernels, monitor_params, monitor_states, monitor_objects = _monitors(components.get("monitors", ()),
                                                                                 run)
    step, model, (part_kernels, part_params, part_states), tau_p, plant_state, session = _plant(plant, run)
    why_not = why_not_compiled(plant, controller, components)
    law_state, signals, applied, law_work = law_arrays
    slots = (law, sensor[0], feedback[0], safety[0], actuator[0], step, part_kernels, monitor_kernels)
    params = (nominal, gains, sensor[1], feedback[1], safety[1], actuator[1], model, part_params, tau_p,
              monitor_params)
    states = (law_state, signals, applied, law_work, sensor[2], feedback[2], safety[2], safety_work, actuator[2],
              plant_state, part_states, None, monitor_states, np.zeros(LOOP_STATE))
    q0, dq0 = start
    if callable(getattr(session, "start", None)):  # a plant that keeps a state of its own places it now
        session.start(np.array(q0, dtype=float), np.array(dq0, dtype=float))
    buffers = (np.array(q0, dtype=float), np.array(dq0, dtype=float), np.zeros(n := run.n), np.zeros(n), np.zeros(n),
               np.zeros((run.substeps, 3, n)), np.zeros(run.readings))
    return Assembly(slots, params, states, tuple(_frozen(a) for a in grid), grid, buffers, float(run.dt),
                    float(options.max_speed), why_not, law_adapter=adapter, monitors=monitor_objects,
                    own_law=own, plant_session=session)


def batch_key(assembly: Assembly) -> tuple:
    """What runs must share to run as lanes of one call: every slot's kernel, the mode, the sample
    grid (the same reference arrays), dt and the divergence bound."""
    law, sensor, feedback, safety, actuator, step, parts, monitors = assembly.slots
    return (assembly.compiled, *(id(k) for k in (law, sensor, feedback, safety, actuator, step)),
            tuple(id(k) for k in parts), tuple(id(k) for k in monitors), assembly.grid[0].shape[0],
            *(id(r) for r in assembly.reference[1:]), assembly.dt, assembly.max_speed, assembly.buffers[5].shape,
            assembly.buffers[6].shape, assembly.params[1].shape, assembly.states[1].shape, assembly.states[0].shape,
            assembly.states[3].shape, assembly.states[9].shape)


def _stacked(arrays) -> np.ndarray:
    return np.ascontiguousarray(np.stack(arrays))


class Lanes:
    """Runs side by side in one call of the body: every run's slot arrays with a lane axis.

    Parameters
    ----------
    assemblies : list of Assembly
        The runs, with one :func:`batch_key` (ValueError otherwise).
    lean_record : bool
        Record q and tau only (what a campaign's row reads): the other five records have no
        samples, and the body does not write them.
    """

    def __init__(self, assemblies: list, lean_record: bool = False):
        if not assemblies:
            raise ValueError("Lanes: no runs")
        key = batch_key(assemblies[0])
        for a in assemblies[1:]:
            if batch_key(a) != key:
                raise ValueError("Lanes: the runs do not share their kernels, sample grid and options")
        self.assemblies = list(assemblies)
        first = assemblies[0]
        self.compiled, self.slots, self.grid, self.reference = first.compiled, first.slots, first.grid, first.reference
        self.dt, self.max_speed = first.dt, first.max_speed
        count = len(assemblies)
        n = first.buffers[0].shape[0]
        m = first.grid[0].shape[0]
        column = list(zip(*(a.params for a in assemblies)))
        parts = list(zip(*(a.params[7] for a in assemblies)))
        monitors = list(zip(*(a.params[9] for a in assemblies)))
        self.params = (first.params[0], first.params[1], *(lane_rows(c, writable=False) for c in column[2:6]),
                       plant_kernels.lane_models(column[6]), tuple(lane_rows(c, writable=False) for c in parts),
                       lane_rows(column[8], writable=False), tuple(lane_rows(c, writable=False) for c in monitors),
                       np.array([_in_use(first.slots[6], no_torque), _in_use(first.slots[7], no_monitor)]))
        column = list(zip(*(a.states for a in assemblies)))
        self.states = (_stacked(column[0]), _stacked(column[1]), _stacked(column[2]), _stacked(column[3]),
                       *(lane_rows(c) for c in column[4:9]), _stacked(column[9]),
                       tuple(lane_rows(c) for c in zip(*column[10])),
                       plant_kernels.workspace(count, n, first.slots[6][:self.params[10][0]], parts),
                       tuple(lane_rows(c) for c in zip(*column[12])), _stacked(column[13]))
        signals = first.states[1].shape[0]
        kept = 0 if lean_record else m  # the samples of the records other than q and tau
        self.record = (np.empty((count, m, n)), *(np.empty((count, kept, n)) for _ in range(4)), np.empty((count, m, n)),
                       np.full((count, kept, signals, n), np.nan))
        self.buffers = tuple(_stacked([a.buffers[i] for a in assemblies]) for i in range(7))
        for l, a in enumerate(assemblies):  # a plant that measures its interaction writes it into its lane's row
            if callable(getattr(a.plant_session, "bind_readings", None)):
                a.plant_session.bind_readings(self.buffers[6][l])
        self.live = np.ones(count)
        self.ends = np.zeros((count, 2), dtype=np.int64)
        #: lane -> the ComponentError that ended it (code COMPONENT_FAILED; reference mode only)
        self.failures: dict = {}

    def __len__(self) -> int:
        return len(self.assemblies)

    def lane(self, l: int) -> "LaneView":
        """Run l as it ended: its final states, buffers and record (views into the lanes)."""
        return LaneView(self, l)


@dataclass
class LaneView:
    """One run of :class:`Lanes` after the call, read as a single run's :class:`Assembly` is."""

    lanes: Lanes
    l: int

    @property
    def assembly(self) -> Assembly:
        return self.lanes.assemblies[self.l]

    @property
    def buffers(self) -> tuple:
        return tuple(b[self.l] for b in self.lanes.buffers)

    @property
    def record(self) -> tuple:
        return tuple(r[self.l] for r in self.lanes.record)

    @property
    def reference(self) -> tuple:
        return self.lanes.reference

    @property
    def law_adapter(self):
        return self.assembly.law_adapter

    @property
    def monitors(self) -> list:
        return self.assembly.monitors

    def monitor_state(self, j: int) -> np.ndarray:
        """The final state of the monitor in place j."""
        return row_of(self.lanes.states[12][j], self.l)

    def state(self, slot: str) -> np.ndarray:
        """The run's final state of one slot: ``"law"``, ``"safety"``, ``"actuator"`` or ``"loop"``."""
        place = STATE_PLACES[slot]
        found = self.lanes.states[place]
        return row_of(found, self.l) if isinstance(found, tuple) else found[self.l]

    @property
    def end(self) -> tuple[int, int]:
        """(code, k) of the run's end, as :func:`run` returns them."""
        return int(self.lanes.ends[self.l, 0]), int(self.lanes.ends[self.l, 1])

    @property
    def failure(self):
        """The :class:`~exosmc.failures.ComponentError` that ended the run (code COMPONENT_FAILED), or None."""
        return self.lanes.failures.get(self.l)


def _in_use(kernels: tuple, filler) -> int:
    """How many places of a padded tuple of kernels come before its first filler."""
    filler = ready(filler)
    used = 0
    while used < len(kernels) and kernels[used] is not filler:
        used += 1
    return used


#: Lane l's array of lane rows, on the Python side: :func:`exosmc.packing.row`'s own code.
row_of = python_function(row)


def run(lanes: Lanes, progress=None, on_end=None) -> None:
    """The body over every lane's whole run, a chunk at a time; each lane's end is in
    ``lanes.ends`` (code :data:`~exosmc.sim.closed_loop.GOING` with k the number of samples when
    it went to its end). progress(done, total) gets the samples done; on_end(l) is called as each
    lane ends (between chunks)."""
    function = body.closed_loop if lanes.compiled else body.interpreted_body
    slots = lanes.slots
    if lanes.compiled:
        ready(body.closed_loop)
    elif slots[5] is plant_kernels.plant_step:
        # interpreted, the plant step too: a compiled call from Python would type its tuple of part
        # kernels at every sample (about 1 ms); its own code interpreted calls the same kernels
        slots = slots[:5] + (interpreted_plant_step,) + slots[6:]
    elif callable(getattr(slots[5], "interpreted_twin", None)):  # a plant's own step, likewise
        slots = slots[:5] + (slots[5].interpreted_twin,) + slots[6:]
    chunk = COMPILED_CHUNK if lanes.compiled else REFERENCE_CHUNK
    steps = lanes.grid[0].shape[0] - 1
    k, going = 0, len(lanes)
    ended = set()
    while k <= steps and going:
        last = min(k + chunk, steps + 1)
        try:
            with warnings.catch_warnings():  # typing the slots: first-class functions are "experimental" (known)
                warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
                going = function(slots, lanes.params, lanes.states, lanes.grid, lanes.record, lanes.buffers,
                                 lanes.dt, lanes.max_speed, k, last, lanes.live, lanes.ends)
        except ComponentError as failure:
            if len(lanes) != 1:  # Python components run one run at a time (they hold its state)
                raise
            times = lanes.grid[0]
            at = 0 if failure.time is None else int(np.searchsorted(times, failure.time, side="right")) - 1
            # the samples before the failing one are whole; from it on nothing is kept
            lanes.ends[0] = body.COMPONENT_FAILED, min(max(at, k), last - 1)
            lanes.live[0], lanes.failures[0], going = 0.0, failure, 0
        k = last
        if on_end is not None:
            for l in np.flatnonzero(lanes.live == 0.0):
                if l not in ended:
                    ended.add(int(l))
                    on_end(int(l))
        if going:
            checkpoint()
        if progress is not None:
            progress(min(k, steps), steps)
    for a, l in zip(lanes.assemblies, range(len(lanes))):
        if a.own_law is not None:  # a single run: the controller reads its law's state back
            for own, stacked in zip(a.own_law[:3], lanes.states[:3]):
                own[...] = stacked[l]


__all__ = ["Assembly", "COMPILED_CHUNK", "LaneView", "Lanes", "REFERENCE_CHUNK", "assemble", "batch_key", "run",
           "why_not_compiled"]
