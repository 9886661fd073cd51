"""agents.eval.video: side-by-side clips of several policies, written as MP4 and GIF."""

from __future__ import annotations

import dataclasses
import itertools
import subprocess
import sys

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from agents.eval import evaluate
from agents.eval.video import INSTALL_HINT, render_frames, write_video
from two_link_env.scenarios import Scenario
from two_link_env.simulation import EnvConfig
from two_link_env.tasks import SetpointTask

SHORT = Scenario(
    "video-test",
    "A 0.3 s setpoint move, for a tiny clip.",
    EnvConfig(task=SetpointTask(qd=(1.0, -1.0))),
    duration=0.3,
)
FPS = 25
N_FRAMES = 8  # frames at 0, 0.04, ..., 0.28 s: the last row is at 0.29 s
WIDTH = 128


@pytest.fixture(scope="module")
def results():
    return [evaluate(name, SHORT) for name in ("pid", "smc")]


@pytest.fixture(scope="module")
def clip(results, tmp_path_factory):
    stem = tmp_path_factory.mktemp("video") / "clip"
    return write_video(results, stem, fps=FPS, panel_width=WIDTH)


def gif_frames(path):
    with Image.open(path) as gif:
        frames = []
        for i in range(gif.n_frames):
            gif.seek(i)
            frames.append(np.asarray(gif.convert("RGB")))
    return frames


def mp4_frames(path, size):
    """Decode with the ffmpeg binary of imageio-ffmpeg; returns (ffmpeg's log, frames)."""
    width, height = size
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-nostdin", "-i", str(path)]
    cmd += ["-f", "rawvideo", "-pix_fmt", "rgb24", "-"]
    out = subprocess.run(cmd, capture_output=True, check=True)
    frames = np.frombuffer(out.stdout, np.uint8).reshape(-1, height, width, 3)
    return out.stderr.decode(errors="replace"), list(frames)


@pytest.mark.slow
def test_writes_mp4_and_gif_next_to_the_stem(clip):
    assert [p.name for p in clip] == ["clip.mp4", "clip.gif"]
    assert all(p.stat().st_size > 0 for p in clip)
    assert sorted(p.name for p in clip[0].parent.iterdir()) == ["clip.gif", "clip.mp4"]


def test_gif_has_one_frame_per_period_side_by_side_panels(clip):
    frames = gif_frames(clip[1])
    assert len(frames) == N_FRAMES
    height, width, _ = frames[0].shape
    assert width == 2 * WIDTH  # two panels; already a multiple of 16
    assert height % 16 == 0
    with Image.open(clip[1]) as gif:
        assert gif.info["duration"] == 1000 // FPS
    last = frames[-1]
    arms = slice(int(0.3 * height), height)  # below the title row and the policy names
    assert not np.array_equal(last[arms, :WIDTH], last[arms, WIDTH:])  # pid's arm is not smc's
    r, g, b = (last[arms].astype(int)[..., c] for c in range(3))
    assert (b - r > 80).any()  # the renderer's blue arm
    assert ((r - b > 80) | (g - r > 60)).any()  # its red or green torque arcs


