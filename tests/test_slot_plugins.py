"""Outside components, one file each dropped into a temporary directory: a plant torque part, a
sensor, an actuator and a monitor, each with a kernel of its slot's signature (the run takes the
compiled loop) and each also written with only its Python contract (the run takes the reference
mode through the adapters). Every run equals an oracle written here: the components' equations in
NumPy, the controller called sample by sample, the nominal-plus-part dynamics stepped by a plain
RK4 on Pinocchio (to 1e-9 rad)."""

from __future__ import annotations

import contextlib
import importlib.util
import types

import numpy as np
import pytest

import exosmc
from exosmc.plant.integrators import rk4_step

#: The constants of the components (the oracle reads them here).
STIFFNESS, BIAS, GAIN, LIMIT = 3.0, 0.004, 0.8, 0.05

_HEADER = f"""
import numpy as np
from exosmc.jit import compile_kernel, ready
from exosmc.packing import pack, table
from exosmc.plant.slots import TORQUE_PART_SIGNATURE
from exosmc.sim.monitors import Stop
from exosmc.sim.slots import ACTUATOR_SIGNATURE, MONITOR_SIGNATURE, SENSOR_SIGNATURE

STIFFNESS, BIAS, GAIN, LIMIT = {STIFFNESS}, {BIAS}, {GAIN}, {LIMIT}
"""

#: One file per component, as a user writes it: the kernel of its slot, the class that packs it,
#: and the same component with only its Python contract.
FILES = {
    "spring.py": """
def spring(params, state, t, q, dq, out):          # a torque part: -k q, k per joint
    k = table(params, 0)
    for i in range(q.shape[0]):
        out[i] = -k[0, i] * q[i]

spring = compile_kernel(spring, TORQUE_PART_SIGNATURE)

class KernelSpring:
    part_name = "spring"
    def joint_torque(self, t, q, dq):
        return -STIFFNESS * np.asarray(q)
    def kernel_slot(self, n):
        return ready(spring), pack(np.full(n, STIFFNESS)), 1
    def describe(self):
        return {"stiffness": STIFFNESS}

class PythonSpring:
    part_name = "spring"
    def joint_torque(self, t, q, dq):
        return -STIFFNESS * np.asarray(q)
    def describe(self):
        return {"stiffness": STIFFNESS}
""",
    "sensor.py": """
def biased(params, state, k, t, dt, q, dq, q_out, dq_out):   # a sensor: q + b, the true dq
    bias = table(params, 0)
    for i in range(q.shape[0]):
        q_out[i] = q[i] + bias[0, i]
        dq_out[i] = dq[i]

biased = compile_kernel(biased, SENSOR_SIGNATURE)

class KernelSensor:
    def slot(self, run):
        return ready(biased), pack(np.full(run.n, BIAS)), np.zeros(1)

class PythonSensor:
    def reset(self, n, rng):
        pass
    def measure(self, t, q, dq):
        return q + BIAS, dq
""",
    "actuator.py": """
def weak(params, state, k, t, dt, command, stage_out, applied_out):   # an actuator: g u, held
    g = table(params, 0)[0, 0]
    for i in range(command.shape[0]):
        applied_out[i] = g * command[i]
        for j in range(stage_out.shape[0]):
            for m in range(3):
                stage_out[j, m, i] = applied_out[i]

weak = compile_kernel(weak, ACTUATOR_SIGNATURE)

class KernelActuator:
    def slot(self, run):
        return ready(weak), pack(GAIN), np.zeros(1)
    def counters_of(self, state, n):
        return {}

class PythonActuator:
    def reset(self, n, rng):
        pass
    def apply(self, t, tau):
        return GAIN * tau
    def counters(self):
        return {}
""",
    "monitor.py": """
def elbow_watch(params, state, phase, t, q, dq, tau):   # a monitor: stop when |q4| > limit
    if phase == 1 and abs(q[3]) > table(params, 0)[0, 0]:
        state[0] = t
        return 7
    return 0

elbow_watch = compile_kernel(elbow_watch, MONITOR_SIGNATURE)

class KernelMonitor:
    def slot(self, run):
        return ready(elbow_watch), pack(LIMIT), np.zeros(1)
    def stop_of(self, state, code, t):
        return Stop("elbow", f"joint 4 beyond {LIMIT} rad at t = {t:.4f} s (code {code})", t, (4,))

class PythonMonitor:
    def reset(self):
        pass
    def check_torque(self, t, tau):
        return None
    def check_state(self, t, q, dq):
        if abs(q[3]) > LIMIT:
            return Stop("elbow", f"joint 4 beyond {LIMIT} rad at t = {t:.4f} s", t, (4,))
        return None
""",
}



