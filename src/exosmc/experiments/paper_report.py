"""The HTML report of ``exosmc paper``: tables, figures, the scenario, and what differs from the paper."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exosmc.control import registry
from exosmc.experiments.compare import compare_hint
from exosmc.experiments.paper_reference import (CLAIMS_HEADER, PAPER_CONTROLLERS, PAPER_SMC_JOINT_ERROR,
                                                PAPER_TABLE_II, TABLE2_HEADER, claims_rows, table2_rows)
from exosmc.plant import DEFAULT_SEED, part_types
from exosmc.experiments.animate import viewer_sections
from exosmc.experiments.device_report import device_sections
from exosmc.report import Figure, Heading, Paragraph, Table, format_number, write_report

_FIGURES = (
    ("fig2_workspace.png", "Figure 2. End-effector path in the workspace: desired rectangle and both controllers."),
    ("fig3_joints.png", "Figure 3. Joint tracking: desired and actual joint angles."),
    ("fig4_errors.png", "Figure 4. Joint tracking errors with the prescribed funnel +-delta phi(t)."),
    ("fig5_torques.png", "Figure 5. Control torques."),
)


def _scenario_rows(describe: dict) -> list[list[str]]:
    rows = [["true total mass (robot + wearer's arm)", f"{describe['true_total_mass_kg']:.3g} kg"]]
    for part in part_types():
        value = describe.get(part)
        if value is None:
            rows.append([part, "off"])
            continue
        text = "; ".join(f"{k} = {v}" for k, v in value.items())
        rows.append([part, text])
    return rows


def _repeated_options(setup) -> str:
    """The options that put ``exosmc compare`` on this run's plant and task (a config file aside)."""
    options = ""
    if setup.config.plant.scenario != "paper":
        options += f" --scenario {setup.config.plant.scenario}"
    if setup.seed != DEFAULT_SEED:
        options += f" --seed {setup.seed}"
    if setup.sim.duration is not None:
        options += f" --duration {setup.sim.duration:g}"
    return options


