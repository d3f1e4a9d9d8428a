"""3-D frame renderer for one multirotor (matplotlib, Agg canvas, headless).

Frames and signs
----------------
The simulator works in the world frame NED (x north, y east, z down) and the
body frame FRD (b1 forward, b2 right, b3 down). For drawing, every world point
(x, y, z) is mapped to the plot axes as

    plot x = east = y,   plot y = north = x,   plot z = altitude = -z

i.e. an East-North-Up frame. ENU is right-handed like matplotlib's 3-D axes, so
the picture is not mirrored: a rotor on the vehicle's right (+b2) appears on the
right when the vehicle is seen from behind, and "clockwise seen from above"
(sigma_i = +1) looks clockwise from above in the image. (North-East-Up, the
obvious alternative, is left-handed and would mirror the airframe.)

Only `MultirotorRenderer.render` and `HumanWindow` touch matplotlib. The
renderer builds a `matplotlib.figure.Figure` on a `FigureCanvasAgg` directly,
never pyplot, so it leaves no global figure state behind and works without a
display. `HumanWindow` is the only place that imports pyplot.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

# Registers the "3d" projection (import has the side effect we need).
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from multirotor_gym.physics.state import N_BODY, POSITION, QUATERNION, quat_to_rotation

__all__ = ["CAMERAS", "CCW_COLOR", "CW_COLOR", "HumanWindow", "MultirotorRenderer"]

CAMERAS = ("chase", "fixed")

# Colours. The two spin colours are kept well apart from each other and from the
# body-axis colours so that they can be told apart by eye and by pixel tests.
CW_COLOR = "#ff7f0e"  # sigma = +1, clockwise seen from above (orange)
CCW_COLOR = "#9467bd"  # sigma = -1, counter-clockwise seen from above (purple)
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f5fbf")  # b1 red, b2 green, b3 blue
ARM_COLOR = "#303030"
TRAIL_COLOR = "#4a90c0"
REFERENCE_COLOR = "#7f7f7f"
TARGET_COLOR = "#e0115f"
SHADOW_COLOR = "#b0b0b0"
DISK_FACE_ALPHA = 0.35

_DPI = 100.0
_DISK_SEGMENTS = 28
_CHASE_ELEVATION = 20.0  # deg: a little above the vehicle, looking slightly down
_FIXED_ELEVATION = 25.0
_FIXED_AZIMUTH = -60.0  # deg, matplotlib's default: camera to the south-east


def _ned_to_plot(points: np.ndarray) -> np.ndarray:
    """(..., 3) NED -> (..., 3) plot coordinates (east, north, altitude)."""
    return np.stack([points[..., 1], points[..., 0], -points[..., 2]], axis=-1)


def _as_points(name: str, value: Any, *, single: bool = False) -> np.ndarray:
    """Validate a (3,) point or a (K, 3) polyline given in world NED."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if single:
        if arr.shape != (3,):
            raise ValueError(f"{name} must have shape (3,) (north, east, down) [m], got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    elif arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (K, 3) of NED points [m], got {arr.shape}")
    return arr


