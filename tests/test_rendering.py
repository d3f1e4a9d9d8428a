"""Tests of multirotor_gym.rendering (headless: Agg canvases, no pyplot)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure

from multirotor_gym import get_vehicle
from multirotor_gym.physics.state import euler_to_quat, make_state
from multirotor_gym.rendering import (
    CCW_COLOR,
    CW_COLOR,
    FrameSkipRecordVideo,
    HumanWindow,
    MultirotorRenderer,
    frame_skip,
    plot_episode,
)
from multirotor_gym.rendering.renderer import TARGET_COLOR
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


@pytest.mark.parametrize("yaw", [0.0, 0.9, 2.6, -2.0])
def test_chase_camera_sits_behind_the_heading(yaw):
    """Seen from behind: a point ahead of the vehicle (along its heading) lands above the CG
    in the image, a point to its right lands right of it, and the CG sits at the same pixel
    wherever the vehicle is."""
    spec = get_vehicle("quad_x")
    chase = MultirotorRenderer(spec, camera="chase", legend=False)
    position = np.array([3.0, -2.0, -4.0])
    chase.render(_hover_state(spec, yaw=yaw, position=position))
    ahead = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * 0.3  # NED: north, east
    right = np.array([-np.sin(yaw), np.cos(yaw), 0.0]) * 0.3
    cg, front, side = chase.project(np.stack([position, position + ahead, position + right]))
    assert front[1] < cg[1] - 5 and abs(front[0] - cg[0]) < 1.0  # up the image, not sideways
    assert side[0] > cg[0] + 20 and abs(side[1] - cg[1]) < 5.0  # to the right
    elsewhere = MultirotorRenderer(spec, camera="chase", legend=False)
    elsewhere.render(_hover_state(spec, yaw=yaw + 1.0, position=(-7.0, 5.0, -1.0)))
    np.testing.assert_allclose(elsewhere.project(np.array([-7.0, 5.0, -1.0])), cg, atol=1e-6)


def test_chase_camera_shows_yaw_against_the_world():
    """The chase cube turns with the heading, so a pure yaw must still show: the north arrow
    on the floor (and any world-fixed target) turns with it."""
    spec = get_vehicle("quad_x")
    chase = MultirotorRenderer(spec, camera="chase", legend=False)
    a = chase.render(_hover_state(spec, yaw=0.0))
    b = chase.render(_hover_state(spec, yaw=np.pi / 2))
    assert np.count_nonzero(np.any(a != b, axis=-1)) > 100
    target = np.array([0.3, 0.0, -1.5])  # 0.3 m north of the CG
    chase.render(_hover_state(spec, yaw=0.0), target=target)
    straight = chase.project(target)
    chase.render(_hover_state(spec, yaw=np.pi / 2), target=target)  # facing east: north is on the left
    left = chase.project(target)
    cg = chase.project(np.array([0.0, 0.0, -1.5]))
    assert straight[1] < cg[1] - 5 and left[0] < cg[0] - 20


def test_projection_matches_the_drawn_target():
    """`project` is where things are drawn: the target marker's pixels centre on it."""
    spec = get_vehicle("quad_x")
    for camera, target in (("fixed", np.array([1.0, -0.4, -1.8])), ("chase", np.array([0.8, 0.5, -1.7]))):
        renderer = MultirotorRenderer(spec, camera=camera, legend=False)
        frame = renderer.render(_hover_state(spec, yaw=0.7, position=(0.5, 0.3, -1.5)), target=target)
        diff = np.abs(frame.astype(int) - _rgb255(TARGET_COLOR)[None, None, :])
        rows, cols = np.nonzero(np.all(diff <= 30, axis=-1))
        assert len(rows) > 10
        np.testing.assert_allclose([cols.mean(), rows.mean()], renderer.project(target), atol=2.0)
    with pytest.raises(RuntimeError, match="render"):
        MultirotorRenderer(spec).project(np.zeros(3))
    with pytest.raises(ValueError, match="points"):
        renderer.project(np.zeros((4, 2)))


