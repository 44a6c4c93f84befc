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
                            u.spec_robot.sensor_angle_rad, band_mm=u.wall_band_mm)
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


def test_video_mp4(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    imageio = pytest.importorskip("imageio.v2")
    view = TopView(cgps_sim.load_arena("empty"), 120)
    p = tmp_path / "run.mp4"
    with VideoWriter(p, fps=10) as v:
        for k in range(6):
            v.append(view.frame((200 + 30 * k, 300, 0.0)))
    reader = imageio.get_reader(p)
    assert reader.get_meta_data()["fps"] == 10 and sum(1 for _ in reader) == 6
    reader.close()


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


# --------------------------------------------------------------- the CLI: --video, replay, --live, --gui

def _main(argv):
    from cgps.cli.main import main
    return main(argv)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    ck = tmp_path_factory.mktemp("run") / "ck.json"
    assert _main(["run", "avoid", "--cycles", "12", "-q", "--checkpoint", str(ck)]) == 0
    return ck


def test_run_video(tmp_path, capsys):
    imageio = pytest.importorskip("imageio.v2")
    out = tmp_path / "run.gif"
    assert _main(["run", "avoid", "--cycles", "5", "-q", "--video", str(out)]) == 0
    assert f"video: {out} (20 frames)" in capsys.readouterr().out
    frames = imageio.mimread(out)
    assert 2 <= len(frames) <= 20 and frames[0].shape[:2] == (384, 480)  # (identical frames are merged)


def test_replay(tmp_path, capsys, checkpoint):
    import json
    pytest.importorskip("imageio.v2")
    out = tmp_path / "replay.gif"
    capsys.readouterr()
    assert _main(["replay", str(checkpoint), "--cycles", "6", "--video", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["task"] == "avoid" and d["evaluations"] == 24 and d["trained_cycles"] == 12
    assert d["video"]["frames"] == 24 and out.stat().st_size > 1000
    assert d["sim_seconds"] == pytest.approx(24 * 0.3)
    assert set(d["figures"]) >= {"collisions", "contact_s", "mm_travelled"}
    assert sum(d["primitive_share"].values()) == pytest.approx(1.0)
    # the same replay twice: the same figures (learning off, one seed)
    assert _main(["replay", str(checkpoint), "--cycles", "6", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["figures"] == d["figures"]


def test_video_bad_input_is_one_line(tmp_path, capsys, checkpoint, monkeypatch):
    assert _main(["replay", str(checkpoint), "--video", str(tmp_path / "x.avi")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ".gif or .mp4" in err
    assert _main(["replay", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    assert _main(["run", "avoid", "--cycles", "1", "-q", "--video", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cgps[video]" in err
    assert not (tmp_path / "x.gif").exists()


def test_live_figure_draws_the_arena(tmp_path):
    from cgps.cli.replay import path_picture
    from cgps.robot.controller import OnlineController, make_env

    ctrl = OnlineController(make_env("default"), "avoid", seed=0)
    ctrl.trace = []
    ctrl.run(10)
    img = path_picture(ctrl, 40)
    view = TopView(cgps_sim.load_arena("default"), 480, band_mm=40.0)
    assert img.shape == view.background.shape
    (c, r), = view.to_px([(480, 490)])
    assert _near(img[int(r), int(c)].astype(int), R.WALL)  # the arena is drawn
    assert (img != view.background).any(axis=2).sum() > 200  # and the path and the robot on it
    ctrl.env.close()
    assert _main(["run", "avoid", "--cycles", "100", "-q", "--live", str(tmp_path)]) == 0
    assert (tmp_path / "live.png").stat().st_size > 5000


def test_gui_camera_frames_the_arena_from_above():
    a = cgps_sim.load_arena("default")  # 1000 x 800 mm
    cam = R.gui_camera(a)
    assert cam["cameraTargetPosition"] == [0.5, 0.4, 0.0] and cam["cameraPitch"] < -89.9
    half_h = cam["cameraDistance"] * np.tan(np.radians(R.GUI_FOV_DEG / 2))
    assert 0.4 < half_h * R.GUI_FILL + 1e-9 and half_h * 4 / 3 * R.GUI_FILL >= 0.5 - 1e-9  # it all fits
    assert half_h < 0.6  # and fills the window


def test_gui_without_display_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert _main(["run", "avoid", "--gui", "--cycles", "1"]) == 2
    assert "display" in capsys.readouterr().err
