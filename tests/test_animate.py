"""pendubot animate: MP4 (imageio-ffmpeg) and GIF (pillow) from a log; bad input is one line, exit 2."""

import subprocess

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from pendubot.cli import main


def _log(tmp_path, columns=("plant.phi", "plant.psi")):
    t = np.arange(201) * 0.005
    path = tmp_path / "run.csv"
    rows = [",".join(["time", *columns])]
    values = [[x, 0.1 * np.cos(3 * x), 0.3 * np.sin(2 * x)][: 1 + len(columns)] for x in t]
    rows += [",".join(repr(float(v)) for v in row) for row in values]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.slow
def test_gif_has_one_frame_per_fps_step(tmp_path):
    out = tmp_path / "run.gif"
    assert main(["animate", str(_log(tmp_path)), "--out", str(out), "--fps", "10", "--speed", "0.5"]) == 0
    with Image.open(out) as image:
        assert image.n_frames == 21  # 1 s of log at 0.5x: 2 s of video at 10 fps, both ends


def test_mp4_is_a_video_ffmpeg_reads(tmp_path):
    log = _log(tmp_path, columns=("rig.phi", "rig.psi"))  # a HIL log names the rig node
    assert main(["animate", str(log), "--fps", "5"]) == 0
    out = log.with_suffix(".mp4")
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(out)], capture_output=True, text=True)
    assert "Video: h264" in probe.stderr


@pytest.mark.parametrize(
    "args, expected",
    [
        (["missing.csv"], "cannot read"),
        (["LOG", "--out", "x.avi"], "--out: "),
        (["LOG", "--phi", "plant.theta"], "no column 'plant.theta'"),
        (["LOG", "--speed", "0"], "--speed"),
        (["BAD"], "bad.csv: "),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, args, expected):
    log = _log(tmp_path)
    (tmp_path / "bad.csv").write_text("time,plant.phi\n0.0,x\n")
    paths = {"LOG": str(log), "BAD": str(tmp_path / "bad.csv")}
    args = [paths.get(a) or (str(tmp_path / a) if a.endswith((".csv", ".avi")) else a) for a in args]
    assert main(["animate", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "run.csv"]
