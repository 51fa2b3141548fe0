"""The ament_python layout: colcon builds it into the tree `ros2 run` resolves."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    colcon = shutil.which("colcon") or str(Path(sys.executable).parent / "colcon")
    if not Path(colcon).exists():
        pytest.fail("colcon not installed (pip install colcon-common-extensions)")
    d = tmp_path_factory.mktemp("colcon")
    p = subprocess.run([colcon, "--log-base", str(d / "log"), "build", "--base-paths", str(ROOT),
                        "--build-base", str(d / "build"), "--install-base", str(d / "install")],
                       capture_output=True, text=True, cwd=d, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    return d / "install" / "lar_sim"


def test_ament_layout(install):
    assert (install / "share/ament_index/resource_index/packages/lar_sim").is_file()
    assert (install / "share/lar_sim/package.xml").is_file()
    assert (install / "share/lar_sim/config/triple_sphere.yaml").is_file()
    assert (install / "lib/lar_sim/lar-sim").is_file()


def test_ament_index_resolves_and_executables_run(install):
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(install)
    site = next((install / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = str(site) + os.pathsep + env.get("PYTHONPATH", "")
    code = ("from ament_index_python.packages import get_package_share_directory as g;"
            "print(g('lar_sim'))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert Path(p.stdout.strip()) == install / "share" / "lar_sim"
    exes = sorted((install / "lib" / "lar_sim").iterdir())
    assert exes
    for exe in exes:
        r = subprocess.run([sys.executable, str(exe), "--help"], capture_output=True, text=True,
                           env=env, timeout=120, cwd="/")
        assert r.returncode == 0, f"{exe.name} --help: {r.stderr}"
        assert "usage" in r.stdout.lower()
    # The installed package finds its scenario through the ament index, not the source tree.
    r = subprocess.run([sys.executable, "-c", "from lar_sim import scenario; print(scenario.config_dir())"],
                       capture_output=True, text=True, env=env, cwd="/")
    assert r.returncode == 0 and Path(r.stdout.strip()) == install / "share/lar_sim/config"