@pytest.fixture(scope="module")
def plugin_dir(tmp_path_factory):
    """The four files, each alone in a temporary directory."""
    directory = tmp_path_factory.mktemp("plugins")
    for name, body in FILES.items():
        (directory / name).write_text(_HEADER + body)
    return directory


@pytest.fixture(scope="module")
def plugins(plugin_dir):
    """Every class of the four files, loaded as a user's code would be, and the constants."""
    found = {"STIFFNESS": STIFFNESS, "BIAS": BIAS, "GAIN": GAIN, "LIMIT": LIMIT}
    for name in FILES:
        spec = importlib.util.spec_from_file_location(f"plugin_under_test_{name[:-3]}", plugin_dir / name)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        found |= {k: v for k, v in vars(module).items() if isinstance(v, type)}
    return types.SimpleNamespace(**found)


def _oracle(plugins, robot, controller, task, duration, dt=1e-3, limit=None):
    """The loop written here: q_m = q + b, tau = g u, the plant D ddq + C dq + G = tau - k q by a
    plain RK4 on Pinocchio; the first sample where |q4| > limit stops it. Returns (q (m, n), stop index)."""
    BIAS, GAIN, STIFFNESS = plugins.BIAS, plugins.GAIN, plugins.STIFFNESS
    t = np.arange(int(round(duration / dt)) + 1) * dt
    q_d, dq_d, ddq_d = task.reference(t)
    q, dq = q_d[0].copy(), dq_d[0].copy()
    out = [q]
    controller.reset()

    def acceleration(t, q, dq, tau):
        return robot.forward_dynamics(q, dq, tau - STIFFNESS * q)

    for k in range(len(t) - 1):
        u = controller.torque(float(t[k]), q + BIAS, dq, q_d[k], dq_d[k], ddq_d[k])
        q, dq = rk4_step(acceleration, t[k], q, dq, GAIN * u, dt)
        if limit is not None and abs(q[3]) > limit:
            return np.array(out), k + 1
        out.append(q)
    return np.array(out), None


@pytest.mark.parametrize("kind", ["Kernel", "Python"])
def test_a_torque_part_a_sensor_and_an_actuator_from_a_file_equal_the_oracle(robot, task, plugins, kind):
    plant = exosmc.Plant.from_parts(robot, {"spring": getattr(plugins, f"{kind}Spring")()})
    controller = exosmc.ComputedTorquePD(robot)
    stages = {"sensor": getattr(plugins, f"{kind}Sensor")(), "actuator": getattr(plugins, f"{kind}Actuator")()}
    if kind == "Python":
        with pytest.warns(exosmc.sim.ReferenceLoopWarning):
            result = exosmc.simulate(plant, controller, task, duration=0.4, **stages)
    else:
        result = exosmc.simulate(plant, controller, task, duration=0.4, **stages)
    assert result.info.loop == ("compiled" if kind == "Kernel" else "reference")
    np.testing.assert_array_equal(result.q_meas, result.q + plugins.BIAS)
    np.testing.assert_allclose(result.tau, plugins.GAIN * result.tau_cmd, rtol=1e-15, atol=0)
    want, _ = _oracle(plugins, robot, exosmc.ComputedTorquePD(robot), task, 0.4)
    np.testing.assert_allclose(result.q, want, rtol=0, atol=1e-9)
    assert np.abs(result.q - result.q_d).max() > 1e-4  # the components do act


