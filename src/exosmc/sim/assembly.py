"""A run's components packed into the slots of the closed loop (:mod:`exosmc.sim.slots`), and the
loop run over them in chunks.

:func:`assemble` asks each component for its slot (a kernel, read-only parameters and a state made
fresh for this run) or, for one without a kernel, wraps it in its adapter
(:mod:`exosmc.sim.adapters`, :mod:`exosmc.plant.adapters`); the run then takes the compiled body
when every slot is a kernel, and the same body interpreted otherwise (or when asked). :func:`run`
calls the body a chunk of samples at a time, with a safe point for Ctrl-C and the progress between
chunks.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numba.core.errors import NumbaExperimentalFeatureWarning

from exosmc.control.kernel import HasKernel, LawKernel
from exosmc.interrupts import checkpoint
from exosmc.jit import ready
from exosmc.packing import pack
from exosmc.plant import kernels as plant_kernels
from exosmc.plant.adapters import interpreted_plant_step, plant_step_adapter
from exosmc.plant.kernels import no_perturbation, pack_perturbation
from exosmc.plant.slots import padded_parts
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
    """Everything one run of the body takes, and how to read the run back.

    ``slots``, ``params``, ``states``, ``grid``, ``record`` and ``buffers`` are the body's
    arguments (:func:`exosmc.sim.closed_loop.closed_loop`); ``why_not`` names the first component
    without a kernel (None: every slot has one); ``compiled`` whether the compiled body runs.
    """

    slots: tuple
    params: tuple
    states: tuple
    grid: tuple
    reference: tuple
    record: tuple
    buffers: tuple
    dt: float
    max_speed: float
    why_not: str | None
    compiled: bool = False
    law_adapter: LawAdapter | None = None
    #: The monitors in their places (a kernel one, or the adapter of a Python one): which stopped a run.
    monitors: list = field(default_factory=list)

    def state(self, slot: str) -> np.ndarray:
        """The run's final state of one slot: ``"law"``, ``"safety"``, ``"actuator"`` or ``"loop"``."""
        return self.states[STATE_PLACES[slot]]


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
    """(kernel, model, gains, (state, signals, applied, work), adapter or None)."""
    n = run.n
    if isinstance(controller, HasKernel) and controller.law_kernel.compiled:
        k: LawKernel = controller.law_kernel
        arrays = ((k.state, k.signals, k.applied, k.work) if own_arrays
                  else k.run_arrays(controller.initial_state(n)))
        return ready(k.function), k.model, k.gains, arrays, None
    adapter = LawAdapter(controller, n, run.samples, run.dt)
    nominal = getattr(controller, "robot", None)
    model = nominal.tables if nominal is not None else np.zeros((n + 1, 26))
    arrays = (np.zeros(1), np.zeros((0, n)), np.zeros(n), np.zeros(1))
    return adapter, _frozen(model), _frozen(np.zeros((0, n))), arrays, adapter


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
        sensor.reset(run.n, run.rng)
        found = sensor_adapter(sensor), _NOTHING, np.zeros(1)
    if callable(getattr(sensor, "feedback_slot", None)):
        return found, sensor.feedback_slot(run)
    return found, feedback_slot_of(torque_table(run.n), np.zeros((1, run.n)), run.n)


def _actuator(actuator, run):
    if callable(getattr(actuator, "slot", None)):
        return actuator.slot(run)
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
    """(plant step, model, parts (kernels, params, states), tau_p, step state, work)."""
    n, substeps = run.n, run.substeps
    state = np.zeros(plant_kernels.step_state_size(n, substeps))
    work = np.zeros(plant_kernels.workspace_size(n))
    if not callable(getattr(plant, "kernel", None)):  # a plant that is only acceleration(t, q, dq, tau)
        parts = padded_parts([])
        return plant_step_adapter(plant), plant.robot.tables, parts, pack_perturbation(*no_perturbation(n)), state, work
    compiled = plant.kernel_blocker() is None
    pk = plant.kernel()
    listed = [(kernel, params, np.zeros(size)) for kernel, params, size in pk.parts]
    if len(listed) > len(padded_parts([])[0]):  # more than the compiled loop's places: interpreted, as a list
        kernels, params, states = (tuple(x) for x in zip(*listed))
        parts = (kernels, params, states)
    else:
        parts = padded_parts(listed)
    step = ready(plant_kernels.plant_step) if compiled else interpreted_plant_step
    return step, pk.model, parts, pk.perturbation, state, work


