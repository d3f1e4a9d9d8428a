"""Rendering: 3-D frames of a multirotor (`MultirotorRenderer`), an interactive
window for them (`HumanWindow`), episode videos at a stated frame rate
(`FrameSkipRecordVideo`) and multi-panel episode plots (`plot_episode`).

Everything here draws on matplotlib Agg canvases built from
`matplotlib.figure.Figure` directly, so it works headless and leaves no pyplot
state behind; only `HumanWindow` uses pyplot.
"""

try:
    import matplotlib  # noqa: F401
except ModuleNotFoundError as exc:  # the bare install has no matplotlib
    raise ModuleNotFoundError(
        "rendering needs matplotlib: pip install 'multirotor-gym[render]'", name="matplotlib"
    ) from exc

from multirotor_gym.rendering.plotting import plot_episode
from multirotor_gym.rendering.renderer import CCW_COLOR, CW_COLOR, HumanWindow, MultirotorRenderer
from multirotor_gym.rendering.video import FrameSkipRecordVideo, frame_skip

__all__ = [
    "CCW_COLOR",
    "CW_COLOR",
    "FrameSkipRecordVideo",
    "HumanWindow",
    "MultirotorRenderer",
    "frame_skip",
    "plot_episode",
]
