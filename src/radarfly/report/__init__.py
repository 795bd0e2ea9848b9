"""Figures (matplotlib PNG) and the interactive HTML report (plotly)."""
