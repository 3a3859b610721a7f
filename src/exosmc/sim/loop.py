"""The sampled-data closed loop: controller at a fixed rate, torque held, plant integrated by RK4.

    true plant -> sensor -> controller -> actuator -> plant, monitors after every sample

:func:`simulate` checks the options, sets the components' defaults and routes the faults, packs every
component into its slot (:mod:`exosmc.sim.assembly`), runs the one loop body
(:mod:`exosmc.sim.closed_loop`) compiled or interpreted, and makes the :class:`Result`.
"""

from __future__ import annotations

import contextlib
import os
import threading
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from exosmc.control.contract import HasCounters, HasFunnel
from exosmc.control.kernel import HasKernel
from exosmc.failures import calling
from exosmc.schema import OptionError, plain, to_table
from exosmc.sim import closed_loop
from exosmc.sim.actuators import DeviceActuator
from exosmc.sim.adapters import MonitorAdapter
from exosmc.sim.assembly import Lanes, assemble
from exosmc.sim.assembly import run as run_lanes
from exosmc.sim.faults import DRIVE_KINDS, ENCODER_KINDS, check_faults, fault_events, fault_table, load_steps
from exosmc.sim.monitors import DivergenceMonitor, Stop
from exosmc.sim.options import SimOptions
from exosmc.sim.recorder import Recorder
from exosmc.sim.result import DIVERGED, ERROR, OK, Result, RunInfo
from exosmc.sim.safety import PROTECTIVE_STOP, SafetyMonitor
from exosmc.sim.sensors import EncoderSensor
from exosmc.sim.slots import RunFacts
from exosmc.sim.components import IdealActuator, IdealSensor


class SimulationDiverged(RuntimeError):
    """The state or the torque became non-finite or unphysically large.

    Attributes
    ----------
    time : float
        s, when it was detected.
    joints : list of int
        1-based joints at fault.
    partial : Result
        The run up to the last good sample (``status == "diverged"``).
    """

    def __init__(self, message: str, time: float, joints: list[int], partial: Result):
        super().__init__(message)
        self.time, self.joints, self.partial = time, joints, partial


class ReferenceLoopWarning(UserWarning):
    """A run took the reference loop because a component has no compiled kernel (the message
    names it); the numbers are the same, the run is slower."""


