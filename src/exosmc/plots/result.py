"""Overview figure of one closed-loop run (what :meth:`exosmc.sim.Result.plot` shows)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from exosmc.plots.style import (
    FIG_WIDTH,
    FUNNEL_COLOR,
    SMALL_FONT_SIZE,
    controller_color,
    display_name,
    new_figure,
    robust_peak,
    save,
    style_axes,
    styled,
    symlog_threshold,
)
from exosmc.plots.workspace import draw_paths

#: One colour per joint (matplotlib's tab10, which does not reuse the controller colours' role).
JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                "#bcbd22", "#17becf")
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")


def _title(result) -> str:
    title = display_name(result.controller)
    scenario = result.info.plant.get("scenario") if isinstance(result.info.plant, dict) else None
    return f"{title}, scenario '{scenario}'" if scenario else title


@styled
def plot_result(result, path=None) -> Figure:
    """One run at a glance: joint errors (with the funnel), torques, workspace path and error.

    Parameters
    ----------
    result : exosmc.sim.Result
    path : path-like, optional
        Where to save the figure (format by the suffix).

    Returns
    -------
    matplotlib.figure.Figure
        Four panels: (a) e = q - q_d per joint in rad, with +-delta phi(t) if the controller has a
        funnel, on a symmetric-log axis when the funnel dwarfs the error; (b) tau per joint in N m;
        (c) the desired and actual end-effector paths in 3-D; (d) x - x_d per axis in m.
    """
    fig = new_figure(FIG_WIDTH, 6.0)
    grid = fig.add_gridspec(2, 2)
    ax_e = fig.add_subplot(grid[0, 0])
    ax_tau = fig.add_subplot(grid[0, 1], sharex=ax_e)
    ax_ws = fig.add_subplot(grid[1, 0], projection="3d")
    ax_xe = fig.add_subplot(grid[1, 1], sharex=ax_e)
    t, e, n = result.t, result.e, result.q.shape[1]

    joint_lines = []
    for j in range(n):
        color = JOINT_COLORS[j % len(JOINT_COLORS)]
        line, = ax_e.plot(t, e[:, j], color=color, lw=0.8, label=f"Joint {j + 1}")
        ax_tau.plot(t, result.tau[:, j], color=color, lw=0.7)
        joint_lines.append(line)
    funnel = result.funnel()
    extra = []
    top = float(np.nanmax(np.abs(e))) if e.size else 1.0
    peaks = [robust_peak(e)]
    if funnel is not None:
        same = np.allclose(funnel, funnel[:, :1])
        for j in range(1 if same else n):
            color = FUNNEL_COLOR if same else JOINT_COLORS[j % len(JOINT_COLORS)]
            upper, = ax_e.plot(t, funnel[:, j], color=color, lw=1.0, ls=(0, (2, 1.5)), zorder=6,
                               label="Funnel ±δφ(t)" if j == 0 else None)
            lower, = ax_e.plot(t, -funnel[:, j], color=color, lw=1.0, ls=(0, (2, 1.5)), zorder=6)
            upper.set_gid("funnel-upper")
            lower.set_gid("funnel-lower")
            if j == 0:
                extra.append(upper)
        top = max(top, float(np.nanmax(funnel)))
        peaks.append(float(np.nanmin(funnel)))
    peaks.append(top)
    threshold = symlog_threshold(peaks)
    if threshold is not None:
        ax_e.set_yscale("symlog", linthresh=threshold)
        bound = 10 ** np.ceil(np.log10(max(top, threshold) * 1.05))
        ax_e.set_ylim(-bound, bound)
        ax_e.axhspan(-threshold, threshold, color="#f2f2f2", zorder=0, lw=0)
        ax_e.set_title(f"(a) Joint error (symlog axis, linear within ±{threshold:.0e} rad)",
                       fontsize=SMALL_FONT_SIZE + 0.5)
    else:
        ax_e.set_title("(a) Joint error", fontsize=SMALL_FONT_SIZE + 0.5)
    ax_e.set_ylabel("$e = q - q_d$ (rad)")
    ax_tau.set_ylabel("τ (N m)")
    ax_tau.set_title("(b) Joint torque", fontsize=SMALL_FONT_SIZE + 0.5)

    xe = result.workspace_error
    for k, name in enumerate("xyz"):
        ax_xe.plot(t, xe[:, k], color=AXIS_COLORS[k], lw=0.8, label=f"${name} - {name}_d$")
    ax_xe.set_ylabel("Workspace error (m)")
    ax_xe.set_title("(d) End-effector position error", fontsize=SMALL_FONT_SIZE + 0.5)
    # room at the top of the panel for its legend, so that it covers no data
    finite = xe[np.isfinite(xe)]
    if finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        span = (hi - lo) or max(abs(hi), 1e-6)
        ax_xe.set_ylim(lo - 0.05 * span, hi + 0.3 * span)
    ax_xe.legend(loc="upper center", fontsize=SMALL_FONT_SIZE, frameon=False, ncol=3)
    for ax in (ax_e, ax_tau, ax_xe):
        style_axes(ax)
    ax_tau.set_xlabel("t (s)")
    ax_xe.set_xlabel("t (s)")
    ax_e.set_xlabel("t (s)")
    ax_xe.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))

    draw_paths(ax_ws, [("Actual", controller_color(result.controller), result)], result.x_d)
    ax_ws.set_title("(c) End-effector path: desired dashed, actual solid, • start",
                    fontsize=SMALL_FONT_SIZE + 0.5)

    handles = joint_lines + extra
    fig.legend(handles, [line.get_label() for line in handles], loc="outside lower center",
               ncol=min(len(handles), 4), frameon=False, fontsize=SMALL_FONT_SIZE)
    fig.suptitle(_title(result), fontsize=SMALL_FONT_SIZE + 2)
    save(fig, path)
    return fig