def _polyline(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plot-frame x, y, z arrays of an NED polyline (NaN rows break the line)."""
    p = _ned_to_plot(points)
    return p[:, 0], p[:, 1], p[:, 2]


class MultirotorRenderer:
    """Render a multirotor state as an RGB image with a 3-D matplotlib view.

    Each frame shows, in the plot's east / north / altitude axes (see the module
    docstring for the NED -> ENU mapping):

    * the arms, straight lines from the CG to each rotor hub;
    * the rotor disks, circles of radius ``spec.rotor_radius`` in the rotor plane
      (the body b1-b2 plane through the hub; rotors are assumed untilted, as in
      the physics), rotated by the attitude, filled and outlined in `CW_COLOR`
      (sigma = +1, clockwise seen from above) or `CCW_COLOR` (sigma = -1);
    * the body axes b1 (forward, red), b2 (right, green), b3 (down, blue) as short
      arrows from the CG;
    * a dashed drop line from the CG to the floor of the view box and the
      airframe's shadow on that floor, as depth cues;
    * optionally the trail of past positions, a target marker, a reference path
      (e.g. a trajectory preview) and a text overlay (top left);
    * a legend for the spin colours and body axes (``legend=True``).

    Cameras:

    * ``"fixed"``: a world-fixed cube of half-width ``view_radius`` (default
      3 m) around ``center`` (NED, constructor), or else around the first target
      passed to `render` (frozen there until `reset`), or else the origin. The
      view direction is fixed (from the south-east, 25 deg above the horizon).
    * ``"chase"``: a cube of half-width ``view_radius`` (default twice
      the vehicle's radius) centred on the vehicle every frame, seen from behind
      the vehicle's heading (the horizontal projection of b1) and 20 deg above it.

    The figure, axes and all artists are built once; `render` only updates
    their data, then draws the Agg canvas and copies its buffer.

    Args:
        spec: the `VehicleSpec` (rotor layout, spins, rotor radius).
        width, height: output image size [px].
        camera: ``"chase"`` or ``"fixed"``.
        view_radius: half-width of the view cube [m]; None picks a default.
        center: fixed camera only: centre of the view cube, NED [m].
        legend: draw the colour legend.
    """

    def __init__(
        self,
        spec,
        width: int = 480,
        height: int = 480,
        camera: str = "chase",
        view_radius: float | None = None,
        *,
        center: Any = None,
        legend: bool = True,
    ) -> None:
        for attr in ("rotor_positions", "spin_directions", "rotor_radius", "num_rotors"):
            if not hasattr(spec, attr):
                raise ValueError(f"spec must be a VehicleSpec (missing {attr!r}), got {type(spec).__name__}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 16:
                raise ValueError(f"{name} must be an integer >= 16 [px], got {value!r}")
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
        self.spec = spec
        self.width = int(width)
        self.height = int(height)
        self._camera = camera
        self._positions = np.asarray(spec.rotor_positions, dtype=np.float64)  # (N, 3) body FRD
        self._sigma = np.asarray(spec.spin_directions, dtype=np.float64)
        self._n = int(spec.num_rotors)
        self._radius = float(spec.rotor_radius)
        # Vehicle "radius": farthest rotor tip from the CG in the rotor plane.
        self._span = float(np.max(np.linalg.norm(self._positions[:, :2], axis=1)) + self._radius)

        if view_radius is None:
            view_radius = 2.0 * self._span if camera == "chase" else 3.0
        try:
            view_radius = float(view_radius)
        except (TypeError, ValueError):
            raise ValueError(f"view_radius must be a positive number [m] or None, got {view_radius!r}") from None
        if not (math.isfinite(view_radius) and view_radius > 0):
            raise ValueError(f"view_radius must be a positive finite number [m] or None, got {view_radius!r}")
        self.view_radius = view_radius

        self._center = None if center is None else _as_points("center", center, single=True)
        self._frozen_center: np.ndarray | None = None
        self._azimuth = -90.0  # chase: last valid azimuth (camera south, looking north)

        # Rotor-disk template in the body frame: unit circle in the b1-b2 plane.
        t = np.linspace(0.0, 2.0 * np.pi, _DISK_SEGMENTS, endpoint=False)
        self._circle = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1) * self._radius
        # Body-axis arrow template: shaft + two head strokes, NaN-separated so
        # one Line3D per axis draws it; head strokes lie in the plane of the
        # axis and the next body axis.
        arm_len = float(np.max(np.linalg.norm(self._positions, axis=1)))
        self._axis_len = 0.75 * arm_len
        self._axis_templates = []
        for k in range(3):
            e = np.eye(3)[k] * self._axis_len
            side = np.eye(3)[(k + 1) % 3] * self._axis_len
            tip, back = e, 0.72 * e
            self._axis_templates.append(
                np.array([[0, 0, 0], tip, [np.nan] * 3, back + 0.12 * side, tip, back - 0.12 * side])
            )

        self._build_figure(legend)

    # ------------------------------------------------------------------ setup
    @property
    def camera(self) -> str:
        return self._camera

    def _build_figure(self, legend: bool) -> None:
        w, h = self.width, self.height
        # Scale fonts and line widths with the image so small frames stay legible.
        s = float(np.clip(min(w, h) / 480.0, 0.55, 2.0))
        self._scale = s
        self.fig = Figure(figsize=(w / _DPI, h / _DPI), dpi=_DPI, facecolor="white")
        self.canvas = FigureCanvasAgg(self.fig)
        # The bottom strip is left to the legend so it never covers tick labels.
        bottom = min(max(0.07, 24.0 / h), 0.3) if legend else 0.0
        ax = self.fig.add_axes((0.0, bottom, 1.0, 1.0 - bottom), projection="3d")
        self.ax = ax
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=0.95)
        # Fixed draw order instead of mplot3d's per-artist depth sort, which
        # flickers between whole artists (a disk collection vs an arm line) as
        # the view turns: floor cues < paths < disks < arms < axes < markers.
        ax.computed_zorder = False
        ax.set_xlabel("east [m]", fontsize=8 * s, labelpad=-2 * s)
        ax.set_ylabel("north [m]", fontsize=8 * s, labelpad=-2 * s)
        ax.set_zlabel("altitude [m]", fontsize=8 * s, labelpad=-2 * s)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            # Fewer ticks: less text to lay out per frame and less clutter.
            axis.set_major_locator(MaxNLocator(4))
            axis.set_pane_color((0.96, 0.96, 0.96, 1.0))
        ax.tick_params(labelsize=7 * s, pad=-1 * s)

        lw = 1.6 * s
        empty = ([], [], [])
        (self._trail,) = ax.plot(*empty, zorder=1, color=TRAIL_COLOR, lw=1.2 * s, alpha=0.9)
        (self._reference,) = ax.plot(*empty, zorder=1.1, color=REFERENCE_COLOR, lw=1.2 * s, ls="--")
        (self._target,) = ax.plot(
            *empty, zorder=6, ls="none", marker="X", ms=9 * s, color=TARGET_COLOR, markeredgecolor="black", mew=0.6
        )
        (self._drop,) = ax.plot(*empty, zorder=0.5, color=SHADOW_COLOR, lw=0.9 * s, ls=":")
        (self._shadow,) = ax.plot(*empty, zorder=0.6, color=SHADOW_COLOR, lw=2.0 * s, solid_capstyle="round")
        (self._arms,) = ax.plot(*empty, zorder=3, color=ARM_COLOR, lw=2.6 * s, solid_capstyle="round")
        (self._hub,) = ax.plot(*empty, zorder=5, ls="none", marker="o", ms=4 * s, color=ARM_COLOR)
        face = [(*_rgb(CW_COLOR if sg > 0 else CCW_COLOR), DISK_FACE_ALPHA) for sg in self._sigma]
        edge = [(*_rgb(CW_COLOR if sg > 0 else CCW_COLOR), 1.0) for sg in self._sigma]
        dummy = [np.zeros((_DISK_SEGMENTS, 3)) for _ in range(self._n)]
        self._disks = Poly3DCollection(dummy, facecolors=face, edgecolors=edge, linewidths=1.8 * s, zorder=2)
        ax.add_collection3d(self._disks)
        self._axes_lines = [ax.plot(*empty, color=c, lw=lw, zorder=4)[0] for c in AXIS_COLORS]

        self._text = self.fig.text(
            0.02,
            0.98,
            "",
            ha="left",
            va="top",
            fontsize=8 * s,
            family="monospace",
            bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.85),
        )
        if legend:
            handles = [
                Patch(facecolor=CW_COLOR, edgecolor=CW_COLOR, label="CW (from above)"),
                Patch(facecolor=CCW_COLOR, edgecolor=CCW_COLOR, label="CCW"),
                Line2D([], [], color=AXIS_COLORS[0], lw=lw, label="b1 fwd"),
                Line2D([], [], color=AXIS_COLORS[1], lw=lw, label="b2 right"),
                Line2D([], [], color=AXIS_COLORS[2], lw=lw, label="b3 down"),
            ]
            self.fig.legend(
                handles=handles,
                loc="lower center",
                fontsize=6.5 * s,
                ncol=5,
                frameon=False,
                handlelength=1.2,
                handletextpad=0.4,
                columnspacing=0.9,
                borderaxespad=0.2,
            )
        self.fig.text(
            0.98,
            0.98,
            f"{getattr(self.spec, 'name', '')} | {self._camera}",
            ha="right",
            va="top",
            fontsize=7 * s,
            color="0.35",
        )

    def reset(self) -> None:
        """Forget the fixed camera's frozen centre and the chase camera's last azimuth."""
        self._frozen_center = None
        self._azimuth = -90.0

    # ----------------------------------------------------------------- render
    def render(
        self,
        state: np.ndarray,
        target: np.ndarray | None = None,
        trail: np.ndarray | None = None,
        reference: np.ndarray | None = None,
        text: str | None = None,
    ) -> np.ndarray:
        """Draw one frame and return it as a (height, width, 3) uint8 RGB array.

        Args:
            state: (13 + N,) state row (position NED, body velocity, quaternion
                body->world scalar first, body rates, rotor speeds).
            target: (3,) target position, NED [m], drawn as a marker.
            trail: (K, 3) past CG positions, NED [m] (NaN rows break the line).
            reference: (M, 3) reference path, NED [m], drawn dashed.
            text: overlay text (top left), e.g. time and errors.
        """
        state = self._check_state(state)
        tgt = None if target is None else _as_points("target", target, single=True)
        trl = None if trail is None else _as_points("trail", trail)
        ref = None if reference is None else _as_points("reference", reference)

        pos = state[POSITION]
        q = state[QUATERNION]
        R = quat_to_rotation(q / np.linalg.norm(q))  # body -> world (NED)

        # Vehicle geometry in world NED, then in plot coordinates.
        hubs = pos + self._positions @ R.T
        disks = hubs[:, None, :] + (self._circle @ R.T)[None, :, :]
        nan = np.full((1, 3), np.nan)
        arms = np.concatenate([np.concatenate([pos[None], h[None], nan]) for h in hubs])
        self._set_line(self._arms, arms)
        self._set_line(self._hub, pos[None])
        self._disks.set_verts(list(_ned_to_plot(disks)))
        for line, tmpl in zip(self._axes_lines, self._axis_templates):
            self._set_line(line, pos + tmpl @ R.T)

        self._set_line(self._trail, trl)
        self._set_line(self._reference, ref)
        self._set_line(self._target, None if tgt is None else tgt[None])
        self._text.set_text("" if text is None else str(text))

        # View box (plot coordinates) and camera.
        r = self.view_radius
        if self._camera == "chase":
            c = _ned_to_plot(pos)
            fwd_e, fwd_n = R[1, 0], R[0, 0]  # b1 in world, as (east, north)
            if math.hypot(fwd_e, fwd_n) > 1e-3:  # b1 near vertical: keep the last azimuth
                # matplotlib's azimuth is the direction *to* the camera in the
                # x-y plane, from +x (east) towards +y (north): put it behind b1.
                self._azimuth = math.degrees(math.atan2(-fwd_n, -fwd_e))
            elev, azim = _CHASE_ELEVATION, self._azimuth
        else:
            if self._center is not None:
                centre = self._center
            else:
                if self._frozen_center is None and tgt is not None:
                    self._frozen_center = tgt.copy()
                centre = self._frozen_center if self._frozen_center is not None else np.zeros(3)
            c = _ned_to_plot(centre)
            elev, azim = _FIXED_ELEVATION, _FIXED_AZIMUTH
        self.ax.set_xlim3d(c[0] - r, c[0] + r)
        self.ax.set_ylim3d(c[1] - r, c[1] + r)
        self.ax.set_zlim3d(c[2] - r, c[2] + r)
        self.ax.view_init(elev=elev, azim=azim)

        # Depth cues on the floor of the box (altitude c[2] - r), in NED.
        floor_down = -(c[2] - r)
        if -pos[2] >= c[2] - r:
            self._set_line(self._drop, np.array([pos, [pos[0], pos[1], floor_down]]))
            flat = arms.copy()
            flat[:, 2] = np.where(np.isnan(flat[:, 2]), np.nan, floor_down)
            self._set_line(self._shadow, flat)
        else:  # below the box floor: no shadow to cast
            self._set_line(self._drop, None)
            self._set_line(self._shadow, None)

        self.canvas.draw()
        return self._grab()

    # ---------------------------------------------------------------- helpers
    def _check_state(self, state: Any) -> np.ndarray:
        try:
            arr = np.asarray(state, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"state must be an array of real numbers, got {state!r}") from None
        want = N_BODY + self._n
        if arr.shape != (want,):
            raise ValueError(
                f"state must have shape ({want},) = 13 + {self._n} rotors for vehicle "
                f"{getattr(self.spec, 'name', '?')!r}, got {arr.shape}"
            )
        if not np.all(np.isfinite(arr[:N_BODY])):
            raise ValueError("state must be finite (position, velocity, quaternion, rates)")
        if np.linalg.norm(arr[QUATERNION]) == 0.0:
            raise ValueError("state quaternion (entries 6:10) must be non-zero")
        return arr

    @staticmethod
    def _set_line(line, points: np.ndarray | None) -> None:
        if points is None or len(points) == 0:
            line.set_visible(False)
            return
        line.set_visible(True)
        line.set_data_3d(*_polyline(points))

    def _grab(self) -> np.ndarray:
        buf = np.asarray(self.canvas.buffer_rgba())
        frame = buf[..., :3]
        if frame.shape[:2] != (self.height, self.width):
            # Float rounding of width/dpi can cost a pixel: pad or crop to the
            # declared size so callers (video writers, gym) get a stable shape.
            out = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
            hh, ww = min(self.height, frame.shape[0]), min(self.width, frame.shape[1])
            out[:hh, :ww] = frame[:hh, :ww]
            return out
        return np.ascontiguousarray(frame)  # copy: the Agg buffer is reused next frame

    def close(self) -> None:
        """Release the figure (it holds no pyplot reference; this just drops artists)."""
        self.fig.clear()


def _rgb(color: str) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    return to_rgb(color)


# ---------------------------------------------------------------------- human
def _non_interactive_backends() -> set[str]:
    try:  # matplotlib >= 3.9
        from matplotlib.backends import BackendFilter, backend_registry

        return {b.lower() for b in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)}
    except ImportError:  # pragma: no cover - matplotlib 3.7/3.8
        from matplotlib import rcsetup

        return {b.lower() for b in rcsetup.non_interactive_bk}


def _display_problem() -> str | None:
    """Why no window can be shown (None if one probably can)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no DISPLAY or WAYLAND_DISPLAY is set (headless)"
    return None


class HumanWindow:
    """Show rendered frames in an interactive matplotlib window ("human" mode).

    This is the only part of the package that uses pyplot (interactive mode).
    Without a display, or with a non-interactive backend (e.g. ``MPLBACKEND=Agg``),
    it emits one `UserWarning` and `show` does nothing; closing the window by
    hand also turns `show` into a no-op. ``available`` says whether frames are
    being shown.

    Typical use::

        window = HumanWindow("multirotor")
        window.show(renderer.render(state, text=f"t = {t:.2f} s"))
    """

    def __init__(self, title: str = "multirotor_gym") -> None:
        self.available = False
        self._plt = None
        self._fig = None
        self._image = None
        problem = _display_problem()
        if problem is None:
            try:
                import matplotlib.pyplot as plt

                backend = plt.get_backend()
                if backend.lower() in _non_interactive_backends():
                    problem = f"matplotlib backend {backend!r} is non-interactive"
                else:
                    plt.ion()
                    self._fig = plt.figure(title)
                    ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
                    ax.set_axis_off()
                    self._ax = ax
                    self._plt = plt
                    self.available = True
            except Exception as exc:  # any GUI toolkit failure: degrade, don't crash
                problem = f"could not open a window ({type(exc).__name__}: {exc})"
        if problem is not None:
            warnings.warn(f"HumanWindow: {problem}; frames will not be shown", UserWarning, stacklevel=2)

    def show(self, frame: np.ndarray) -> None:
        """Display one (H, W, 3) uint8 frame (no-op when no window is available)."""
        if not self.available:
            return
        plt = self._plt
        if not plt.fignum_exists(self._fig.number):  # closed by the user
            self.available = False
            return
        if self._image is None:
            self._image = self._ax.imshow(frame, interpolation="nearest")
        else:
            self._image.set_data(frame)
        self._fig.canvas.draw_idle()
        self._fig.canvas.flush_events()
        plt.pause(1e-3)  # let the GUI event loop paint the window

    def close(self) -> None:
        if self._plt is not None and self._fig is not None:
            self._plt.close(self._fig)
        self.available = False
        self._fig = None
        self._image = None
