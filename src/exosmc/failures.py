"""A component that failed: a controller, sensor, actuator, monitor or plant part (usually from
outside the package) that raised, or returned what it must not, while a run was being prepared or
stepped.

Every call the closed loop makes into a component's Python code goes through :func:`calling`: an
exception (``SystemExit`` included: a plugin must not end the process with nothing written) becomes
a :class:`ComponentError` naming the component and the time. The loop then ends the run there with
status ``"error"`` and keeps what it recorded before (:mod:`exosmc.sim.loop`). Ctrl-C and SIGTERM
are not failures: they pass through.
"""

from __future__ import annotations

import contextlib


class ComponentError(RuntimeError):
    """A component raised, or returned what it must not.

    Attributes
    ----------
    component : str
        Which one and where, e.g. ``"controller 'my-pd' torque()"``.
    time : float or None
        s, the sample (or Runge-Kutta stage) at which it failed; None before the loop (``reset()``,
        ``funnel_bound()``).
    cause : BaseException
        What it raised.
    partial : Result or None
        The run up to the last sample before the failure, once the loop has ended it
        (:func:`exosmc.simulate` with ``on_divergence="raise"``).
    """

    def __init__(self, component: str, time: float | None, cause: BaseException):
        where = "before the run" if time is None else f"at t = {time:.4f} s"
        detail = str(cause).splitlines()[0] if str(cause) else ""
        super().__init__(f"{component} failed {where}: {type(cause).__name__}" + (f": {detail}" if detail else ""))
        self.component, self.time, self.cause, self.partial = component, time, cause, None


@contextlib.contextmanager
def calling(component: str, time: float | None = None):
    """Run the block as a call into ``component``'s code at ``time``: whatever it raises (but an
    interrupt) is re-raised as a :class:`ComponentError`."""
    try:
        yield
    except ComponentError:
        raise
    except (Exception, SystemExit) as error:  # noqa: BLE001 - any failure of outside code is the component's
        raise ComponentError(component, time, error) from error


__all__ = ["ComponentError", "calling"]
