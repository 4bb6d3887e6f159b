"""muscle_ros.recording never imports rclpy (layers: model → recording → ros → cli); rclpy only lazily."""

from __future__ import annotations

import ast
import subprocess
import sys

from repo_paths import REPO

RECORDING = REPO / "muscle_ros" / "recording"


def test_no_module_level_rclpy_import():
    offenders = []
    for path in sorted(RECORDING.glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in tree.body:  # module level only (functions may import lazily)
            for sub in ast.walk(node) if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                                ast.ClassDef)) else ():
                names = ([a.name for a in sub.names] if isinstance(sub, ast.Import)
                         else [sub.module or ""] if isinstance(sub, ast.ImportFrom) else [])
                offenders += [f"{path.name}:{sub.lineno} {n}" for n in names
                              if n.split(".")[0] in ("rclpy", "rosidl_runtime_py", "rosbags", "mcap_ros2")]
    assert offenders == []


def test_importing_everything_loads_no_rclpy():
    code = ("import sys, muscle_ros.recording, muscle_ros.resim.single, muscle_ros.recording.recover;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosbags', 'mcap_ros2')];"
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_all_is_complete():
    import muscle_ros.recording as rec

    assert sorted(rec.__all__) == sorted(set(rec.__all__))
    for name in rec.__all__:
        assert hasattr(rec, name), name