def simulate(plant, controller, task, dt: float = 1e-3, substeps: int = 1, torque_limit=None, *,
             initial_error=None, duration: float | None = None, max_speed: float = 100.0,
             on_divergence: str = "raise", loop: str = "auto", options: SimOptions | None = None, sensor=None,
             actuator=None, monitors=(), safety=None, faults=(), rng: np.random.Generator | None = None,
             progress: Callable[[int, int], None] | None = None, reference=None,
             own_law_arrays: bool = True) -> Result:
    """Run ``controller`` on ``plant`` along ``task`` and record everything.

    Parameters
    ----------
    plant : exosmc.plant.Plant
        True dynamics (any object with ``n``, ``robot`` and ``acceleration(t, q, dq, tau)``).
    controller : exosmc.control.Controller
        Built on the nominal model; sampled every ``dt``.
    task : exosmc.task.RectangleTask
        Gives ``reference(t)``, ``position(t)`` and ``duration``.
    dt, substeps, torque_limit, initial_error, duration, max_speed, on_divergence, loop
        See :class:`exosmc.sim.SimOptions` (``torque_limit`` None means none). The compiled loop
        and the reference loop call the same kernels in the same order: their runs are equal bit
        for bit (tested); ``Result.info.loop`` says which one ran.
    options : SimOptions or None
        All of the above at once; when given, those keywords must be left at their defaults.
    sensor, actuator : component objects or None
        :class:`exosmc.sim.Sensor`, :class:`exosmc.sim.Actuator`; None: ideal (the true state; the
        command clipped to ``torque_limit``).
    monitors : sequence of Monitor
        Checks after each sample, besides the divergence monitor.
    safety : exosmc.sim.safety.SafetyMonitor or None
        Checks the measurements and the command every sample; its protective stop replaces the
        controller from the first violation on (status ``"protective-stop"``, one event).
    faults : sequence of exosmc.sim.Fault
        Injected into the sensor (encoder faults), the actuator (drive faults) and the plant's tau_p
        (sudden loads); an ideal sensor or actuator is replaced by an :class:`EncoderSensor` or a
        :class:`DeviceActuator` with nothing but the fault. Each is an event at its start.
    rng : numpy.random.Generator or None
        Given to the components' ``reset`` (sensor noise and the like).
    progress : callable or None
        Called as progress(done, total) as the samples are done.
    reference : tuple or None
        (q_d, dq_d, ddq_d), each (m, n), the task's reference on the run's sample grid, when the
        caller has it already (:func:`simulate_batch`); None: asked from ``task``.
    own_law_arrays : bool
        A controller with a law kernel runs on its own arrays (so it reads the run back: its
        counters and last signals), or, False, on fresh ones (runs on several threads at once).

    Returns
    -------
    Result
        ``status`` "ok", or the stop reason of a monitor (with ``on_divergence="return"``, also
        "diverged").

    Raises
    ------
    SimulationDiverged
        With the time, joints and partial result, when ``on_divergence="raise"``.
    exosmc.ComponentError
        When a component's Python code raised or returned what it must not, naming it and the
        time; with the partial result (``.partial``, status ``"error"``) when ``on_divergence="raise"``
        (with ``"return"`` that Result is returned), without one if it failed before the first sample.
    ValueError
        For an out-of-range option or an initial error outside the funnel.
    """
    options = resolve_options(options, dt=dt, substeps=substeps, torque_limit=torque_limit, initial_error=initial_error,
                              duration=duration, max_speed=max_speed, on_divergence=on_divergence, loop=loop)
    with _one_thread(controller):
        prepared = prepare(plant, controller, task, options=options, components={
            "sensor": sensor, "actuator": actuator, "monitors": monitors, "safety": safety, "faults": faults},
            rng=rng, reference=reference, own_law_arrays=own_law_arrays)
        lanes = Lanes([prepared.assembly])
        run_lanes(lanes, progress)
        return finish(prepared, lanes.lane(0))


_RUNNING: dict = {}  # id of a Python controller -> the thread running it
_RUNNING_LOCK = threading.Lock()


@contextlib.contextmanager
def _one_thread(controller):
    """A controller without a compiled law holds its run's state in itself: refuse to run it on a
    second thread while a first runs it (a compiled law runs on arrays of each run's own, so any
    number of threads may share it)."""
    if isinstance(controller, HasKernel) and controller.law_kernel.compiled:
        yield
        return
    me = threading.get_ident()
    with _RUNNING_LOCK:
        other = _RUNNING.get(id(controller))
        if other is not None and other != me:
            raise RuntimeError(f"controller {getattr(controller, 'name', '?')!r} is running on another thread; a "
                               "Python controller holds its run's state, so give each thread a controller of its "
                               "own (a compiled law may be shared)")
        mine = other is None
        _RUNNING[id(controller)] = me
    try:
        yield
    finally:
        if mine:
            with _RUNNING_LOCK:
                _RUNNING.pop(id(controller), None)


@dataclass
class PreparedRun:
    """A run checked and packed into its slots (:func:`prepare`), ready to run in
    :class:`~exosmc.sim.assembly.Lanes` and be made a Result by :func:`finish`."""

    assembly: object
    controller: object
    plant: object
    task: object
    actuator: object
    safety: object
    faults: list
    divergence: DivergenceMonitor
    info: RunInfo
    funnel: object
    options: SimOptions
    times: np.ndarray
    shared: dict