def assemble(plant, controller, components: dict, run, grid: tuple, start: tuple, options,
             own_law_arrays: bool = True):
    """The run's :class:`Assembly`.

    components : ``sensor``, ``actuator``, ``safety``, ``monitors``; run : its
    :class:`~exosmc.sim.slots.RunFacts`; grid : (times, q_d, dq_d, ddq_d); start : (q0, dq0);
    options : its :class:`~exosmc.sim.SimOptions`; own_law_arrays : run the law on the controller's
    own arrays (a single run, so the controller reads it back) or on fresh ones (a thread of a batch).
    """
    n, m = run.n, run.samples
    law, nominal, gains, law_arrays, adapter = _law(controller, run, own_law_arrays)
    sensor, feedback = _sensor(components["sensor"], run)
    actuator = _actuator(components["actuator"], run)
    safety, safety_work = _safety(components.get("safety"), run)
    monitor_kernels, monitor_params, monitor_states, monitor_objects = _monitors(components.get("monitors", ()),
                                                                                 run)
    step, model, (part_kernels, part_params, part_states), tau_p, plant_state, plant_work = _plant(plant, run)
    why_not = why_not_compiled(plant, controller, components)
    law_state, signals, applied, law_work = law_arrays
    slots = (law, sensor[0], feedback[0], safety[0], actuator[0], step, part_kernels, monitor_kernels)
    params = (nominal, gains, sensor[1], feedback[1], safety[1], actuator[1], model, part_params, tau_p,
              monitor_params)
    states = (law_state, signals, applied, law_work, sensor[2], feedback[2], safety[2], safety_work, actuator[2],
              plant_state, part_states, plant_work, monitor_states, np.zeros(LOOP_STATE))
    q0, dq0 = start
    record = tuple(np.empty((m, n)) for _ in range(6)) + (np.full((m, signals.shape[0], n), np.nan),)
    buffers = (np.array(q0, dtype=float), np.array(dq0, dtype=float), np.zeros(n), np.zeros(n), np.zeros(n),
               np.zeros((run.substeps, 3, n)))
    return Assembly(slots, params, states, tuple(_frozen(a) for a in grid), grid, record, buffers, float(run.dt),
                    float(options.max_speed), why_not,
                    law_adapter=adapter, monitors=monitor_objects)


def run(assembly: Assembly, progress=None) -> tuple[int, int]:
    """The body over the whole run, a chunk at a time: (code, k) as the body returns them (code
    :data:`~exosmc.sim.closed_loop.GOING` with k the number of samples when it went to its end)."""
    function = body.closed_loop if assembly.compiled else body.interpreted_body
    slots = assembly.slots
    if assembly.compiled:
        ready(body.closed_loop)
    elif slots[5] is plant_kernels.plant_step:
        # interpreted, the plant step too: a compiled call from Python would type its tuple of part
        # kernels at every sample (about 1 ms); its own code interpreted calls the same kernels
        slots = slots[:5] + (interpreted_plant_step,) + slots[6:]
    chunk = COMPILED_CHUNK if assembly.compiled else REFERENCE_CHUNK
    steps = assembly.grid[0].shape[0] - 1
    a = assembly
    k, code = 0, GOING
    while k <= steps:
        last = min(k + chunk, steps + 1)
        with warnings.catch_warnings():  # typing the slots: first-class functions are "experimental" (known)
            warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
            code, k = function(slots, a.params, a.states, a.grid, a.record, a.buffers, a.dt, a.max_speed, k, last)
        if code != GOING:
            break
        checkpoint()
        if progress is not None:
            progress(min(k, steps), steps)
    return code, k


__all__ = ["Assembly", "COMPILED_CHUNK", "REFERENCE_CHUNK", "assemble", "run", "why_not_compiled"]
