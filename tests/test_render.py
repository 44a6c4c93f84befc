"""The top-view renderer (cgps_sim.render): what it draws, incremental paths, PNG and video files."""
import subprocess
import sys
import zlib

import numpy as np
import pytest

import cgps_sim
from cgps_sim import render as R
from cgps_sim.render import TopView, VideoWriter, render_top_view, save_png


@pytest.fixture(scope="module")
def view():
    return TopView(cgps_sim.load_arena("default"), 600, band_mm=40.0)


def _px(view, x, y):
    (c, r), = view.to_px([(x, y)])
    return view.background[int(r), int(c)].astype(int)


def _near(rgb, colour, tol=40):
    return np.abs(rgb - R._rgb8(colour).astype(int)).max() <= tol


def test_background_draws_the_arena(view):
    assert view.background.shape == (480, 600, 3) and view.background.dtype == np.uint8
    assert _near(_px(view, 480, 490), R.WALL)                 # the divider wall
    assert _near(_px(view, 720, 250), R.OBSTACLE)             # the block
    assert _near(_px(view, 560, 160), R.LAMP)                 # the lamp
    assert _near(_px(view, 600, 450), R.FLOOR, tol=12)        # open floor, far from everything
    bay = _px(view, 150, 130)                                 # deep in a dark area: DARK over the floor
    assert bay[2] > bay[1] + 30 and _near(bay, DARKEST := (0.85 * np.array(R.DARK) + 0.15 * np.array(R.FLOOR)))
    assert _near(_px(view, 500, 300), 0.6 * np.array(R.START) + 0.4 * np.array(R.FLOOR), tol=20)
    # the wall band: the robot's centre 27.5 + 40 mm from the divider counts, 27.5 - 5 does not
    assert _near(_px(view, 480 + 5 + 27.5 + 20, 490), R.BAND, tol=12)
    assert _near(_px(view, 480 + 5 + 20, 490), R.FLOOR, tol=12)
    assert _near(_px(view, 480 + 5 + 27.5 + 60, 490), R.FLOOR, tol=12)
    assert DARKEST is not None


def test_robot_and_heading(view):
    img = view.frame((600, 450, 0.0))
    (c, r), = view.to_px([(600, 450)])
    assert _near(img[int(r), int(c) - 8].astype(int), R.ROBOT)       # body behind the centre
    assert _near(img[int(r), int(c) + 10].astype(int), R.HEADING)    # the heading line points to +x
    assert (img != view.background).any() and (view.canvas == view.background).all()


def test_incremental_path_equals_drawing_it_whole():
    env = cgps_sim.KheperaEnv(arena="default", ticks_per_step=30, render_mode="rgb_array", noise=False)
    env.reset(seed=0)
    env.render()
    for k in range(40):
        env.unwrapped.set_trail_color((1.0, 0.0, 0.0) if k % 2 else (0.0, 1.0, 0.0))
        env.step([6, 12])  # a circle of 80 mm radius left of the start
        img = env.render()  # one segment at a time
    u = env.unwrapped
    assert u.collisions == 0  # (no collision marks to draw in the picture made whole)
    whole = render_top_view(u.arena, u.pose, u._trail, u._trail_colors, u.spec_robot.body_radius_mm, 600,
                            u.spec_robot.sensor_angle_rad)
    assert (img == whole).all()
    reds = (img == (255, 0, 0)).all(axis=2)
    greens = (img == (0, 255, 0)).all(axis=2)
    assert reds.sum() > 50 and greens.sum() > 50
    # a reset starts a new path
    env.reset(seed=0)
    assert not (env.render() == (255, 0, 0)).all(axis=2).any()


def test_collisions_are_marked():
    env = cgps_sim.KheperaEnv(arena="default", ticks_per_step=30, render_mode="rgb_array", noise=False)
    env.reset(seed=0, options={"pose": (600, 700, np.pi / 2)})  # facing the north wall, 95 mm off
    env.render()
    mark = R._rgb8(R.COLLISION)
    n0 = (env.render() == mark).all(axis=2).sum()
    for _ in range(10):
        env.step([20, 20])
        img = env.render()
    assert env.unwrapped.collisions >= 1
    assert (img == mark).all(axis=2).sum() > n0 + 20


def test_png_round_trip(tmp_path):
    img = (np.arange(5 * 7 * 3) % 256).astype(np.uint8).reshape(5, 7, 3)
    p = tmp_path / "x.png"
    save_png(p, img)
    data = p.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    idat = data.index(b"IDAT")
    n = int.from_bytes(data[idat - 4:idat], "big")
    raw = np.frombuffer(zlib.decompress(data[idat + 4:idat + 4 + n]), np.uint8).reshape(5, 1 + 7 * 3)
    assert (raw[:, 0] == 0).all() and (raw[:, 1:].reshape(5, 7, 3) == img).all()
    with pytest.raises(ValueError, match="RGB"):
        save_png(p, img[..., 0])


def test_video_gif(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    view = TopView(cgps_sim.load_arena("empty"), 120)
    p = tmp_path / "run.gif"
    with VideoWriter(p, fps=10) as v:
        for k in range(5):
            v.append(view.frame((200 + 30 * k, 300, 0.0), trail=[(200, 300)] + [(200 + 30 * j, 300) for j in range(k + 1)]))
    frames = imageio.mimread(p)
    assert len(frames) == 5 and frames[0].shape[:2] == (120, 120)


def test_video_errors(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="gif or .mp4"):
        VideoWriter(tmp_path / "x.avi")
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    with pytest.raises(RuntimeError, match=r"cgps\[video\]"):
        VideoWriter(tmp_path / "x.gif")


def test_frames_need_no_matplotlib(tmp_path):
    code = ("import sys, cgps_sim\n"
            "env = cgps_sim.KheperaEnv(render_mode='rgb_array'); env.reset(seed=0); env.step([5, 5])\n"
            "assert env.render().shape == (480, 600, 3)\n"
            "print('matplotlib' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_bad_width():
    with pytest.raises(ValueError, match="width_px"):
        TopView(cgps_sim.load_arena("empty"), 10)