def prepare(plant, controller, task, *, options: SimOptions, components: dict | None = None, rng=None,
            reference=None, own_law_arrays: bool = True, shared: dict | None = None) -> PreparedRun:
    """What :func:`simulate` does before the loop: check the options, set the components'
    defaults, route the faults, reset the controller and pack every component into its slot.

    components : dict or None
        :func:`simulate`'s ``sensor``, ``actuator``, ``monitors``, ``safety`` and ``faults`` (each
        optional); the other keywords are :func:`simulate`'s.

    shared : dict or None
        What the runs of a batch share and compute once (the controller's ``funnel`` bound and the
        task's ``positions`` on the sample grid), filled by the first run that needs it."""
    given = dict(components or {})
    unknown = sorted(set(given) - {"sensor", "actuator", "monitors", "safety", "faults"})
    if unknown:
        raise TypeError(f"prepare: unknown component {unknown[0]!r}")
    sensor, actuator, safety = given.get("sensor"), given.get("actuator"), given.get("safety")
    monitors, faults = given.get("monitors", ()), given.get("faults", ())
    n = plant.n
    options.check_joints(n)
    t = sample_times(options, task, n)
    dt, substeps = options.dt, options.substeps
    duration = task.duration if options.duration is None else options.duration
    q_d, dq_d, ddq_d = task.reference(t) if reference is None else reference

    e0 = np.broadcast_to(np.asarray(options.initial_error, dtype=float), (n,))
    outside = funnel_violation(controller, e0)
    if outside is not None:
        raise ValueError(outside)
    q = q_d[0] + e0 if np.any(e0) else q_d[0].copy()
    dq = dq_d[0].copy()

    limit = options.torque_limits(plant.robot.effort_limits)
    faults = check_faults(faults, n, duration=duration)
    plant = _with_loads(plant, faults)
    encoder_faults, drive_faults = fault_table(faults, ENCODER_KINDS), fault_table(faults, DRIVE_KINDS)
    sensor = IdealSensor() if sensor is None else sensor
    if len(encoder_faults) and type(sensor) is IdealSensor:
        sensor = EncoderSensor()  # exact, with the fault
    if actuator is None:
        actuator = DeviceActuator().with_limit(limit) if len(drive_faults) else IdealActuator(limit)
    elif isinstance(actuator, DeviceActuator) and actuator.limit is None and limit is not None:
        actuator = actuator.with_limit(limit)  # the drives saturate at sim.torque_limit
    _check_fault_component(sensor, EncoderSensor, "encoder", encoder_faults)
    _check_fault_component(actuator, DeviceActuator, "drive", drive_faults)
    divergence = DivergenceMonitor(options.max_speed, controller.name)
    who = f"controller {getattr(controller, 'name', type(controller).__name__)!r}"
    with calling(f"{who} reset()"):
        controller.reset()
    # the funnel at every sample, once: the safety monitor checks against it, the Result records it
    shared = {} if shared is None else shared
    if "funnel" not in shared:
        shared["funnel"] = _funnel(controller, t, n, who) if isinstance(controller, HasFunnel) else None
    funnel = shared["funnel"]
    facts = RunFacts(n=n, samples=len(t), dt=dt, substeps=substeps, rng=rng,
                     faults={"encoder": encoder_faults, "drive": drive_faults},
                     nominal=getattr(controller, "robot", None), funnel=funnel,
                     readings=int(getattr(plant, "reading_size", 0)), reference=(q_d, dq_d, ddq_d))
    components = {"sensor": sensor, "actuator": actuator, "safety": safety, "monitors": tuple(monitors)}
    loop = assemble(plant, controller, components, facts, (t, q_d, dq_d, ddq_d), (q, dq), options,
                    own_law_arrays=own_law_arrays)
    why_not = loop.why_not if options.loop != "reference" else None
    if options.loop == "compiled" and why_not is not None:
        raise OptionError(f"loop = 'compiled' is not possible: {why_not}")
    loop.compiled = options.loop != "reference" and why_not is None
    if why_not is not None:
        warnings.warn(f"the reference loop runs: {why_not}", ReferenceLoopWarning, stacklevel=3)
    info = RunInfo(controller=controller.name, loop="compiled" if loop.compiled else "reference",
                   loop_reason="" if why_not is None else why_not,
                   gains={k: np.asarray(v).tolist() for k, v in getattr(controller, "gains", {}).items()},
                   plant=_describe(plant), dt=dt, substeps=substeps,
                   duration=float(duration), torque_limit=None if limit is None else limit.tolist(),
                   sensor=_describe(sensor), actuator=_describe(actuator),
                   safety=None if safety is None else safety.describe(), faults=[to_table(f) for f in faults])
    return PreparedRun(loop, controller, plant, task, actuator, safety, faults, divergence, info, funnel, options, t,
                       shared)


