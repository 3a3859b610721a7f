"""Figures of a gain search: the trials' failure rate against their 90 % workspace MSE (chattering
as colour, the defaults marked), the objectives trial by trial with the best so far, and which
parameters go with each objective (Spearman's rank correlation).

Every function takes plain rows (``controller``, ``trial``, ``failure_rate``, ``mse90``,
``chattering90``, and each parameter by name), one list per controller.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm

from exosmc.plots.style import controller_color, display_name, new_figure, save, style_axes, styled
from exosmc.plots.ticks import log_scale


@styled
def pareto_figure(by_controller: dict, pareto: dict, path=None):
    """Failure rate (%) against 90 % MSE (m^2, log) of every trial, coloured by its 90 %
    chattering index (N m/s, log); the Pareto trials ringed, trial 0 (the defaults) a star."""
    names = list(by_controller)
    fig = new_figure(height=3.6 * len(names) if len(names) > 1 else 4.5)
    axes = fig.subplots(len(names), 1, squeeze=False)[:, 0]
    chattering = [r["chattering90"] for rows in by_controller.values() for r in rows if r["chattering90"] > 0]
    norm = LogNorm(min(chattering), max(chattering)) if chattering and min(chattering) < max(chattering) else None
    for ax, name in zip(axes, names):
        rows = by_controller[name]
        x = np.array([r["mse90"] for r in rows])
        y = 100 * np.array([r["failure_rate"] for r in rows])
        c = np.array([r["chattering90"] for r in rows])
        drawn = ax.scatter(x, y, c=c, norm=norm, cmap="viridis", s=22, zorder=2)
        front = {r["trial"] for r in pareto.get(name, [])}
        ring = [i for i, r in enumerate(rows) if r["trial"] in front]
        ax.scatter(x[ring], y[ring], s=70, facecolors="none", edgecolors="#d55e00", linewidths=1.2, zorder=3,
                   label="Pareto")
        first = [i for i, r in enumerate(rows) if r["trial"] == 0]
        ax.scatter(x[first], y[first], marker="*", s=180, color=controller_color(name), edgecolors="black",
                   zorder=4, label="defaults (trial 0)")
        log_scale(ax, "x")
        ax.set_xlabel("90 % workspace MSE (m²; a run that did not finish counts as its penalty)")
        ax.set_ylabel("failure rate (%)")
        ax.set_ylim(-5, 105)
        ax.set_title(display_name(name), fontsize="medium")
        ax.legend(fontsize="small", loc="upper right")
        style_axes(ax)
        if norm is not None:
            fig.colorbar(drawn, ax=ax, label="90 % chattering (N m/s)")
    save(fig, path)
    return fig


@styled
def history_figure(by_controller: dict, path=None):
    """Each searched objective trial by trial (dots) and the best so far (line), per controller."""
    panels = (("failure_rate", "failure rate (%)", 100.0, False), ("mse90", "90 % MSE (m²)", 1.0, True),
              ("chattering90", "90 % chattering (N m/s)", 1.0, True))
    fig = new_figure(height=6.5)
    axes = fig.subplots(len(panels), 1, sharex=True)
    for ax, (key, label, factor, log) in zip(axes, panels):
        for name, rows in by_controller.items():
            trials = np.array([r["trial"] for r in rows])
            values = factor * np.array([r[key] for r in rows])
            ax.plot(trials, values, ".", color=controller_color(name), alpha=0.5)
            ax.step(trials, np.minimum.accumulate(values), where="post", color=controller_color(name),
                    label=display_name(name))
        if log:
            log_scale(ax, "y")
        ax.set_ylabel(label)
        style_axes(ax)
    axes[-1].set_xlabel("trial")
    axes[0].legend(fontsize="small", loc="upper right")
    save(fig, path)
    return fig


@styled
def importance_figure(importance: dict, path=None):
    """|Spearman rho| of each parameter with each searched objective, per controller (bars)."""
    names = list(importance)
    fig = new_figure(height=max(3.0, 0.25 * sum(len(v) for v in importance.values()) + 1.5 * len(names)))
    axes = fig.subplots(len(names), 1, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        table = importance[name]  # {parameter: {objective: rho}}
        parameters = list(table)
        objectives = list(next(iter(table.values()))) if table else []
        height = 0.8 / max(len(objectives), 1)
        for j, objective in enumerate(objectives):
            rho = [abs(table[p][objective]) if table[p][objective] is not None else 0.0 for p in parameters]
            ax.barh(np.arange(len(parameters)) + j * height, rho, height=height, label=objective)
        ax.set_yticks(np.arange(len(parameters)) + 0.4 - height / 2, parameters, fontsize="x-small")
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.set_xlabel("|Spearman rank correlation| with the objective, over the trials")
        ax.set_title(display_name(name), fontsize="medium")
        ax.legend(fontsize="small", loc="lower right")
        style_axes(ax)
    save(fig, path)
    return fig
