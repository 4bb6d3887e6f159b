"""The model and recording layers never import rclpy."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["muscle_ros.model", "muscle_ros.model.ide", "muscle_ros.bench.model",
                                    "muscle_ros.plots", "muscle_ros.cli.model_cmds", "muscle_ros.analysis",
                                    "muscle_ros.cli.analysis_cmds", "muscle_ros.resim", "muscle_ros.analysis.fit",
                                    "muscle_ros.cli.fit_cmds", "muscle_ros.signals"])
def test_no_rclpy(module: str) -> None:
    code = (f"import sys, {module}; from muscle_ros.model import form, make_stepper; "
            "make_stepper(form('M2_I_A1'), 'ide').step(1.0, 0.5); "
            "print('rclpy' in sys.modules, any(m.startswith('rclpy') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"], out.stdout + out.stderr


OUTSIDE = ("demo", "bench", "clients")


def test_the_product_never_imports_the_demo_bench_or_clients() -> None:
    """demo/, bench/ and clients/ (probes, process harness) may import the product; model/, recording/,
    resim/ and ros/ never import them (relative or absolute, at any depth)."""
    import ast
    from pathlib import Path

    import muscle_ros

    root = Path(muscle_ros.__file__).parent
    offenders = []
    for layer in ("model", "recording", "resim", "ros"):
        for path in sorted((root / layer).glob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ImportFrom):
                    mod = "." * node.level + (node.module or "")
                    relative = node.level >= 2 and mod.lstrip(".").split(".")[0] in OUTSIDE
                    if relative or mod.split(".")[:2] in ([["muscle_ros", o] for o in OUTSIDE]):
                        offenders.append(f"{layer}/{path.name}:{node.lineno} {mod}")
                elif isinstance(node, ast.Import):
                    offenders += [f"{layer}/{path.name}:{node.lineno} {a.name}" for a in node.names
                                  if a.name.split(".")[:2] in [["muscle_ros", o] for o in OUTSIDE]]
    assert offenders == []
