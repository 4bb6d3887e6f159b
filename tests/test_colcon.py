"""`colcon build` installs muscle_ros as a real ament_python package."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.slow]


def _colcon() -> str:
    exe = shutil.which("colcon") or str(Path(sys.executable).parent / "colcon")
    if not Path(exe).exists():
        pytest.skip("colcon not installed (pip install colcon-common-extensions)")
    return exe


def test_package_xml_is_format_3_ament_python():
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "muscle_ros"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "std_srvs", "geometry_msgs", "sensor_msgs", "diagnostic_msgs"} <= deps
    assert (ROOT / "resource" / "muscle_ros").is_file()


def test_colcon_build_installs_the_ament_layout(tmp_path):
    exe = _colcon()
    import setuptools

    major = int(setuptools.__version__.split(".")[0])
    # colcon runs setup.py with this environment's setuptools: pyproject's PEP 639 license
    # string needs >= 77 (checked working with 79 and 84).
    assert major >= 77, f"colcon build needs setuptools>=77 here (found {setuptools.__version__})"
    # build from a copy of the source tree, so the working tree gets no build products
    src = tmp_path / "src" / "muscle_ros"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "install", "log", "*.egg-info", "__pycache__", ".pytest_cache", "out"))
    proc = subprocess.run([exe, "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(tmp_path / "src"),
                           "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    prefix = tmp_path / "install" / "muscle_ros"
    share = prefix / "share" / "muscle_ros"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "muscle_ros").is_file()
    assert (share / "package.xml").read_text() == (ROOT / "package.xml").read_text()
    assert (share / "launch" / "muscles.launch.py").is_file()
    assert (share / "config" / "arm_muscles.yaml").is_file() and (share / "config" / "forms.yaml").is_file()
    assert (share / "msgs_spec" / "topics.yaml").read_text() == (ROOT / "msgs_spec" / "topics.yaml").read_text()
    exes = sorted(p.name for p in (prefix / "lib" / "muscle_ros").iterdir())
    assert "muscle-ros" in exes, exes                 # `ros2 run muscle_ros muscle-ros node ...`
    site = next((prefix / "lib").glob("python3*/site-packages"))
    assert (site / "muscle_ros" / "ros" / "nodes" / "single_node.py").is_file()    # the subpackages too
    assert (site / "muscle_ros" / "model" / "chain.py").is_file()
    # the installed executable runs (imports resolve to the installed package)
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, str(prefix / "lib" / "muscle_ros" / "muscle-ros"), "--help"],
                         capture_output=True, text=True, timeout=60, env={**env, "HOME": str(tmp_path)})
    assert run.returncode == 0 and "launch" in run.stdout, run.stdout + run.stderr
    # ... and finds its data (forms, scenarios) in share/muscle_ros, away from the source tree
    for args in (["forms"], ["simulate", "M2_I_A1", "--scenario", "step"]):
        run = subprocess.run([sys.executable, str(prefix / "lib" / "muscle_ros" / "muscle-ros"), *args],
                             capture_output=True, text=True, timeout=120, cwd=tmp_path,
                             env={**env, "HOME": str(tmp_path)})
        assert run.returncode == 0, run.stdout + run.stderr
    assert "M3_II_C3" in subprocess.run(
        [sys.executable, "-c",
         "import muscle_ros, muscle_ros.model as m; print(muscle_ros.CONFIG_DIR, m.form_names())"],
        capture_output=True, text=True, env=env, cwd=tmp_path).stdout
    assert (prefix / "lib" / "muscle_ros" / "muscle_node").is_file()     # `ros2 run muscle_ros muscle_node`
    assert (prefix / "lib" / "muscle_ros" / "muscle_group").is_file()    # `ros2 run muscle_ros muscle_group`
