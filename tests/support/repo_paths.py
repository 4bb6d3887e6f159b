"""Where things are, for the tests wherever they sit in tests/ (no tests here): the repository,
tests/, this support folder, and the helper programs and packages of tests/hosts and tests/js."""

from __future__ import annotations

from pathlib import Path

SUPPORT = Path(__file__).resolve().parent
TESTS = SUPPORT.parent
REPO = TESTS.parent
HOSTS = TESTS / "hosts"          # the programs run on the other "host" (network namespace)
JS = TESTS / "js"                # the Foxglove-stack bag reader (Node.js)
