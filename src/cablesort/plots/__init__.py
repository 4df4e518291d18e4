"""Figures drawn from benchmark results (matplotlib, headless)."""

from cablesort.plots.force_trace import load_trial, plot_force_trace

__all__ = ["load_trial", "plot_force_trace"]