@pytest.mark.parametrize("kind", ["Kernel", "Python"])
def test_a_monitor_from_a_file_stops_where_the_oracle_does(robot, task, plugins, kind):
    plant = exosmc.Plant.from_parts(robot, {"spring": plugins.KernelSpring()})
    monitor = getattr(plugins, f"{kind}Monitor")()
    stages = {"sensor": plugins.KernelSensor(), "actuator": plugins.KernelActuator(), "monitors": [monitor]}
    with pytest.warns(exosmc.sim.ReferenceLoopWarning) if kind == "Python" else contextlib.nullcontext():
        result = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=2.0, **stages)
    want, stop = _oracle(plugins, robot, exosmc.ComputedTorquePD(robot), task, 2.0, limit=plugins.LIMIT)
    assert stop is not None and result.status == "elbow" and result.stop_time == pytest.approx(stop * 1e-3)
    assert result.info.loop == ("compiled" if kind == "Kernel" else "reference")
    assert len(result.t) == stop and "joint 4 beyond" in result.message
    np.testing.assert_allclose(result.q, want, rtol=0, atol=1e-9)


def test_the_two_modes_of_the_kernel_components_are_the_same_bits(robot, task, plugins):
    plant = exosmc.Plant.from_parts(robot, {"spring": plugins.KernelSpring()})
    stages = {"sensor": plugins.KernelSensor(), "actuator": plugins.KernelActuator()}
    runs = [exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=0.5, loop=loop, **stages)
            for loop in ("compiled", "reference")]
    for name in ("q", "dq", "tau", "tau_cmd", "q_meas"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name), err_msg=name)



def _toml(path, directory, scenario="nominal", monitor=False) -> str:
    text = (f'[plant]\nscenario = "{scenario}"\n\n[plant.spring]\nkind = "{directory / "spring.py"}:KernelSpring"\n\n'
            f'[sensors]\nkind = "{directory / "sensor.py"}:KernelSensor"\n\n'
            f'[actuators]\nkind = "{directory / "actuator.py"}:KernelActuator"\n')
    if monitor:
        text += f'\n[[monitors]]\nkind = "{directory / "monitor.py"}:KernelMonitor"\n'
    path.write_text(text)
    return path


def test_components_named_in_the_toml_run_compiled_and_equal_the_oracle(robot, task, plugins, plugin_dir, tmp_path):
    from conftest import each_task_solved_once

    from exosmc.experiments import Config, build
    from exosmc.experiments.runs import run_controller

    with each_task_solved_once():
        config = Config.from_toml(_toml(tmp_path / "c.toml", plugin_dir))
        setup = build(config, controllers=["computed-torque"])
        result = run_controller(setup, "computed-torque", duration=0.4)
        assert result.info.loop == "compiled"
        want, _ = _oracle(plugins, robot, exosmc.ComputedTorquePD(robot), setup.task, 0.4)
        np.testing.assert_allclose(result.q, want, rtol=0, atol=1e-9)
        # the merged configuration names them, and builds the same run again
        again = tmp_path / "merged.toml"
        again.write_text(config.to_toml())
        rerun = run_controller(build(Config.from_toml(again), controllers=["computed-torque"]), "computed-torque",
                               duration=0.4)
        np.testing.assert_array_equal(rerun.q, result.q)

        monitored = build(Config.from_toml(_toml(tmp_path / "m.toml", plugin_dir, monitor=True)),
                          controllers=["computed-torque"])
        stopped = run_controller(monitored, "computed-torque", duration=2.0)
        _, stop = _oracle(plugins, robot, exosmc.ComputedTorquePD(robot), monitored.task, 2.0, limit=plugins.LIMIT)
        assert stopped.status == "elbow" and len(stopped.t) == stop and stopped.info.loop == "compiled"


