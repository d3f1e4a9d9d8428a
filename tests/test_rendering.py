"""Tests of multirotor_gym.rendering (headless: Agg canvases, no pyplot)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure

from multirotor_gym import get_vehicle
from multirotor_gym.physics.state import euler_to_quat, make_state
from multirotor_gym.rendering import CCW_COLOR, CW_COLOR, HumanWindow, MultirotorRenderer, plot_episode
from multirotor_gym.vehicles import RotorRig

PRESETS = ("quad_x", "quad_plus", "hex")
CAMERAS = ("chase", "fixed")


@pytest.fixture(autouse=True)
def _headless(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


def _rgb255(color: str) -> np.ndarray:
    return np.round(np.array(to_rgb(color)) * 255).astype(int)


def _count_color(frame: np.ndarray, color: str, tol: int = 30) -> int:
    """Pixels within `tol` (per channel) of `color`."""
    diff = np.abs(frame.astype(int) - _rgb255(color)[None, None, :])
    return int(np.count_nonzero(np.all(diff <= tol, axis=-1)))


def _hover_state(spec, *, roll=0.0, pitch=0.0, yaw=0.0, position=(0.0, 0.0, -1.5)):
    return make_state(spec.num_rotors, position=position, quaternion=euler_to_quat(roll, pitch, yaw), rotor_speed=380.0)


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("camera", CAMERAS)
@pytest.mark.parametrize("size", [(480, 480), (320, 240)])
def test_render_shape_content_and_spin_colours(name, camera, size):
    spec = get_vehicle(name)
    width, height = size
    # Legend off: the spin colours must come from the rotor disks, not the legend.
    renderer = MultirotorRenderer(spec, width=width, height=height, camera=camera, legend=False)
    state = _hover_state(spec, roll=0.15, pitch=-0.1, yaw=0.4)
    trail = np.stack([np.linspace(-1, 0, 20), np.zeros(20), np.full(20, -1.5)], axis=1)
    frame = renderer.render(state, target=np.array([1.0, 0.5, -2.0]), trail=trail, text="t = 0.00 s")

    assert frame.shape == (height, width, 3)
    assert frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20, "frame looks blank"
    assert _count_color(frame, CW_COLOR) >= 3, "clockwise rotor colour missing"
    assert _count_color(frame, CCW_COLOR) >= 3, "counter-clockwise rotor colour missing"


def test_spin_colour_follows_spin_direction():
    spec = get_vehicle("quad_x")
    all_cw = RotorRig.from_spec(spec, spin_directions=np.ones(spec.num_rotors))
    frame = MultirotorRenderer(all_cw, legend=False).render(_hover_state(all_cw))
    assert _count_color(frame, CW_COLOR) >= 3
    assert _count_color(frame, CCW_COLOR) == 0


def test_legend_on_by_default_and_renders():
    spec = get_vehicle("quad_x")
    frame = MultirotorRenderer(spec).render(_hover_state(spec))
    assert frame.shape == (480, 480, 3)
    assert _count_color(frame, CW_COLOR) > 0 and _count_color(frame, CCW_COLOR) > 0


@pytest.mark.parametrize("size", [(333, 217), (641, 479), (17, 16)])
def test_exact_shape_for_odd_sizes(size):
    spec = get_vehicle("quad_x")
    width, height = size
    frame = MultirotorRenderer(spec, width=width, height=height).render(_hover_state(spec))
    assert frame.shape == (height, width, 3)
    assert frame.dtype == np.uint8


@pytest.mark.parametrize("camera", CAMERAS)
def test_tilted_attitude_differs_from_level(camera):
    spec = get_vehicle("quad_x")
    renderer = MultirotorRenderer(spec, camera=camera, legend=False)
    level = renderer.render(_hover_state(spec))
    tilted = renderer.render(_hover_state(spec, roll=0.5, pitch=0.3))
    again = renderer.render(_hover_state(spec))
    changed = np.any(level != tilted, axis=-1)
    assert np.count_nonzero(changed) > 100
    # Artists are reused between frames: re-rendering the level state reproduces it.
    np.testing.assert_array_equal(level, again)


def test_returned_frame_is_a_copy():
    spec = get_vehicle("quad_x")
    renderer = MultirotorRenderer(spec)
    first = renderer.render(_hover_state(spec))
    keep = first.copy()
    renderer.render(_hover_state(spec, roll=0.6))
    np.testing.assert_array_equal(first, keep)


def test_chase_camera_follows_heading_and_fixed_does_not():
    spec = get_vehicle("quad_x")
    chase = MultirotorRenderer(spec, camera="chase", legend=False)
    a = chase.render(_hover_state(spec, yaw=0.0))
    b = chase.render(_hover_state(spec, yaw=np.pi / 2))
    # Seen from behind, a pure yaw changes only the box and ticks around it,
    # so the frames differ (the camera turned).
    assert np.count_nonzero(np.any(a != b, axis=-1)) > 100

    fixed = MultirotorRenderer(spec, camera="fixed", view_radius=4.0, legend=False)
    target = np.array([2.0, 1.0, -3.0])
    fixed.render(_hover_state(spec), target=target)
    assert fixed.ax.get_xlim3d() == pytest.approx((1.0 - 4.0, 1.0 + 4.0))  # east = target y
    assert fixed.ax.get_zlim3d() == pytest.approx((3.0 - 4.0, 3.0 + 4.0))  # altitude = -z
    # The box stays where the first target put it, wherever the vehicle goes.
    fixed.render(_hover_state(spec, position=(10.0, -5.0, -8.0)), target=target + 3.0)
    assert fixed.ax.get_xlim3d() == pytest.approx((-3.0, 5.0))
    assert fixed.ax.get_ylim3d() == pytest.approx((-2.0, 6.0))  # north = target x


def test_optional_overlays_change_frame():
    spec = get_vehicle("hex")
    renderer = MultirotorRenderer(spec, camera="fixed", legend=False)
    state = _hover_state(spec)
    bare = renderer.render(state)
    ref = np.stack([np.linspace(0, 2, 10), np.linspace(0, 1, 10), np.full(10, -2.0)], axis=1)
    decorated = renderer.render(
        state, target=np.array([1.0, 1.0, -1.0]), trail=ref[::-1] * 0.5, reference=ref, text="t = 3.14 s"
    )
    assert np.count_nonzero(np.any(bare != decorated, axis=-1)) > 200
    # Empty trails are fine (first step of an episode).
    assert renderer.render(state, trail=np.zeros((0, 3))).shape == bare.shape


def test_render_reuses_its_figure():
    """Frames update one figure in place (what makes rendering fast; its speed is
    measured by the benchmark script, not here): the figure and its artists are the
    same objects after ten frames, and the frames differ where the state does."""
    spec = get_vehicle("quad_x")
    renderer = MultirotorRenderer(spec)
    trail = np.zeros((100, 3))
    first = renderer.render(_hover_state(spec, roll=0.2), trail=trail)
    fig, artists = renderer.fig, [id(a) for a in renderer.fig.get_children()]
    for k in range(10):
        frame = renderer.render(_hover_state(spec, roll=0.2 + 0.05 * k), trail=trail, text=f"t = {k}")
    assert renderer.fig is fig
    assert [id(a) for a in renderer.fig.get_children()] == artists
    assert frame.shape == first.shape and np.any(frame != first)


def test_bad_inputs_raise_clear_errors():
    spec = get_vehicle("quad_x")
    renderer = MultirotorRenderer(spec)
    with pytest.raises(ValueError, match="state"):
        renderer.render(np.zeros(13 + 6))
    with pytest.raises(ValueError, match=r"state.*\(17,\)"):
        renderer.render(np.zeros((2, 17)))
    with pytest.raises(ValueError, match="quaternion"):
        renderer.render(np.zeros(17))
    good = _hover_state(spec)
    with pytest.raises(ValueError, match="target"):
        renderer.render(good, target=np.zeros(2))
    with pytest.raises(ValueError, match="trail"):
        renderer.render(good, trail=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="reference"):
        renderer.render(good, reference=np.zeros(3))
    with pytest.raises(ValueError, match="camera"):
        MultirotorRenderer(spec, camera="orbit")
    with pytest.raises(ValueError, match="width"):
        MultirotorRenderer(spec, width=0)
    with pytest.raises(ValueError, match="height"):
        MultirotorRenderer(spec, height=12.5)
    with pytest.raises(ValueError, match="view_radius"):
        MultirotorRenderer(spec, view_radius=-1.0)


@pytest.mark.slow
def test_renderer_does_not_import_pyplot():
    code = (
        "import sys, numpy as np\n"
        "from multirotor_gym import get_vehicle\n"
        "from multirotor_gym.physics.state import make_state\n"
        "from multirotor_gym.rendering import MultirotorRenderer, plot_episode\n"
        "spec = get_vehicle('quad_x')\n"
        "s = make_state(4, position=(0, 0, -1))\n"
        "MultirotorRenderer(spec).render(s)\n"
        "plot_episode(np.arange(3.0), np.stack([s] * 3), spec=spec)\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr


def test_human_window_degrades_without_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.warns(UserWarning, match="HumanWindow"):
        window = HumanWindow("test")
    assert not window.available
    window.show(np.zeros((8, 8, 3), dtype=np.uint8))  # no-op, no crash
    window.close()


# ---------------------------------------------------------------- plotting
def _episode(spec, T=60):
    times = np.linspace(0.0, 3.0, T)
    yaw = np.linspace(0.0, 4.0, T)  # crosses +-180 deg: exercised by the unwrap
    q = euler_to_quat(0.1 * np.sin(times), 0.05 * np.cos(times), yaw)
    position = np.stack([np.sin(times), np.cos(times), -1.0 - 0.2 * times], axis=1)
    states = make_state(spec.num_rotors, position=position, quaternion=q, rotor_speed=380.0)
    states[:, 13:] += np.sin(times)[:, None] * np.arange(spec.num_rotors)
    actions = np.tile(np.linspace(-1, 1, spec.num_rotors), (T, 1)) * np.cos(times)[:, None]
    rewards = -np.linalg.norm(position, axis=1)
    targets = np.tile([0.0, 0.0, -1.5], (T, 1))
    return times, states, actions, rewards, targets


def test_plot_episode_writes_png(tmp_path):
    spec = get_vehicle("hex")
    times, states, actions, rewards, targets = _episode(spec)
    path = tmp_path / "sub" / "episode.png"
    fig = plot_episode(times, states, actions, rewards, spec=spec, targets=targets, path=path)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 7
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000


def test_plot_episode_optional_panels_and_per_step_series(tmp_path):
    spec = get_vehicle("quad_x")
    times, states, actions, rewards, _ = _episode(spec, T=20)
    assert len(plot_episode(times, states).axes) == 5
    # Per-step actions / rewards (T-1 rows) are accepted too.
    fig = plot_episode(times, states, actions=actions[:-1], rewards=rewards[:-1], path=str(tmp_path / "e.png"))
    assert len(fig.axes) == 7
    assert (tmp_path / "e.png").stat().st_size > 0


def test_plot_episode_bad_inputs():
    spec = get_vehicle("quad_x")
    times, states, actions, rewards, targets = _episode(spec, T=10)
    with pytest.raises(ValueError, match="states"):
        plot_episode(times, states[:, :-1], spec=spec)
    with pytest.raises(ValueError, match="states"):
        plot_episode(times[:-2], states)
    with pytest.raises(ValueError, match="targets"):
        plot_episode(times, states, targets=targets[:, :2])
    with pytest.raises(ValueError, match="rewards"):
        plot_episode(times, states, rewards=rewards[:5])
    with pytest.raises(ValueError, match="actions"):
        plot_episode(times, states, actions=actions[:3])


def test_no_warnings_when_rendering():
    spec = get_vehicle("quad_plus")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        MultirotorRenderer(spec, camera="fixed").render(_hover_state(spec), target=np.zeros(3))