def write_paper_report(path: Path, setup, summary: dict, metrics: dict, out: Path) -> Path:
    """Write ``report.html`` for one ``exosmc paper`` run."""
    ppf, smc = (metrics[name] for name in PAPER_CONTROLLERS)
    paper_ppf, paper_smc = (", ".join(format_number(v) for v in PAPER_TABLE_II[name]) for name in PAPER_CONTROLLERS)
    stability = summary["stability_condition_26"]
    n_bar = np.asarray(stability["n_bar_measured"])
    sim = summary["sim"]
    smc_j12 = max(smc["joint_max"][0], smc["joint_max"][1])
    diverged = [registry.display_name(n) for n, entry in summary["controllers"].items() if entry["diverged"]]
    held = [f"{registry.display_name(n)} ({entry['protective_stop']})" for n, entry in summary["controllers"].items()
            if entry.get("protective_stop")]
    others = [n for n in metrics if n not in PAPER_CONTROLLERS]

    sections = [
        Paragraph(
            "This page reproduces the simulation of Abdallah, Kali, Saad, Fareh and Bettayeb, \"Robust Fast "
            "Terminal SMC with Prescribed Performance for a Wearable Exoskeleton Robot\" (IEEE PEDS 2023): "
            "the 7-DoF ETS-MARSE exoskeleton takes the wearer's arm once around a rectangle in the "
            f"workspace in {setup.task.duration:g} s, under the proposed PPF-FTSMC (paper eqs. 6-23, gains "
            "eq. 27) and the conventional SMC (eqs. 28-29), on the same plant, task and perturbation. "
            f"Scenario \"{summary['scenario']['scenario']}\", seed {summary['seed']}; the controllers run at "
            f"{1.0 / sim['dt']:g} Hz with the torque held between samples (zero-order hold) and the plant is "
            f"integrated by fixed-step RK4 with {sim['substeps']} step(s) per sample."
        ),
        Heading("Table II: workspace mean square error (m^2)"),
        Table("Our numbers beside the paper's Table II, and the ratio of the two controllers per axis.",
              TABLE2_HEADER, table2_rows(metrics)),
        Heading("The paper's other claims, measured"),
        Table("Chattering index = total variation of the torques per second. Steady = after "
              f"t >= {ppf['transient']:g} s. The phi_f band is {ppf['band']:g} rad for both controllers.",
              CLAIMS_HEADER, claims_rows(metrics)),
    ]
    for filename, caption in _FIGURES:
        sections.append(Figure(caption, out / filename))
    sections += viewer_sections(out)

    sections += [
        Heading("How our numbers compare with the paper's"),
        Paragraph(
            f"Proposed controller: our workspace MSE is {format_number(ppf['mse_x'])}, {format_number(ppf['mse_y'])} and "
            f"{format_number(ppf['mse_z'])} m^2 on X, Y and Z, against the paper's {paper_ppf} m^2. "
            f"Its largest joint error after the transient is {format_number(max(ppf['steady_joint_max']))} rad, "
            f"inside the final funnel phi_f = {ppf['band']:g} rad, with {ppf['funnel_exits']} funnel exit(s)."
        ),
        Paragraph(
            f"Conventional SMC: our MSE is {format_number(smc['mse_x'])}, {format_number(smc['mse_y'])} and {format_number(smc['mse_z'])} "
            f"m^2 against the paper's {paper_smc} m^2, and its largest error on joints 1-2 is "
            f"{format_number(smc_j12)} rad, against the paper's \"almost {PAPER_SMC_JOINT_ERROR:g} rad\". "
            + ("Ours is far worse than the paper's. " if smc_j12 > 2 * PAPER_SMC_JOINT_ERROR else "")
            + "The reason is structural, not numerical: its sliding variable sigma = de + beta e obeys "
            "dsigma/dt = N - M sign(sigma), so it rejects only a lumped uncertainty |N| < M = 0.1 rad/s^2. "
            "Above that, sigma integrates N and the joint error drifts at about N / beta. Along our run "
            f"the measured |N| reaches {', '.join(format_number(v) for v in n_bar)} rad/s^2 on joints 1-7: the "
            "wearer's arm (absent from the nominal model), the parameter error, friction and tau_p "
            "together. The paper does not say what uncertainty it simulated. The sensitivity study "
            "(exosmc sweep: each controller's MSE from the nominal model to twice this scenario) puts "
            "the conventional SMC at the paper's error level (MSE Z about 4e-4 m^2, about 0.1 rad on "
            "joints 1-2) at about 2 % of this scenario's uncertainty."
        ),
        Paragraph(
            "The PPF-FTSMC's robustness comes from the transformed error: near e = 0, r phi is about "
            "1/(delta phi), so an uncertainty N enters the sliding dynamics as N/phi and is met by the "
            "k deps and beta_2 |s|^nu_1 terms with gains effectively multiplied by 1/phi. "
            + (f"Diverged runs: {', '.join(diverged)}." if diverged else "No run diverged.")
            + (f" Stopped by the safety monitor: {'; '.join(held)}." if held else "")
            + (f" Also run: {', '.join(registry.display_name(n) for n in others)} (figures and claims table)."
               if others else " Other controllers side by side: exosmc paper --controllers LIST.")
        ),
        Paragraph(compare_hint(_repeated_options(setup)) + "."),
        Heading("Stability condition (26)"),
        Table(
            "beta_4,i >= N_bar,i |r_i phi_i| along the PPF-FTSMC run, with N_bar the largest |N| measured "
            "along the same run.",
            ["joint", "N_bar measured (rad/s^2)", "beta_4 in use", "beta_4 required", "share of samples where (26) held",
             "largest N_bar that beta_4 covers (rad/s^2)"],
            [[str(j + 1), format_number(n_bar[j]), format_number(np.broadcast_to(stability["beta_4"], n_bar.shape)[j]),
              format_number(stability["required_beta_4"][j]), f"{stability['fraction_of_samples_held'][j]:.1%}",
              format_number(stability["max_n_bar_covered"][j])] for j in range(len(n_bar))],
        ),
        Paragraph(
            "The condition does not hold with the paper's beta_4 = 0.3: with phi_f = 0.01 it covers only "
            "|N| of a few 1e-3 rad/s^2. The tracking shown above is therefore not guaranteed by the "
            "paper's Lyapunov argument; it comes from the large effective gains of the other terms. We "
            "report the condition as it is."
        ),
        Heading("The scenario"),
        Table("The true plant (the controllers see only the nominal model).", ["part", "values"],
              _scenario_rows(summary["scenario"])),
        Paragraph(
            "Parameter error: every link 15 % heavier, 15 % more inertia, centres of mass 5 mm off (what a "
            "CAD-derived nominal model typically misses: cables, fasteners, drivers). Wearer: a relaxed "
            "75 kg, 1.75 m adult arm from de Leva (1996), strapped to links 3, 5 and 7, unknown to the "
            "controller. Friction: harmonic-drive viscous and Coulomb friction. tau_p: a 0.5 Hz effort, a "
            "5 Hz tremor, a step at 4 s and 20 Hz band-limited noise, tapering from shoulder to wrist. "
            "These sizes were chosen to be plausible for the real device, not tuned per axis to hit the "
            "paper's numbers."
        ),
        *device_sections(summary),
        Heading("What is estimated"),
        Paragraph(
            "No public source gives ETS-MARSE's link lengths or inertial parameters, and the paper gives no "
            "sampling time, integrator, uncertainty, disturbance or trajectory size. Our estimates: upper "
            "arm 0.26 m, forearm 0.25 m, hand grip 0.08 m from the wrist; link masses 1.8 to 0.4 kg (7.4 kg "
            "in all) for an aluminium exoskeleton; actuator rotor inertias reflected through 100-120:1 "
            "harmonic drives (0.26 to 0.01 kg m^2); a 0.15 m x 0.10 m rectangle in a plane tilted 27 degrees "
            "from the vertical, in front of the shoulder; 1 kHz sampling. Each estimate and its reasoning "
            "is in exosmc/robots/ets_marse.toml; replace that file with identified parameters to use your "
            "own robot."
        ),
        Heading("Versions and wall time"),
        Table("", ["item", "value"],
              [[k, v] for k, v in summary["versions"].items()]
              + [["simulation wall time", f"{summary['wall_time_s']['simulation']:.2f} s"]]),
    ]
    return write_report(path, title="exosmc: PPF-FTSMC on ETS-MARSE, the paper's experiment reproduced",
                        sections=sections)