@pytest.mark.parametrize("table, words", [
    ('[sensors]\nkind = "laser"\n', ["sensors.kind = 'laser' is unknown", "allowed: encoder"]),
    ('[actuators]\nkind = "nowhere.py:Drive"\n', ["actuators.kind", "nowhere.py not found"]),
    ('[[monitors]]\nlimit = 1\n', ["monitors[0].kind: missing"]),
    ('[plant.spring]\nkind = "spring"\n', ["plant.spring.kind = 'spring'", "path/to/file.py:ClassName"]),
])
def test_a_kind_that_cannot_be_had_is_refused_in_one_line_naming_the_key(capsys, tmp_path, table, words):
    from conftest import one_line_error, run_cli

    config = tmp_path / "c.toml"
    config.write_text(table)
    code, _, err = run_cli(capsys, "simulate", "--controller", "computed-torque", "--config", config,
                           "--no-progress", "--out", tmp_path / "o")
    one_line_error(code, err, *words)


def test_an_option_the_named_class_does_not_declare_is_refused(capsys, tmp_path, plugin_dir):
    from conftest import one_line_error, run_cli

    config = tmp_path / "c.toml"
    config.write_text(f'[sensors]\nkind = "{plugin_dir / "sensor.py"}:KernelSensor"\nnoise_std = 0.1\n')
    code, _, err = run_cli(capsys, "simulate", "--controller", "computed-torque", "--config", config,
                           "--no-progress", "--out", tmp_path / "o")
    one_line_error(code, err, "sensors.noise_std", "unknown")


def test_installed_components_are_found_by_their_entry_point_names(robot, task, plugin_dir, monkeypatch, tmp_path):
    """A package declaring a sensor under ``exosmc.sensors`` (here: an entry point made in the
    test) is named by its entry-point name in the TOML; a plant part under ``exosmc.plant_parts``
    becomes a registered part."""
    from importlib import metadata

    from exosmc import plugins as plugin_module
    from exosmc.experiments import Config, build
    from exosmc.experiments.runs import run_controller
    from exosmc.plant import contract, registry as part_registry
    from exosmc.sim import registry

    (tmp_path / "exosmc_test_sensor_plugin.py").write_text(_HEADER + FILES["sensor.py"])
    monkeypatch.syspath_prepend(str(tmp_path))
    point = metadata.EntryPoint(name="biased", value="exosmc_test_sensor_plugin:KernelSensor", group="exosmc.sensors")
    monkeypatch.setattr(plugin_module.metadata, "entry_points",
                        lambda group: [point] if group == "exosmc.sensors" else [])
    monkeypatch.setattr(registry, "_installed", {})
    assert "biased" in registry.kinds("sensors") and "encoder" in registry.kinds("sensors")
    config = Config.from_dict({"plant": {"scenario": "nominal"}, "sensors": {"kind": "biased"}})
    result = run_controller(build(config, controllers=["computed-torque"]), "computed-torque", duration=0.1)
    assert result.info.loop == "compiled"
    np.testing.assert_array_equal(result.q_meas, result.q + BIAS)

    spring = types.SimpleNamespace()
    exec(compile(_HEADER + FILES["spring.py"], "spring.py", "exec"), vars(spring))
    monkeypatch.setattr(part_registry, "_scanned", False)
    monkeypatch.setattr(part_registry, "entry_point_classes", lambda group: {"spring": spring.KernelSpring})
    try:
        assert part_registry.part_types()["spring"] is spring.KernelSpring
    finally:
        contract.PART_TYPES.pop("spring", None)


def test_a_configuration_that_names_no_kind_reads_and_writes_as_before():
    """A stored configuration or campaign definition from before the kinds (no ``kind``, no
    ``[[monitors]]``) builds today's encoders and drives, and the merged configuration of the
    defaults gains no key: stored campaigns compare equal to a new one of the same definition."""
    from exosmc.experiments import Config
    from exosmc.sim import DeviceActuator, EncoderSensor

    old = {"plant": {"scenario": "device"}, "sensors": {"noise_std": 2e-5}, "actuators": {"delay_samples": 2}}
    config = Config.from_dict(old)
    assert type(config.sensors) is EncoderSensor and type(config.actuators) is DeviceActuator
    assert config.kinds == {"sensors": "encoder", "actuators": "device"} and config.monitors == ()
    merged = config.merged(7)
    assert "kind" not in merged["sensors"] and "kind" not in merged["actuators"] and "monitors" not in merged
    assert Config.from_dict(merged).merged(7) == merged
