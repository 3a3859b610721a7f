"""The "device" scenario's sensors, drives and safety monitor (plain tables, beside the scenarios'
plant parts): what a controller meets on a harmonic-drive exoskeleton joint.

The plant is the paper's, with end stops at Table I's limits (:mod:`exosmc.plant.scenarios`). Around
it, per joint (assumptions for the ETS-MARSE class of device: brushless motors behind harmonic
drives of about 100:1, a 1 kHz real-time controller on a field bus; none of these numbers is in the
paper):

Sampling and integration (``[sim]``)
    ``substeps = 4``: the plant is integrated every 0.25 ms, which is the resolution of the jitter
    below (and more than the end stops need). ``torque_limit = "robot"``: each drive saturates at
    the robot file's effort (40, 40, 25, 25, 10, 6, 6 N m, estimates for these actuators).

Encoders (``[sensors]``)
    ``encoder_counts = 200000``: a 500-line incremental encoder on the motor, read in quadrature
    (2000 counts per motor turn), behind a 100:1 gear: a step of 3.1e-5 rad at the joint.
    ``noise_std = 1e-5`` rad: a third of a count, for edge jitter and the flexspline's vibration
    seen through the gear (the gear's kinematic error, about 3e-4 rad, is systematic and left
    out). ``velocity = "difference"`` through a ``velocity_cutoff = 50`` Hz low-pass: the raw
    difference is quantised to 0.031 rad/s at 1 kHz; 50 Hz keeps the lag to 3.2 ms, below the
    task's 0.125 Hz by far.

Drives (``[actuators]``)
    ``delay_samples = 1``: the torque computed from sample k goes out on the bus at the next cycle.
    ``time_constant = 0.001`` s: the driver's current loop (a few kHz) behind its command filter,
    160 Hz at the joint. ``rate_limit = 2000`` N m/s: the driver's current slew limit, full torque
    in 20 ms, which spares the gear's teeth. ``jitter = 0.00025`` s: an update lands up to a
    quarter of a cycle late (a real-time OS on a 1 kHz bus).

Safety monitor (``[safety]``), limits from a risk analysis of passive rehabilitation
    ``position_margin = 0.05`` rad (3 degrees) of software limit inside each mechanical one;
    ``max_speed = 3`` rad/s, seven times the fastest joint speed the rectangle task asks
    (0.43 rad/s, the elbow), room for corrections but not for a runaway; ``max_error = 0.2`` rad (11 degrees) of tracking error;
    ``funnel_exit = true``: a funnel controller outside its funnel has no defined output;
    ``max_jump = 0.05`` rad in one sample (50 rad/s: no arm moves so, so the reading is wrong);
    ``max_torque`` off: the drives saturate instead. On a violation: ``on_stop = "hold"``, the
    nominal gravity and ``hold_damping = [50, 50, 20, 20, 1, 1, 1]`` N m s/rad, the most a sampled
    hold takes stably at 1 kHz with the drives' delay: b_i dt / D_ii <= 0.1 with D_ii the nominal
    model's inertia at the task's start (0.53, 0.58, 0.23, 0.23, 0.022, 0.013, 0.012 kg m^2).
"""

from __future__ import annotations

#: The component tables of the "device" scenario, by configuration table (see the module docstring).
DEVICE_TABLES = {
    "sim": {"substeps": 4, "torque_limit": "robot"},
    "sensors": {"encoder_counts": 200_000, "noise_std": 1e-5, "velocity": "difference", "velocity_cutoff": 50.0},
    "actuators": {"rate_limit": 2000.0, "time_constant": 0.001, "delay_samples": 1, "jitter": 0.00025},
    "safety": {"position_margin": 0.05, "max_speed": 3.0, "max_error": 0.2, "funnel_exit": True, "max_jump": 0.05,
               "on_stop": "hold", "hold_damping": [50.0, 50.0, 20.0, 20.0, 1.0, 1.0, 1.0]},
}
#: The tables the components of a scenario set.
DEVICE_TABLE_NAMES = tuple(DEVICE_TABLES)


def scenario_tables(scenario: str) -> dict:
    """The component tables (``sim``, ``sensors``, ``actuators``, ``safety``) of a named scenario:
    those of :data:`DEVICE_TABLES` for "device", empty (the defaults: ideal) otherwise."""
    return {name: dict(DEVICE_TABLES[name]) if scenario == "device" else {} for name in DEVICE_TABLE_NAMES}
