"""`mps animate`: GIFs of a tiny run (tests/data/spreading_tiny.toml, 5 snapshots 0 to 0.4 s), an incomplete run,
and one-line errors for bad options and run directories."""

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from mps_cli.cli import main
from mps_cli.postprocess import animate as an
from mps_cli.postprocess.rundir import load_run

from .helpers import cached_run

TINY = Path(__file__).resolve().parent / "data" / "spreading_tiny.toml"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return cached_run(tmp_path_factory, TINY)


@pytest.fixture
def tiny_copy(tiny, tmp_path):
    dst = tmp_path / "run"
    shutil.copytree(tiny, dst)
    return dst


def animate(*args):
    return CliRunner().invoke(main, ["animate", *map(str, args)])


def frames(path) -> int:
    with Image.open(path) as im:
        assert im.format == "GIF"
        return im.n_frames


@pytest.mark.parametrize("colour", ["material", "pressure", "speed"])
def test_each_colouring_writes_one_frame_per_snapshot(tiny, tmp_path, colour):
    out = tmp_path / f"{colour}.gif"
    res = animate(tiny, "--colour", colour, "--out", out)
    assert res.exit_code == 0, res.output
    assert res.stderr.strip() == f"wrote {out} (5 frames)"
    assert frames(out) == 5
    with Image.open(out) as im:
        assert im.size[0] == 640  # 8 in at the default 80 dpi
        assert im.info["duration"] == 100  # ms, the default 10 frames per second
    assert not list(tmp_path.glob(".*partial*"))


def test_default_output_every_times_fps_and_overwrite(tiny_copy):
    res = animate(tiny_copy)
    assert res.exit_code == 0, res.output
    default = tiny_copy / "post" / "animation.gif"
    assert frames(default) == 5
    res = animate(tiny_copy, "--every", 2, "--fps", 4, "--overwrite")  # snapshots 0, 0.2, 0.4 s
    assert res.exit_code == 0, res.output
    assert frames(default) == 3
    with Image.open(default) as im:
        assert im.info["duration"] == 250
    res = animate(tiny_copy, "--times", "0.1,0.3", "--dpi", 50, "--overwrite")  # 0.1, 0.2, 0.3 s
    assert res.exit_code == 0, res.output
    assert frames(default) == 3
    with Image.open(default) as im:
        assert im.size[0] == 400


def test_incomplete_run_animates_what_it_has(tiny_copy, tmp_path):
    """A killed run: run.json still says running, and a snapshot interrupted while being written is skipped."""
    manifest = json.loads((tiny_copy / "run.json").read_text())
    manifest.update(status="running", completed=False)
    (tiny_copy / "run.json").write_text(json.dumps(manifest))
    with h5py.File(tiny_copy / "particles.h5", "a") as f:
        last = sorted(f["snapshots"])[-1]
        g = f.create_group(f"snapshots/{int(last) + 1:06d}")
        g.attrs.update({"time": 0.5, "step": 999, "status": "ok", "complete": 0})
        g["position"] = f[f"snapshots/{last}/position"][()]
    assert load_run(tiny_copy).skipped
    out = tmp_path / "killed.gif"
    res = animate(tiny_copy, "--out", out, "--colour", "speed")
    assert res.exit_code == 0, res.output
    assert frames(out) == 5


def test_colour_limits_are_fixed_over_the_movie(tiny):
    run = load_run(tiny)
    idx = range(len(run.times))
    pressure = [run.pressure(i)[run.fluid] for i in idx]
    lo, hi = an.colour_limits(pressure, "pressure")
    assert lo == 0.0 and hi == pytest.approx(np.percentile([p.max() for p in pressure], 99)) and hi > 0
    speeds = np.linalg.norm(run.velocity[:, run.fluid], axis=-1)
    lo, hi = an.colour_limits(list(speeds), "speed")
    assert lo == 0.0 and hi == pytest.approx(np.percentile(speeds, 99)) and hi > 0
    assert an.colour_limits([np.zeros(3)], "speed") == (0.0, 1.0)  # a still run: a range all the same


def _one_line_error(res) -> str:
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


@pytest.mark.parametrize("args, words", [
    (["--colour", "rainbow"], ["--colour", "material, pressure, speed"]),
    (["--every", "0"], ["--every", ">= 1"]),
    (["--every", "1.5"], ["--every", "whole number"]),
    (["--fps", "0"], ["--fps", "> 0"]),
    (["--fps", "-2"], ["--fps", "> 0"]),
    (["--fps", "fast"], ["--fps", "not a number"]),
    (["--dpi", "0"], ["--dpi"]),
    (["--times", "1"], ["--times", "T0,T1"]),
    (["--times", "0.3,0.1"], ["--times", "T0 <= T1"]),
    (["--times", "a,b"], ["--times"]),
    (["--times", "5,6"], ["no snapshot within --times 5,6", "0 to 0.4 s"]),
    (["--out", "x.png"], ["--out", ".gif, .mp4"]),
])
def test_bad_options_are_one_line_errors(tiny, tmp_path, args, words):
    args = ["--out", str(tmp_path / args[1])] if args[0] == "--out" else [*args, "--out", str(tmp_path / "a.gif")]
    line = _one_line_error(animate(tiny, *args))
    for w in words:
        assert w in line, line
    assert not (tmp_path / "a.gif").exists()


def test_bad_run_directories_and_existing_output(tiny_copy, tmp_path):
    assert "does not exist" in _one_line_error(animate(tmp_path / "nowhere"))
    out = tmp_path / "a.gif"
    out.write_bytes(b"keep me")
    line = _one_line_error(animate(tiny_copy, "--out", out))
    assert str(out) in line and "--overwrite" in line
    assert out.read_bytes() == b"keep me"
    (tiny_copy / "particles.h5").unlink()
    assert "particles.h5 is missing" in _one_line_error(animate(tiny_copy, "--out", tmp_path / "b.gif"))


def test_mp4_without_ffmpeg_says_so(tiny, tmp_path, monkeypatch):
    from matplotlib import animation

    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    line = _one_line_error(animate(tiny, "--out", tmp_path / "a.mp4"))
    assert "--out" in line and "ffmpeg" in line


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg not installed")
def test_mp4_with_ffmpeg(tiny, tmp_path):
    out = tmp_path / "a.mp4"
    res = animate(tiny, "--out", out, "--every", 2)
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 0 and "(3 frames)" in res.stderr
