"""The report sections every experiment shares about the device around the plant: what the
controllers measured with, drove through and were watched by (sensors, drives, the safety monitor,
the end stops), the faults injected, and every event of every run."""

from __future__ import annotations

from exosmc.control import registry
from exosmc.report import Heading, Paragraph, Table, format_number


def device_facts(results: dict) -> dict:
    """The components of an experiment's runs (the same for every run of a setup), as plain data:
    ``sensor``, ``actuator``, ``safety``, ``faults``, ``torque_limit``, ``substeps``."""
    info = next(iter(results.values())).info
    return {"sensor": info.sensor, "actuator": info.actuator, "safety": info.safety, "faults": info.faults,
            "torque_limit": info.torque_limit, "substeps": info.substeps}


def run_events(results: dict) -> dict:
    """Every run's events (faults injected, protective stop), by controller name."""
    return {name: list(result.events) for name, result in results.items()}


def _values(data: dict, skip=("kind",)) -> str:
    return "; ".join(f"{k} = {format_number(v)}" for k, v in data.items() if k not in skip and v is not None) or "–"


def _component_rows(components: dict, scenario: dict) -> list[list[str]]:
    sensor, actuator, safety = components["sensor"], components["actuator"], components["safety"]
    stops = scenario.get("hard_stops")
    limit = components["torque_limit"]
    torque = {k: v for k, v in sensor.items() if k.startswith("torque_")}
    encoders = {k: v for k, v in sensor.items() if k not in torque}
    return [
        ["encoders", "ideal: the true q and dq" if sensor.get("kind") == "ideal" else _values(encoders)],
        ["joint torque sensor", _values(torque, skip=("torque_sensor",)) if torque.get("torque_sensor")
         else "none: a law asking for the previous torque gets its own command"],
        ["drives", "ideal: the command at once" if actuator.get("kind") == "ideal"
         else _values({k: v for k, v in actuator.items() if k != "torque_limit"})],
        ["torque limit (N m)", "none" if limit is None else format_number(limit)],
        ["end stops", "none" if stops is None else _values(stops)],
        ["safety monitor", "off" if safety is None else _values(safety)],
        ["plant integration", f"{components['substeps']} RK4 step(s) per sample"],
    ]


def device_sections(summary: dict) -> list:
    """Report sections: the device table, the faults and every event of every run."""
    components = summary["device"]
    sections = [
        Heading("The device"),
        Table("Between the plant and each controller (the same for every run).", ["component", "values"],
              _component_rows(components, summary["scenario"])),
    ]
    if summary["scenario"].get("scenario") == "device":
        sections.append(Paragraph(
            "The device scenario: the paper's plant with end stops, motor-side encoders behind 100:1 harmonic "
            "drives, a field-bus delay, a torque loop, a rate limit, jitter and the safety monitor. Each "
            "number and its reasoning is in exosmc.plant.device_scenario (sensors, drives, monitor) and "
            "exosmc.plant.parts.hard_stops (the stops); none is in the paper."))
    faults = components["faults"]
    if faults:
        sections.append(Table("Faults injected (the same in every run).", ["kind", "joint", "start (s)", "duration (s)",
                                                                           "size"],
                              [[f["kind"], str(f["joint"]), format_number(f["start"]),
                                "to the end" if f.get("duration") is None else format_number(f["duration"]),
                                format_number(f["size"])] for f in faults]))
    events = [[registry.display_name(name), format_number(e["t"]), str(e["joint"]), e["kind"], format_number(e["detail"])]
              for name, run in summary["events"].items() for e in run]
    sections.append(Heading("Events"))
    if events:
        sections.append(Table("Every event of every run, in time order per run: each fault at its start, and the "
                              "safety monitor's protective stop (the condition and the measured value: rad, "
                              "rad/s or N m).", ["controller", "t (s)", "joint", "kind", "detail"], events))
    else:
        sections.append(Paragraph("No events: no fault was injected and no run was stopped by the safety monitor."))
    return sections