def test_time_stamp_changes_and_scenario_name_does_not(clip):
    frames = gif_frames(clip[1])
    title = slice(0, int(0.08 * frames[0].shape[0]))
    left, right = slice(0, WIDTH // 2), slice(WIDTH + WIDTH // 2, 2 * WIDTH)
    for a, b in itertools.pairwise(frames):
        assert not np.array_equal(a[title, right], b[title, right])
        assert np.array_equal(a[title, left], b[title, left])


def test_mp4_decodes_to_the_same_frames(clip):
    reference = gif_frames(clip[1])
    height, width, _ = reference[0].shape
    log, frames = mp4_frames(clip[0], (width, height))
    assert f"{width}x{height}" in log
    assert f"{FPS} fps" in log
    assert len(frames) == N_FRAMES
    # H.264 is lossy: close on average, not equal.
    assert np.abs(frames[-1].astype(int) - reference[-1]).mean() < 4


def test_render_frames_match_and_max_seconds_shortens(results):
    frames = list(render_frames(results, fps=FPS, panel_width=WIDTH, max_seconds=0.1))
    assert len(frames) == 3  # 0, 0.04, 0.08 s
    assert frames[0].dtype == np.uint8
    assert frames[0].shape[1] == 2 * WIDTH


def test_diverged_episode_keeps_its_last_pose_and_says_so(results):
    pid = results[0]
    tr = pid.trajectory(0)
    cut = dataclasses.replace(
        tr, t=tr.t[:5], q=tr.q[:5], qd=tr.qd[:5], tau=tr.tau[:5], diverged=True
    )
    diverged = dataclasses.replace(pid, trajectories={0: cut})
    frames = list(render_frames([diverged, results[1]], fps=FPS, panel_width=WIDTH))
    assert len(frames) == N_FRAMES  # the clip runs as long as the longest episode
    arms = slice(int(0.3 * frames[0].shape[0]), None)
    assert np.array_equal(frames[2][arms, :WIDTH], frames[-1][arms, :WIDTH])
    label = slice(int(0.1 * frames[0].shape[0]), int(0.25 * frames[0].shape[0]))
    red = np.all(frames[-1][label, :WIDTH] == (190, 30, 30), axis=-1)
    assert red.any()
    assert not np.all(frames[0][label, :WIDTH] == (190, 30, 30), axis=-1).any()


def test_refuses_results_of_different_scenarios(results):
    other = dataclasses.replace(results[1], scenario=dataclasses.replace(SHORT, name="other"))
    with pytest.raises(ValueError, match=r"results must all be of one scenario"):
        write_video([results[0], other], "unused")


def test_refuses_a_result_without_episode_0(results):
    bare = dataclasses.replace(results[0], trajectories={})
    with pytest.raises(ValueError, match=r"results\[0\] \('pid' on 'video-test'\) has no traj"):
        write_video([bare], "unused")


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"fps": 0}, ValueError, "fps"),
        ({"fps": 2.5}, TypeError, "fps"),
        ({"fps": 60}, ValueError, "fps"),
        ({"max_seconds": -1.0}, ValueError, "max_seconds"),
        ({"panel_width": 10}, ValueError, "panel_width"),
        ({"formats": ("webm",)}, ValueError, "formats"),
        ({"formats": ()}, ValueError, "formats"),
        ({"torque_scale": (1.0, 0.0)}, ValueError, r"torque_scale\[1\]"),
    ],
)
def test_bad_options_name_the_parameter(results, tmp_path, kwargs, error, match):
    with pytest.raises(error, match=match):
        write_video(results, tmp_path / "clip", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_refuses_non_results_and_a_suffixed_stem(results, tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        write_video([], tmp_path / "clip")
    with pytest.raises(TypeError, match=r"results\[0\] must be an EvalResult"):
        write_video(["pid"], tmp_path / "clip")
    with pytest.raises(ValueError, match="path_stem"):
        write_video(results, tmp_path / "clip.gif")


@pytest.mark.parametrize("module", ["imageio_ffmpeg", "PIL.Image", "pygame"])
def test_missing_extra_is_a_one_line_install_hint(results, tmp_path, monkeypatch, module):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail
    with pytest.raises(ImportError) as info:
        write_video(results, tmp_path / "clip", formats=("mp4",))
    message = str(info.value)
    assert INSTALL_HINT in message
    assert INSTALL_HINT == 'pip install "two-link-arm[video]"'
    assert "\n" not in message
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_importing_the_module_imports_no_video_dependency():
    code = (
        "import sys, agents.eval, agents.eval.video\n"
        "print(sorted(m for m in ('PIL', 'imageio_ffmpeg', 'pygame') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
