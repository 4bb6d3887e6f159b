"""Print a requirements file pinning every dependency (and the test extra) to its floor.

``name>=X[,<Y]`` becomes ``name==X``; a requirement without a floor is an error (CI must know
which version it tests).  Used by the minimum-versions job in .ci/run.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

_REQ = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^\]]*\])?\s*(.*?)\s*(#.*)?$")


def floor_pins(pyproject: Path, extras: tuple[str, ...] = ("test",)) -> list[str]:
    project = tomllib.loads(pyproject.read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    pins = []
    for req in reqs:
        m = _REQ.match(req)
        if not m:
            raise SystemExit(f"cannot parse requirement {req!r}")
        name, spec = m.group(1), m.group(3)
        floor = [s.strip()[2:].strip() for s in spec.split(",") if s.strip().startswith(">=")]
        if len(floor) != 1:
            raise SystemExit(f"{name}: no single '>=' floor in {req!r}")
        pins.append(f"{name}=={floor[0]}")
    return pins


if __name__ == "__main__":
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent
    print("\n".join(floor_pins(root / "pyproject.toml")))
