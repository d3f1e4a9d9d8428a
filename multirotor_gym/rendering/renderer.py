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
obvious alternative, is left-handed and would mirror the airframe.) The chase
camera's axes are ENU turned about the vertical to the vehicle's heading and
moved to its CG: (right, ahead, up), right-handed as well.

Only `MultirotorRenderer.render` and `HumanWindow` touch matplotlib. The
renderer builds a `matplotlib.figure.Figure` on a `FigureCanvasAgg` directly,
never pyplot, so it leaves no global figure state behind and works without a
display. `HumanWindow` is the only place that imports pyplot.

Speed
-----
A frame is mostly text (tick labels, axis labels, legend), and FreeType
rasterises every string again on each draw. Two things avoid that:

* layers (blitting): the figure without what moves (box, panes, grid, tick
  labels, legend) is drawn once per view (box limits and camera angles) and
  kept as a pixel copy; a frame restores that copy and draws only the vehicle,
  paths, markers and the two texts on it. The fixed camera changes view only when it
  re-frames the vehicle; the chase camera's cube moves and turns with the
  vehicle, so its axes are vehicle-relative and its view never changes (the
  world moves instead: trail, target, shadow and a north arrow);
* a text-image cache (`_TextCacheRenderer`): each distinct string (font, size,
  angle, colour) is rasterised once and pasted at a whole-pixel position
  afterwards, as matplotlib's Agg backend placed text before 3.11 (up to half a
  pixel from 3.11's sub-pixel placement).

