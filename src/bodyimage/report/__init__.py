"""Rendering, plots, HTML report and video."""
