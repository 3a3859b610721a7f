"""``exosmc export c``: a controller of a configuration as dependency-free C, in a directory of its own."""

from __future__ import annotations

from pathlib import Path

from exosmc.control import registry
from exosmc.control.export_c import export_files
from exosmc.control.kernel import HasKernel
from exosmc.experiments.config import Config, ConfigError
from exosmc.files import ResultDirectory, write_text
from exosmc.model import RobotFileError, load_robot


def exported_controller(config: Config, ref: str):
    """Controller ``ref`` on the nominal robot of ``config`` with its gains (ConfigError if it has
    no compiled law kernel to translate)."""
    try:
        robot = load_robot(config.robot.file)
    except RobotFileError as error:
        raise ConfigError(f"robot.file: {error}") from None
    cls = registry.controller_class(ref)
    controller = registry.make_controller(ref, robot, **config.controller_gains(cls.name))
    if not isinstance(controller, HasKernel) or not controller.law_kernel.compiled:
        raise ConfigError(f"--controller {ref}: has no compiled law kernel, so there is no kernel source to "
                          "translate to C (a built-in law, or a CompiledLaw of your own, has one)")
    return controller


def write_c_export(config: Config, ref: str, out) -> list[str]:
    """Write ``exosmc_<id>.c``, ``.h``, ``main.c``, ``Makefile`` and ``README`` of controller ``ref``
    into ``out`` (whole or not at all); returns the file names."""
    files = export_files(exported_controller(config, ref))
    with ResultDirectory(Path(out), kind="export-c", controller=ref) as staging:
        for name, text in files.items():
            write_text(staging / name, text)
    return list(files)