@dataclass(frozen=True)
class Outcome:
    """How a run ended, read from its lane: its status, message and stop time (None: it went to its
    end), the samples it kept, its events and its counters."""

    status: str
    message: str
    stop_time: float | None
    samples: int
    events: list
    counters: dict


def outcome(prepared: PreparedRun, loop) -> tuple[Outcome, Stop | None]:
    """The :class:`Outcome` of a prepared run once its lane has ended (``loop``: its
    :class:`~exosmc.sim.assembly.LaneView`), and its Stop (None when it went to its end)."""
    p, t = prepared, prepared.times
    steps = len(t) - 1
    code, k = loop.end
    q, dq, _, _, command, _, _ = loop.buffers
    stop = None
    if code == closed_loop.TORQUE_NOT_FINITE:
        stop = p.divergence.check_torque(float(t[k]), command)
    elif code == closed_loop.STATE_DIVERGED:
        stop = p.divergence.check_state(float(t[k]), q, dq)
    elif code == closed_loop.MONITOR_STOPPED:
        stop = _monitor_stop(loop, float(t[k]))
    elif code == closed_loop.COMPONENT_FAILED:
        stop = Stop(ERROR, str(loop.failure), float(t[k]), ())
    upto = steps + 1 if stop is None else k
    event = None if p.safety is None else SafetyMonitor.event_of(loop.state("safety"))
    if stop is None and event is not None:
        stop = Stop(PROTECTIVE_STOP, f"protective stop at t = {event['t']:.4f} s: joint {event['joint']} "
                    f"{event['kind']} ({event['detail']:.4g})", event["t"], (event["joint"],))
    events = fault_events(p.faults, float(t[upto - 1]) if upto else -1.0) + ([] if event is None else [event])
    return Outcome(OK if stop is None else stop.status, "" if stop is None else stop.message,
                   None if stop is None else stop.time, upto, sorted(events, key=lambda e: e["t"]),
                   _counters(loop, p.controller, p.actuator)), stop


def positions(prepared: PreparedRun) -> np.ndarray:
    """The task's desired end-effector path on the run's sample grid, (m, 3) m (once per batch)."""
    if "positions" not in prepared.shared:
        prepared.shared["positions"] = np.asarray(prepared.task.position(prepared.times)).reshape(-1, 3)
    return prepared.shared["positions"]


def finish(prepared: PreparedRun, loop) -> Result:
    """The Result of a prepared run once its lane has ended (``loop``: its
    :class:`~exosmc.sim.assembly.LaneView`); raises :class:`SimulationDiverged` where asked."""
    p = prepared
    end, stop = outcome(p, loop)
    result = _result(loop, p.controller, p.plant, p.info, p.funnel, end, positions(p))
    if stop is not None and stop.status == DIVERGED and p.options.on_divergence == "raise":
        raise SimulationDiverged(stop.message, stop.time, list(stop.joints), result)
    if stop is not None and stop.status == ERROR and p.options.on_divergence == "raise":
        failure = loop.failure
        failure.partial = result
        raise failure
    return result


