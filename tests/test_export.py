"""`mps export RUN_DIR --vtu`: the VTU series rebuilt from particles.h5 equals the one `mps run` writes."""

import h5py
import meshio
import numpy as np
from click.testing import CliRunner

from mps_cli.cli import main

from .helpers import CASES

SHORT = ["--set", "time.end_time=0.02", "--set", "time.output_interval=0.01"]


def _run(out, *extra):
    res = CliRunner().invoke(main, ["run", str(CASES / "dambreak.toml"), "--out", str(out), "-q", *SHORT, *extra])
    assert res.exit_code == 0, res.output


def test_export_rebuilds_the_series_a_run_writes(tmp_path):
    with_vtu, without = tmp_path / "a", tmp_path / "b"
    _run(with_vtu)
    _run(without, "--set", "output.vtu=false")
    assert not (without / "vtu").exists()
    res = CliRunner().invoke(main, ["export", str(without), "--vtu"])
    assert res.exit_code == 0, res.output
    pvd = (without / "vtu" / "dambreak.pvd").read_text()
    assert pvd.count("<DataSet") == 3 and 'timestep="0.02"' in pvd
    # the exported file holds its run's snapshot exactly, with the fields and types `mps run` writes
    with h5py.File(without / "particles.h5") as f:
        pos = f["snapshots/000002/position"][()]
        pressure = f["snapshots/000002/pressure"][()]
    mesh = meshio.read(without / "vtu" / "dambreak_000002.vtu")
    assert np.array_equal(mesh.points[:, :2], pos) and np.array_equal(mesh.point_data["pressure"], pressure)
    ref = meshio.read(with_vtu / "vtu" / "dambreak_000002.vtu")
    assert set(mesh.point_data) == set(ref.point_data)  # the same fields as `mps run` writes
    for k, v in ref.point_data.items():
        assert mesh.point_data[k].shape == v.shape and mesh.point_data[k].dtype == v.dtype, k


def test_export_refuses_to_clobber_and_bad_directories(tmp_path):
    run = tmp_path / "run"
    _run(run)
    res = CliRunner().invoke(main, ["export", str(run), "--vtu"])
    assert res.exit_code == 2 and "--overwrite" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(main, ["export", str(run), "--vtu", "--overwrite"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["export", str(tmp_path / "nothing"), "--vtu"])
    assert res.exit_code == 2 and "particles.h5" in res.output
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "particles.h5").write_bytes(b"not hdf5")
    res = CliRunner().invoke(main, ["export", str(tmp_path / "bad"), "--vtu"])
    assert res.exit_code == 2 and "cannot be read" in res.output and "Traceback" not in res.output
