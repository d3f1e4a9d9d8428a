"""Rendering: 3-D frames of a multirotor (`MultirotorRenderer`), an interactive
window for them (`HumanWindow`) and multi-panel episode plots (`plot_episode`).

Everything here draws on matplotlib Agg canvases built from
`matplotlib.figure.Figure` directly, so it works headless and leaves no pyplot
state behind; only `HumanWindow` uses pyplot.
"""

from multirotor_gym.rendering.plotting import plot_episode
from multirotor_gym.rendering.renderer import CCW_COLOR, CW_COLOR, HumanWindow, MultirotorRenderer

__all__ = ["CCW_COLOR", "CW_COLOR", "HumanWindow", "MultirotorRenderer", "plot_episode"]