def test_fixed_camera_starts_on_the_target_and_keeps_an_explicit_center():
    spec = get_vehicle("quad_x")
    fixed = MultirotorRenderer(spec, camera="fixed", view_radius=4.0, legend=False)
    target = np.array([2.0, 1.0, -3.0])
    fixed.render(_hover_state(spec, position=(1.0, 0.0, -2.0)), target=target)  # near the target
    assert fixed.ax.get_xlim3d() == pytest.approx((1.0 - 4.0, 1.0 + 4.0))  # east = target y
    assert fixed.ax.get_ylim3d() == pytest.approx((2.0 - 4.0, 2.0 + 4.0))  # north = target x
    assert fixed.ax.get_zlim3d() == pytest.approx((3.0 - 4.0, 3.0 + 4.0))  # altitude = -z
    # Vehicle too far from the target for both to fit: the cube goes to the vehicle.
    far = MultirotorRenderer(spec, camera="fixed", view_radius=2.0, legend=False)
    far.render(_hover_state(spec, position=(-6.0, 4.0, -1.0)), target=target)
    assert far.ax.get_xlim3d() == pytest.approx((4.0 - 2.0, 4.0 + 2.0))
    # An explicit centre never moves, wherever the vehicle goes.
    pinned = MultirotorRenderer(spec, camera="fixed", view_radius=4.0, center=(0.0, 0.0, -1.0), legend=False)
    pinned.render(_hover_state(spec, position=(10.0, -5.0, -8.0)), target=target)
    assert pinned.ax.get_xlim3d() == pytest.approx((-4.0, 4.0))
    assert pinned.ax.get_zlim3d() == pytest.approx((-3.0, 5.0))


@pytest.mark.parametrize(("view_radius", "frames"), [(None, 40), pytest.param(1.5, 160, marks=pytest.mark.slow)])
def test_fixed_camera_keeps_the_vehicle_in_frame(view_radius, frames):
    """Over a flight that goes 14 m north, 9 m east and back, and 5 m up, the CG and every
    rotor hub project inside the image on every frame, and the cube moves on at most a
    third of them (the others are drawn on the stored background), at 0.1-0.5 m a frame."""
    spec = get_vehicle("quad_x")
    width, height = 200, 160
    fixed = MultirotorRenderer(spec, width=width, height=height, camera="fixed", view_radius=view_radius)
    t = np.linspace(0.0, 1.0, frames)
    path = np.stack([14.0 * t + 2.0 * np.sin(6 * t), 9.0 * np.sin(np.pi * t), -1.0 - 5.0 * t**2], axis=1)
    limits = set()
    for k, p in enumerate(path):
        yaw = 3.0 * t[k]
        fixed.render(_hover_state(spec, yaw=yaw, position=p), target=np.array([0.0, 0.0, -1.5]))
        hubs = (
            p
            + spec.rotor_positions
            @ np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]]).T
        )
        pixels = fixed.project(np.vstack([p, hubs]))
        assert np.all((pixels >= 0) & (pixels <= [width, height])), f"out of frame at step {k}: {pixels[0]}"
        limits.add((fixed.ax.get_xlim3d(), fixed.ax.get_ylim3d(), fixed.ax.get_zlim3d()))
    assert 2 <= len(limits) <= frames // 3


@pytest.mark.parametrize("camera", CAMERAS)
def test_layers_draw_the_picture_a_full_redraw_draws(camera):
    """blit=True (stored background, moving artists drawn on it) against blit=False (the whole
    figure every frame), over frames that move, turn, re-frame the fixed cube and change
    the overlays: the same pixels, up to compositing rounding."""
    spec = get_vehicle("hex")
    fast = MultirotorRenderer(spec, width=240, height=200, camera=camera)
    full = MultirotorRenderer(spec, width=240, height=200, camera=camera, blit=False)
    ref = np.stack([np.linspace(0, 2, 10), np.linspace(0, 1, 10), np.full(10, -2.0)], axis=1)
    frames = [
        (dict(roll=0.1), (0.0, 0.0, -1.5), None),
        (dict(pitch=-0.3, yaw=0.5), (0.2, 0.1, -1.6), ref),
        (dict(yaw=2.0), (6.0, -1.0, -2.0), ref),  # far: the fixed cube jumps
        (dict(roll=-0.2, yaw=2.1), (6.1, -1.0, -2.1), None),
    ]
    for k, (angles, position, reference) in enumerate(frames):
        kwargs = dict(target=np.array([1.0, 0.5, -2.0]), trail=ref[: k + 2], reference=reference, text=f"k = {k}")
        a = fast.render(_hover_state(spec, position=position, **angles), **kwargs)
        b = full.render(_hover_state(spec, position=position, **angles), **kwargs)
        diff = np.abs(a.astype(int) - b)
        assert diff.max() <= 2 and np.count_nonzero(diff.max(axis=-1)) <= 20, f"frame {k}"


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
    with pytest.raises(ValueError, match="blit"):
        MultirotorRenderer(spec, blit="yes")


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