def _funnel(controller, t, n: int, who: str | None = None) -> np.ndarray:
    """The controller's funnel bound at ``t``: (n,) rad for a scalar time, (m, n) for the sample
    grid, checked (ComponentError naming the controller)."""
    who = f"controller {getattr(controller, 'name', type(controller).__name__)!r}" if who is None else who
    shape = (n,) if np.ndim(t) == 0 else (len(t), n)
    with calling(f"{who} funnel_bound()"):
        bound = controller.funnel_bound(t)
        found = np.asarray(bound) if bound is not None else None
        if found is None or found.dtype.kind not in "fiu" or found.shape != shape:
            what = "None" if found is None else f"{found.dtype} of shape {found.shape}"
            raise TypeError(f"returned {what}; expected real numbers of shape {shape} (rad)")
        if not np.all(found > 0):
            raise ValueError("returned a bound that is not positive (or NaN) somewhere")
        return found.astype(np.float64)


def _monitor_stop(loop, t: float) -> Stop:
    """The Stop of the monitor that stopped the run."""
    j, code = int(loop.state("loop")[1]), int(loop.state("loop")[2])
    monitor = loop.monitors[j]
    if isinstance(monitor, MonitorAdapter):
        return monitor.stop
    return monitor.stop_of(loop.monitor_state(j), code, t)


def _counters(loop, controller, actuator) -> dict:
    """The run's end-of-run counters: the law's (from its final state) and the actuator's."""
    n = loop.buffers[0].shape[0]
    if isinstance(controller, HasKernel) and controller.law_kernel.compiled:
        # an outside law kernel need not come from CompiledLaw, which reads its counters from a state
        counters = dict(controller.counters_of(loop.state("law"))) if hasattr(controller, "counters_of") else {}
    else:
        counters = dict(controller.counters()) if isinstance(controller, HasCounters) else {}
    return counters | (actuator.counters_of(loop.state("actuator"), n)
                       if callable(getattr(actuator, "counters_of", None)) else actuator.counters())


def _result(loop, controller, plant, info, funnel, end: Outcome, desired) -> Result:
    """The run's Result from the loop's record and final states."""
    if isinstance(controller, HasKernel) and controller.law_kernel.compiled:
        names = controller.law_kernel.signal_names
        signals = {name: loop.record[6][:, r, :] for r, name in enumerate(names)}
    else:
        signals = loop.law_adapter.signals or {}
    q_rec, dq_rec, q_m, dq_m, command, tau, _ = loop.record
    recorder = Recorder(*loop.reference, q=q_rec, dq=dq_rec, tau=tau, q_meas=q_m, dq_meas=dq_m, tau_cmd=command,
                        signals=signals)
    session = loop.assembly.plant_session
    interaction = session.interaction() if callable(getattr(session, "interaction", None)) else None
    return recorder.result(end.samples, robot=plant.robot, positions=desired, info=info, counters=end.counters,
                           funnel_bound=funnel, status=end.status, message=end.message, stop_time=end.stop_time,
                           events=end.events, interaction=interaction)


def resolve_options(options: SimOptions | None, **given) -> SimOptions:
    """``options``, or the SimOptions of the individual keywords of :func:`simulate` (ValueError
    when both are given)."""
    given["torque_limit"] = "none" if given.get("torque_limit") is None else given["torque_limit"]
    given["initial_error"] = 0.0 if given.get("initial_error") is None else given["initial_error"]
    if options is None:
        return SimOptions(**given)
    defaults = SimOptions()
    if any(plain(v) != plain(getattr(defaults, k)) for k, v in given.items()):
        raise ValueError("simulate: pass either options= or the individual options, not both")
    return options