``scripts/bench_render.py`` measures frames/s (docs/benchmarks.md, "Rendering
speed").
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

# Registers the "3d" projection (import has the side effect we need).
from mpl_toolkits.mplot3d import Axes3D, proj3d  # noqa: F401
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
_CHASE_AZIMUTH = -90.0  # deg: the camera on the cube's -y ("behind") side, looking along +y ("ahead")
_FIXED_ELEVATION = 25.0
_FIXED_AZIMUTH = -60.0  # deg, matplotlib's default: camera to the south-east
_WORLD_LABELS = ("east [m]", "north [m]", "altitude [m]")
NORTH_COLOR = "#505050"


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


class _TextCacheRenderer(RendererAgg):
    """An Agg renderer that rasterises each repeated text once and pastes its image afterwards.

    Key: the string, font properties, angle (0.1 deg), colour and antialiasing. A
    string seen for the first time is drawn as matplotlib draws it; from its second
    time on, it is pasted from an image (one image paste instead of FreeType layout
    and glyph rendering), on whole pixels. Strings that change every frame (a
    clock) so cost no more than before. Math text (``$...$``) always takes
    matplotlib's own path.
    """

    _MAX_ENTRIES = 1024
    _PAD = 3  # px of margin around a text image (antialiasing, rounding)

    def __init__(self, width, height, dpi) -> None:
        super().__init__(width, height, dpi)
        self._text_images: dict = {}
        self._seen: set = set()

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if ismath or not s or not s.strip():
            return super().draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        angle = round(float(angle), 1)
        key = (s, hash(prop), angle, tuple(gc.get_rgb()), gc.get_alpha(), gc.get_forced_alpha(), gc.get_antialiased())
        entry = self._text_images.get(key)
        if entry is None:
            if key not in self._seen:
                if len(self._seen) >= self._MAX_ENTRIES:
                    self._seen.clear()
                self._seen.add(key)
                return super().draw_text(gc, round(x), round(y), s, prop, angle, mtext=mtext)
            if len(self._text_images) >= self._MAX_ENTRIES:
                self._text_images.clear()
            entry = self._text_images[key] = self._rasterise(gc, s, prop, angle, mtext)
        image, ox, oy = entry
        # Text.draw gives (x, y) with y down from the top; draw_image wants the
        # image's lower-left corner with y up from the bottom.
        left = round(x) - ox
        top = round(y) - oy
        self.draw_image(gc, left, self.height - top - image.shape[0], image)

    def _rasterise(self, gc, s, prop, angle, mtext):
        """The text drawn alone on a transparent canvas: (RGBA image, origin x, origin y)."""
        w, h, d = self.get_text_width_height_descent(s, prop, False)
        c, sn = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        # Corners of the text box around its baseline origin (y up), rotated.
        bx = np.array([0.0, w, w, 0.0])
        by = np.array([-d, -d, h - d, h - d])
        rx, ry = bx * c - by * sn, bx * sn + by * c
        pad = self._PAD
        width = int(math.ceil(rx.max() - rx.min())) + 2 * pad
        height = int(math.ceil(ry.max() - ry.min())) + 2 * pad
        ox, oy = round(pad - rx.min()), round(pad + ry.max())  # origin in the image, y down
        scratch = RendererAgg(width, height, self.dpi)
        scratch.clear()
        sgc = scratch.new_gc()
        sgc.copy_properties(gc)
        sgc.set_clip_rectangle(None)
        sgc.set_clip_path(None)
        RendererAgg.draw_text(scratch, sgc, ox, oy, s, prop, angle, mtext=mtext)
        sgc.restore()
        # The buffer's first row is the top; draw_image's first row is the bottom.
        return np.asarray(scratch.buffer_rgba())[::-1].copy(), ox, oy


class _Canvas(FigureCanvasAgg):
    """`FigureCanvasAgg` drawing with `_TextCacheRenderer` (kept while the size and dpi are)."""

    def get_renderer(self):
        w, h = self.get_width_height(physical=True)
        key = (w, h, self.figure.dpi)
        if getattr(self, "_lastKey", None) != key:
            self.renderer = _TextCacheRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer


class MultirotorRenderer:
    """Render a multirotor state as an RGB image with a 3-D matplotlib view.

    Each frame shows, in the plot's east / north / altitude axes (fixed camera)
    or right / ahead / up axes around the CG (chase camera; see the module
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

    * ``"fixed"``: a world-aligned cube of half-width ``view_radius`` (default
      3 m), seen from a fixed direction (the south-east, 25 deg above the
      horizon). With ``center`` (NED, constructor) the cube stays there.
      Otherwise it frames the vehicle: on the first frame (and the first after
      `reset`) it is centred on the target if the vehicle is in the cube's inner
      part around it, else on the midpoint of vehicle and target if both fit,
      else on the vehicle; whenever the vehicle's CG leaves the inner part
      (``view_radius`` less a quarter of it and the vehicle's radius, at least
      half of it, per axis), the cube jumps along the axes it left by, so that
      the vehicle sits half the inner part behind the centre on them (ahead of
      it: room to fly on). Between jumps the view is still, and frames are
      drawn on a stored background.
    * ``"chase"``: a cube of half-width ``view_radius`` (default twice
      the vehicle's radius) centred on the vehicle every frame and turned with
      its heading (the horizontal projection of b1; the last one is kept while
      b1 is near vertical), seen from behind and 20 deg above. Its axes are
      right / ahead / up of the CG [m], so the cube, grid and ticks stay put
      and the world moves through them; an arrow marked N on the floor points
      to world north.

    The figure, axes and all artists are built once; `render` only updates
    their data and draws the layers the frame needs (module docstring, "Speed"),
    then copies the Agg buffer.

    Args:
        spec: the `VehicleSpec` (rotor layout, spins, rotor radius).
        width, height: output image size [px].
        camera: ``"chase"`` or ``"fixed"``.
        view_radius: half-width of the view cube [m]; None picks a default.
        center: fixed camera only: centre of the view cube, NED [m] (kept: no re-framing).
        legend: draw the colour legend.
        blit: draw on stored layers (default); False redraws the whole figure
            every frame (same picture, slower; for comparison).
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
        blit: bool = True,
    ) -> None:
        for attr in ("rotor_positions", "spin_directions", "rotor_radius", "num_rotors"):
            if not hasattr(spec, attr):
                raise ValueError(f"spec must be a VehicleSpec (missing {attr!r}), got {type(spec).__name__}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 16:
                raise ValueError(f"{name} must be an integer >= 16 [px], got {value!r}")
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
        if not isinstance(blit, (bool, np.bool_)):
            raise ValueError(f"blit must be True or False, got {blit!r}")
        self.blit = bool(blit)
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
        self._frozen_center: np.ndarray | None = None  # fixed camera: the cube's current centre, NED
        self._heading = (0.0, 1.0)  # chase: last valid heading, (east, north) unit vector
        self._view_key: tuple | None = None  # limits and angles the axes are set to
        self._to_plot = None  # world NED -> plot coordinates of the last frame
        self._view_layer = None  # blit: the figure without the moving artists and the two texts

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
        self.canvas = _Canvas(self.fig)
        # The bottom strip is left to the legend so it never covers tick labels.
        bottom = min(max(0.07, 24.0 / h), 0.3) if legend else 0.0
        ax = self.fig.add_axes((0.0, bottom, 1.0, 1.0 - bottom), projection="3d")
        self.ax = ax
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=0.95)
        # Fixed draw order instead of mplot3d's per-artist depth sort, which
        # flickers between whole artists (a disk collection vs an arm line) as
        # the view turns: floor cues < paths < disks < arms < axes < markers.
        ax.computed_zorder = False
        labels = ("right [m]", "ahead [m]", "up [m]") if self._camera == "chase" else _WORLD_LABELS
        ax.set_xlabel(labels[0], fontsize=8 * s, labelpad=-2 * s)
        ax.set_ylabel(labels[1], fontsize=8 * s, labelpad=-2 * s)
        ax.set_zlabel(labels[2], fontsize=8 * s, labelpad=-2 * s)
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
        # Chase camera only: world north on the cube's floor.
        (self._north,) = ax.plot(*empty, zorder=0.7, color=NORTH_COLOR, lw=1.2 * s, visible=False)
        self._north_label = ax.text(
            0.0, 0.0, 0.0, "N", zorder=0.8, color=NORTH_COLOR, fontsize=8 * s, ha="center", va="center", visible=False
        )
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
        self._title = self.fig.text(
            0.98,
            0.98,
            f"{getattr(self.spec, 'name', '')} | {self._camera}",
            ha="right",
            va="top",
            fontsize=7 * s,
            color="0.35",
        )
        # What a frame draws over the stored view layer, in the axes' draw order
        # (zorder, then insertion, as matplotlib sorts them); then the two texts.
        moving = [self._trail, self._reference, self._target, self._drop, self._shadow, self._arms, self._hub]
        moving += [self._north, self._north_label, self._disks, *self._axes_lines]
        self._moving = sorted(moving, key=lambda a: a.get_zorder())

    def reset(self) -> None:
        """Forget the fixed camera's framing and the chase camera's last heading (a new episode)."""
        self._frozen_center = None
        self._heading = (0.0, 1.0)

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

        # Camera: the cube's centre in plot coordinates and the world -> plot map.
        r = self.view_radius
        if self._camera == "chase":
            fwd_e, fwd_n = R[1, 0], R[0, 0]  # b1 in world, as (east, north)
            norm = math.hypot(fwd_e, fwd_n)
            if norm > 1e-3:  # b1 near vertical: keep the last heading
                self._heading = (fwd_e / norm, fwd_n / norm)
            to_plot = self._chase_map(pos)
            c = np.zeros(3)
            elev, azim = _CHASE_ELEVATION, _CHASE_AZIMUTH
        else:
            to_plot = _ned_to_plot
            c = _ned_to_plot(self._fixed_center(pos, tgt))
            elev, azim = _FIXED_ELEVATION, _FIXED_AZIMUTH
        self._to_plot = to_plot
        key = (float(c[0]), float(c[1]), float(c[2]), r, elev, azim)
        if key != self._view_key:
            self.ax.set_xlim3d(c[0] - r, c[0] + r)
            self.ax.set_ylim3d(c[1] - r, c[1] + r)
            self.ax.set_zlim3d(c[2] - r, c[2] + r)
            self.ax.view_init(elev=elev, azim=azim)
            self._view_key = key
            self._view_layer = None

        # Vehicle geometry in world NED, then in plot coordinates.
        hubs = pos + self._positions @ R.T
        disks = hubs[:, None, :] + (self._circle @ R.T)[None, :, :]
        nan = np.full((1, 3), np.nan)
        arms = to_plot(np.concatenate([np.concatenate([pos[None], h[None], nan]) for h in hubs]))
        cg = to_plot(pos[None])
        self._set_line(self._arms, arms)
        self._set_line(self._hub, cg)
        self._disks.set_verts(list(to_plot(disks)))
        for line, tmpl in zip(self._axes_lines, self._axis_templates):
            self._set_line(line, to_plot(pos + tmpl @ R.T))

        self._set_line(self._trail, None if trl is None else to_plot(trl))
        self._set_line(self._reference, None if ref is None else to_plot(ref))
        self._set_line(self._target, None if tgt is None else to_plot(tgt[None]))
        self._text.set_text("" if text is None else str(text))

        # Depth cues on the floor of the box (plot altitude c[2] - r).
        floor = c[2] - r
        if cg[0, 2] >= floor:
            self._set_line(self._drop, np.array([cg[0], [cg[0, 0], cg[0, 1], floor]]))
            flat = arms.copy()
            flat[:, 2] = np.where(np.isnan(flat[:, 2]), np.nan, floor)
            self._set_line(self._shadow, flat)
        else:  # below the box floor: no shadow to cast
            self._set_line(self._drop, None)
            self._set_line(self._shadow, None)
        if self._camera == "chase":  # north on the floor: the chase cube turns with the heading
            fe, fn = self._heading
            north = np.array([-fe, fn, 0.0])  # world north in (right, ahead, up)
            side = np.array([fn, fe, 0.0])
            length = 0.55 * r
            tip = north * length
            back = 0.78 * tip
            centre = np.array([0.0, 0.0, floor])
            arrow = [-0.4 * tip, tip, [np.nan] * 3, back + 0.1 * length * side, tip, back - 0.1 * length * side]
            self._set_line(self._north, centre + np.array(arrow))
            label = centre + 1.2 * tip
            self._north_label.set_position_3d(tuple(label))
            self._north_label.set_visible(True)

        if self.blit:
            self._draw_layers()
        else:
            self.canvas.draw()
        return self._grab()

    def project(self, points: Any) -> np.ndarray:
        """Where world points land in the last frame drawn: pixel (column, row) from the top-left.

        Args:
            points: a (3,) point or (K, 3) points, NED [m].

        Returns:
            (2,) or (K, 2) float pixel coordinates; inside the image when both lie in
            [0, width] x [0, height]. Points outside the view cube project too.
        """
        if self._to_plot is None:
            raise RuntimeError("project() needs a frame: call render() first")
        single = np.ndim(points) != 2
        arr = _as_points("points", points, single=True)[None] if single else _as_points("points", points)
        p = self._to_plot(arr)
        xs, ys, _ = proj3d.proj_transform(p[:, 0], p[:, 1], p[:, 2], self.ax.M)
        disp = self.ax.transData.transform(np.column_stack([xs, ys]))
        out = np.column_stack([disp[:, 0], self.fig.bbox.height - disp[:, 1]])
        return out[0] if single else out

    def _chase_map(self, pos: np.ndarray):
        """World NED -> the chase cube's (right, ahead, up) coordinates around the CG [m]."""
        fe, fn = self._heading
        origin = _ned_to_plot(pos)

        def to_plot(points: np.ndarray) -> np.ndarray:
            d = _ned_to_plot(points) - origin
            e, n = d[..., 0], d[..., 1]
            return np.stack([e * fn - n * fe, e * fe + n * fn, d[..., 2]], axis=-1)

        return to_plot

    def _fixed_center(self, pos: np.ndarray, tgt: np.ndarray | None) -> np.ndarray:
        """The fixed camera's cube centre (NED) for a vehicle at ``pos`` (class docstring)."""
        if self._center is not None:
            return self._center
        inner = self._inner_half_width()
        c = self._frozen_center
        if c is None:
            candidates = [] if tgt is None else [tgt, 0.5 * (pos + tgt)]
            c = next(
                (k for k in candidates if max(np.max(np.abs(pos - k)), np.max(np.abs(tgt - k))) <= inner),
                pos,
            ).copy()
        else:
            offset = pos - c
            out = np.abs(offset) > inner
            if np.any(out):
                c = c.copy()
                c[out] = pos[out] + 0.5 * inner * np.sign(offset[out])
        self._frozen_center = c
        return c

    def _inner_half_width(self) -> float:
        """Fixed camera: how far [m] (per axis) the CG may stray from the centre before the cube moves."""
        r = self.view_radius
        return max(0.75 * r - self._span, 0.5 * r)

    def _draw_layers(self) -> None:
        """Blit: restore the stored view layer (drawn when missing) and draw the moving artists on it."""
        canvas = self.canvas
        if self._view_layer is None:
            with _hidden([*self._moving, self._title, self._text]):
                canvas.draw()  # also sets the projection (ax.M) the moving artists use
            self._view_layer = canvas.copy_from_bbox(self.fig.bbox)
        else:
            canvas.restore_region(self._view_layer)
        renderer = canvas.get_renderer()
        for artist in self._moving:
            if artist.get_visible():
                if artist is self._disks:
                    artist.do_3d_projection()
                artist.draw(renderer)
        # The figure texts last, as the full draw has them (above the axes). The legend
        # is in the layer: the moving artists are clipped to the axes, and it is outside.
        self._title.draw(renderer)
        self._text.draw(renderer)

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
        """Set a Line3D to (K, 3) plot-coordinate points (None or empty: hide it)."""
        if points is None or len(points) == 0:
            line.set_visible(False)
            return
        line.set_visible(True)
        line.set_data_3d(points[:, 0], points[:, 1], points[:, 2])

    def _grab(self) -> np.ndarray:
        buf = np.asarray(self.canvas.buffer_rgba())
        h, w = min(self.height, buf.shape[0]), min(self.width, buf.shape[1])
        if (h, w) == (self.height, self.width):
            out = np.empty((h, w, 3), dtype=np.uint8)
        else:
            # Float rounding of width/dpi can cost a pixel: pad or crop to the
            # declared size so callers (video writers, gym) get a stable shape.
            out = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
        # A copy (the Agg buffer is reused next frame), channel by channel: one
        # strided 3-of-4-bytes copy is several times slower.
        for k in range(3):
            out[:h, :w, k] = buf[:h, :w, k]
        return out

    def close(self) -> None:
        """Release the figure (it holds no pyplot reference; this just drops artists and layers)."""
        self._view_layer = None
        self._view_key = None
        self.fig.clear()


class _hidden:
    """Context manager: the given artists invisible inside, their own visibility restored after."""

    def __init__(self, artists) -> None:
        self._artists = list(artists)
        self._visible: list[bool] = []

    def __enter__(self) -> None:
        self._visible = [a.get_visible() for a in self._artists]
        for a in self._artists:
            a.set_visible(False)

    def __exit__(self, *exc) -> None:
        for a, v in zip(self._artists, self._visible):
            a.set_visible(v)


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