# ---------------------------------------------------------------- video
def test_frame_skip_rate_and_errors():
    assert frame_skip(100.0, 25.0) == (4, 25.0)
    assert frame_skip(50.0, 25.0) == (2, 25.0)
    every, fps = frame_skip(100.0, 30.0)  # 30 does not divide 100: the nearest whole skip
    assert every == 3 and fps == pytest.approx(100.0 / 3.0)
    assert frame_skip(100.0, 100.0) == (1, 100.0)
    assert frame_skip(30.0, 25.0) == (1, 30.0)
    for bad in (0.0, -5.0, float("nan"), float("inf"), True, "25"):
        with pytest.raises(ValueError, match="fps"):
            frame_skip(100.0, bad)
    with pytest.raises(ValueError, match=r"fps must be in \(0, control_hz = 100\]"):
        frame_skip(100.0, 120.0)
    with pytest.raises(ValueError, match="control_hz"):
        frame_skip(0.0, 25.0)


class _CountRenders(gym.Wrapper):
    """Counts render() calls and the control step each one came after."""

    def __init__(self, env):
        super().__init__(env)
        self.steps, self.rendered_at = 0, []

    def reset(self, **kwargs):
        self.steps = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        self.steps += 1
        return self.env.step(action)

    def render(self):
        self.rendered_at.append(self.steps)
        return self.env.render()


def _hover_env(control_hz=100.0, seconds=0.4):
    env = gym.make(
        "multirotor_gym/Hover-v0",
        render_mode="rgb_array",
        render_size=32,
        control_hz=control_hz,
        episode_seconds=seconds,
        max_episode_steps=round(seconds * control_hz),
    )
    return _CountRenders(env)


def _fly(env, seed=0):
    from multirotor_gym.agents.controllers import ControllerPolicy

    policy = ControllerPolicy(env.unwrapped.spec_vehicle, control_hz=1.0 / env.unwrapped.batch.sim.control_dt)
    obs, _ = env.reset(seed=seed)
    done, steps = False, 0
    while not done:
        obs, _, term, trunc, _ = env.step(policy(obs, env))
        steps += 1
        done = term or trunc
    return steps


@pytest.mark.parametrize(("control_hz", "fps", "every"), [(100.0, 25.0, 4), (50.0, 20.0, 2)])
def test_frame_skip_video_renders_every_kth_step(tmp_path, control_hz, fps, every):
    counter = _hover_env(control_hz)
    env = FrameSkipRecordVideo(counter, str(tmp_path / "videos"), fps=fps, episode_trigger=lambda i: True)
    assert env.every == every and env.frames_per_sec == pytest.approx(control_hz / every)
    assert env.metadata["render_fps"] == pytest.approx(control_hz / every)
    assert env.unwrapped.metadata["render_fps"] == round(control_hz)  # the env's own is untouched
    steps = _fly(env)
    assert steps == round(0.4 * control_hz)  # flew the whole episode
    # Only the reset frame and every k-th step were drawn, none in between.
    assert counter.rendered_at == list(range(0, steps + 1, every))
    assert len(env.recorded_frames) == steps // every + 1
    counter.rendered_at.clear()
    _fly(env, seed=1)  # the count restarts at the reset
    assert counter.rendered_at == list(range(0, steps + 1, every))
    env.close()


def test_frame_skip_video_every_and_bad_arguments(tmp_path):
    env = FrameSkipRecordVideo(_hover_env(), str(tmp_path / "videos"), every=5)
    assert env.every == 5 and env.frames_per_sec == pytest.approx(20.0)
    for kwargs, field in (
        (dict(every=0), "every"),
        (dict(every=2.5), "every"),
        (dict(fps=0.0), "fps"),
        (dict(fps=400.0), "fps"),
        (dict(fps=25.0, every=4), "fps or every"),
    ):
        with pytest.raises(ValueError, match=field):
            FrameSkipRecordVideo(_hover_env(), str(tmp_path / "videos"), **kwargs)


@pytest.mark.slow
def test_frame_skip_video_file_plays_in_real_time(tmp_path):
    """The mp4 holds one frame per 4 control steps and lasts as long as the flight did."""
    from moviepy import VideoFileClip

    folder = tmp_path / "videos"
    env = FrameSkipRecordVideo(_hover_env(seconds=1.0), str(folder), fps=25.0, episode_trigger=lambda i: i == 0)
    steps = _fly(env)
    env.close()
    (path,) = folder.glob("*.mp4")
    with VideoFileClip(str(path)) as clip:
        assert clip.fps == pytest.approx(25.0)
        frames = sum(1 for _ in clip.iter_frames())
        assert clip.size == [32, 32]
    assert frames == steps // 4 + 1
    assert frames / 25.0 == pytest.approx(steps / 100.0, abs=0.041)  # duration = episode + the reset frame
