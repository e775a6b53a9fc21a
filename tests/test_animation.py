"""``flexjoint.presentation.animation`` and ``flexjoint track --animate``."""

from __future__ import annotations

import gc
import json
import math
import sys
import warnings

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.cli import main
from flexjoint.errors import DoubtfulSettingWarning
from flexjoint.presentation.animation import animate_joint, check_target, joint_frames

# slow tier (README, Run the tests): the MP4 encoder and the CLI runs; the frames, the GIF
# writer and the target checks stay in the fast tier (about 4 s of CPU, warm)


@pytest.fixture(scope="module")
def run():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        ctrl = fj.FixedTimeNTSMC()
    ref = fj.HOTP(4.2146e-3, 1.0, math.radians(5), math.radians(45))
    return fj.simulate(fj.JointParams.paper(), ctrl, ref, t_span=(0, 1.5), dt=1e-3)


def test_frames_follow_the_motion(run):
    frames = list(joint_frames(run, fps=10, size=(320, 160)))
    assert len(frames) == 16  # t = 0, 0.1, ..., 1.5 s
    assert frames[0].shape == (160, 320, 3) and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[8])  # the joint moved
    # exaggerating the deflection changes the drawing once E != 0
    big = list(joint_frames(run, fps=10, size=(320, 160), exaggerate=10.0))
    assert not np.array_equal(frames[8], big[8])


def test_gif(run, tmp_path):
    from PIL import Image

    path = animate_joint(run, tmp_path / "a.gif", fps=10, size=(320, 160))
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 16 and im.size == (320, 160)


@pytest.mark.slow
def test_mp4(run, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    path = animate_joint(run, tmp_path / "a.mp4", fps=10, size=(320, 160))
    assert path.read_bytes()[4:8] == b"ftyp"
    with warnings.catch_warnings():
        # imageio-ffmpeg's reader leaves its subprocess pipes to the garbage collector
        warnings.simplefilter("ignore", ResourceWarning)
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = next(reader)
        n = sum(1 for _ in reader)
        del reader
        gc.collect()
    assert tuple(meta["size"]) == (320, 160)
    assert n == 16
    assert not list(tmp_path.glob(".*part*"))  # no temporary file left


def test_bad_targets(monkeypatch):
    with pytest.raises(fj.InvalidParameterError, match=r"\.gif or \.mp4"):
        check_target("x.avi")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(fj.InvalidParameterError, match="pip install imageio-ffmpeg"):
        check_target("x.mp4")


@pytest.mark.slow
def test_track_animate(tmp_path, capsys, monkeypatch):
    gif = tmp_path / "t.gif"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        assert main(["track", "--tf", "1", "--duration", "1.5", "--dt", "1e-3",
                     "--animate", str(gif)]) == 0
    assert gif.read_bytes()[:6] == b"GIF89a" and f"wrote {gif}" in capsys.readouterr().out
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    assert main(["track", "--animate", str(tmp_path / "t.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install imageio-ffmpeg" in err[0]
    assert not (tmp_path / "t.mp4").exists()
    with pytest.raises(SystemExit) as exc:      # the suffix is checked while parsing
        main(["track", "--animate", str(tmp_path / "t.avi")])
    assert exc.value.code == 2


@pytest.mark.slow
def test_arm_track_animate(tmp_path, capsys):
    from PIL import Image

    gif = tmp_path / "arm.gif"
    assert main(["arm", "track", "--goal", "30", "-20", "--tf", "0.5", "--duration", "1.0",
                 "--animate", str(gif), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["animation"] == str(gif)
    with Image.open(gif) as im:
        assert im.n_frames == 21  # 20 frames per second of simulated time, 0..1 s
    with pytest.raises(SystemExit) as exc:
        main(["arm", "track", "--goal", "30", "-20", "--animate", str(tmp_path / "a.avi")])
    assert exc.value.code == 2
    assert main(["arm", "track", "--robot", "ur5", "--goal", "0", "0", "0", "0", "0", "10",
                 "--animate", str(tmp_path / "u.gif")]) == 2
    assert "planar two-link" in capsys.readouterr().err
