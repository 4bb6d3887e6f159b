"""The model and recording layers never import rclpy."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["muscle_ros.model", "muscle_ros.model.ide", "muscle_ros.model.benchmark",
                                    "muscle_ros.plots", "muscle_ros.cli.model_cmds", "muscle_ros.analysis",
                                    "muscle_ros.cli.analysis_cmds"])
def test_no_rclpy(module: str) -> None:
    code = (f"import sys, {module}; from muscle_ros.model import form, make_stepper; "
            "make_stepper(form('M2_I_A1'), 'ide').step(1.0, 0.5); "
            "print('rclpy' in sys.modules, any(m.startswith('rclpy') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"], out.stdout + out.stderr