def sample_times(options: SimOptions, task, n: int) -> np.ndarray:
    """The run's sample times t_k = k dt, (steps + 1,) s, after checking the duration and the
    memory the run needs."""
    duration = task.duration if options.duration is None else options.duration
    if not 0.0 < duration <= 600.0:
        raise OptionError(f"duration = {duration!r} is out of range; allowed: (0, 600] s")
    dt, substeps = options.dt, options.substeps
    steps = int(round(duration / dt))
    if steps < 1:
        raise OptionError(f"duration = {duration:g} s is shorter than one sample (dt = {dt:g} s); "
                          "allowed: duration >= dt")
    check_memory(steps, substeps, n, duration=duration, dt=dt)
    return np.arange(steps + 1) * dt


#: Bytes a run holds per sample (recorded state, torque and signals, the reference and its row
#: views, the end-effector path) for 7 joints, and fixed (the plant step's block of pre-sampled tau_p,
#: whatever the run's length). Measured with tracemalloc on CPython 3.11 / NumPy 2 (970 B a
#: sample; 4 MB for a block at 4 substeps), rounded up.
BYTES_PER_SAMPLE = 1200
BYTES_FIXED = 64 * 2**20


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def run_memory(steps: int, substeps: int, n: int) -> int:
    """Estimated bytes a run of ``steps`` samples with ``substeps`` RK4 steps each holds, n joints."""
    return int(BYTES_FIXED * max(substeps, 1) / 4 + (steps + 1) * BYTES_PER_SAMPLE * max(n, 1) / 7)


def check_memory(steps: int, substeps: int, n: int, *, duration: float, dt: float) -> None:
    """Refuse, before it starts, a run that would not fit in the memory this machine has free."""
    need, free = run_memory(steps, substeps, n), available_memory()
    if free is not None and need > 0.8 * free:
        raise OptionError(f"a run of {duration:g} s at dt = {dt:g} s with {substeps} substep(s) needs about "
                          f"{need / 2**30:.3g} GiB; this machine has {free / 2**30:.3g} GiB free "
                          "(lengthen dt or shorten the run)")


def funnel_violation(controller, initial_error: np.ndarray) -> str | None:
    """Why ``initial_error`` (n,) rad lies outside the controller's funnel, or None when it is inside
    (or the controller has no funnel): |e(0)| < delta phi_0 must hold on every joint. A funnel bound
    of the wrong kind is a ComponentError naming the controller."""
    if not isinstance(controller, HasFunnel):
        return None
    e0 = np.asarray(initial_error, dtype=float)
    bound = _funnel(controller, 0.0, e0.shape[0])
    if not np.any(np.abs(e0) >= bound):
        return None
    j = int(np.argmax(np.abs(e0) >= bound)) + 1
    return (f"initial_error of joint {j} is {e0[j - 1]:g} rad; it must satisfy "
            f"|e(0)| < delta phi_0 = {bound[j - 1]:g} rad")


def _with_loads(plant, faults):
    """``plant`` with the sudden loads among ``faults`` added to its tau_p."""
    times, amplitudes = load_steps(faults, plant.n)
    if not len(times):
        return plant
    if not callable(getattr(plant, "with_load", None)):
        raise TypeError(f"a sudden-load fault needs a plant with with_load() (an exosmc.plant.Plant), "
                        f"not {type(plant).__name__}")
    return plant.with_load(times, amplitudes)


def _check_fault_component(component, kind: type, what: str, faults: np.ndarray) -> None:
    """Faults of a sensor or an actuator act inside ``kind``'s kernel: another component cannot take them."""
    if len(faults) and not isinstance(component, kind):
        raise TypeError(f"{what} faults need an exosmc.sim.{kind.__name__}, not {type(component).__name__}")


def _describe(component) -> dict:
    describe = getattr(component, "describe", None)
    return describe() if callable(describe) else {"kind": type(component).__name__}


__all__ = ["Outcome", "PreparedRun", "ReferenceLoopWarning", "SimulationDiverged", "finish", "funnel_violation",
           "outcome", "positions", "prepare", "resolve_options", "sample_times", "simulate"]
