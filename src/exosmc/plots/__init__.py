"""Figures of closed-loop runs: the paper's Figures 2-5, a one-run overview, parameter
sweeps, the comparison of every controller and robustness campaigns.

Every function builds a :class:`matplotlib.figure.Figure` without pyplot (no window, no global
backend), returns it, and saves it when given a path. Controllers keep the same display name and
colour in every figure (:func:`display_name`, :func:`controller_color`).
"""

from exosmc.plots.campaign import plot_mse_against, plot_mse_ecdf, plot_rates
from exosmc.plots.compare import plot_compare_bars, plot_compare_mse, plot_error_norms
from exosmc.plots.joints import fig3_joints, fig4_errors, fig5_torques
from exosmc.plots.result import plot_result
from exosmc.plots.style import controller_color, display_name
from exosmc.plots.sweep import plot_sweep
from exosmc.plots.workspace import fig2_workspace

__all__ = [
    "controller_color", "display_name", "fig2_workspace", "fig3_joints",
    "fig4_errors", "fig5_torques", "plot_compare_bars", "plot_compare_mse", "plot_error_norms", "plot_result",
    "plot_mse_against", "plot_mse_ecdf", "plot_rates", "plot_sweep",
]
