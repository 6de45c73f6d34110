"""The `mps` command: a real run directory with HDF5 and VTU files that read back."""

import json
import subprocess
import sys
import tomllib

import h5py
import meshio
import numpy as np
from click.testing import CliRunner

from mps_cli.cli import main

from .helpers import CASES

SHORT = ["--set", "time.end_time=0.02", "--set", "time.output_interval=0.01"]


def test_run_writes_a_complete_run_directory(tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", str(CASES / "dambreak.toml"), "--out", str(out), "-q", *SHORT])
    assert res.exit_code == 0, res.output
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["completed"] is True and manifest["steps"] > 0
    assert manifest["overrides"] == ["time.end_time=0.02", "time.output_interval=0.01"]  # --set, recorded
    assert set(manifest["seconds_per_phase"]) >= {"neighbours", "explicit", "assembly", "solve", "correction", "output"}
    resolved = tomllib.loads((out / "case.toml").read_text())
    assert resolved["time"]["end_time"] == 0.02 and "tolerance" in resolved["solver"]
    with h5py.File(out / "particles.h5") as f:
        names = sorted(f["snapshots"])
        assert names == ["000000", "000001", "000002"]
        times = [f["snapshots"][n].attrs["time"] for n in names]
        assert np.allclose(times, [0.0, 0.01, 0.02], atol=1e-12)  # snapshots land exactly on output times
        n = f["particles/kind"].shape[0]
        assert f["snapshots/000002/position"].shape == (n, 2)
        assert f["snapshots/000002/pressure"].shape == (n,)
        assert list(f["particles"].attrs["material_names"]) == ["water"]
    mesh = meshio.read(out / "vtu" / "dambreak_000002.vtu")
    assert mesh.points.shape == (n, 3)
    assert {"pressure", "velocity", "material", "kind"} <= set(mesh.point_data)
    pvd = (out / "vtu" / "dambreak.pvd").read_text()
    assert pvd.count("<DataSet") == 3


def test_existing_run_directory_is_not_overwritten(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    res = CliRunner().invoke(main, ["run", str(CASES / "dambreak.toml"), "--out", str(out), "-q", *SHORT])
    assert res.exit_code == 2
    assert "--overwrite" in res.output
    assert (out / "keep.txt").read_text() == "precious"


def test_bad_key_is_one_line_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((CASES / "dambreak.toml").read_text().replace("restitution", "x").replace("[solver]", "[solver]") + "\n[time2]\n")
    proc = subprocess.run([sys.executable, "-m", "mps_cli.cli", "run", str(bad), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "time2" in proc.stderr and "did you mean 'time'" in proc.stderr


def test_unstable_fixed_time_step_is_refused(tmp_path):
    res = CliRunner().invoke(main, ["run", str(CASES / "dambreak.toml"), "--out", str(tmp_path / "o"),
                                    "--set", "time.adaptive=false", "--set", "time.step=0.01", "--set", "time.output_interval=0.01"])
    assert res.exit_code == 2
    assert "Courant limit" in res.output


def test_info_prints_counts_and_constants():
    res = CliRunner().invoke(main, ["info", str(CASES / "dambreak.toml")])
    assert res.exit_code == 0, res.output
    assert "800" in res.output and "lambda" in res.output and "memory estimate" in res.output


def test_info_lists_a_liquefied_material():
    res = CliRunner().invoke(main, ["info", str(CASES / "hamada1998.toml"), "--set", "materials.sand.rheology.model='liquefied'",
                                    "--set", "materials.sand.rheology.consolidation_coefficient=1e-3"])
    assert res.exit_code == 0, res.output
    assert "liquefied: c_v = 0.001 m^2/s" in res.output


def test_info_names_the_wall_viscosity_rule():
    """The Bingham pile case pairs its walls with each particle's own viscosity; mps info says so, and not by
    default."""
    res = CliRunner().invoke(main, ["info", str(CASES / "bingham_pile.toml"), "--set", "particles.spacing=0.02"])
    assert res.exit_code == 0, res.output
    assert 'solver.wall_viscosity = "particle"' in res.output
    res = CliRunner().invoke(main, ["info", str(CASES / "bingham_pile.toml"), "--set", "particles.spacing=0.02",
                                    "--set", 'solver.wall_viscosity="neighbours"'])
    assert res.exit_code == 0, res.output
    assert "wall_viscosity" not in res.output


def test_version_is_one_number_everywhere():
    """`mps --version`, the package, pyproject.toml and CITATION.cff name the same version."""
    import re
    import tomllib

    from mps_cli import __version__

    from .helpers import ROOT

    res = CliRunner().invoke(main, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"mps, version {__version__}"
    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"] == __version__
    assert re.search(r"^version: (\S+)$", (ROOT / "CITATION.cff").read_text(), re.M).group(1) == __version__
