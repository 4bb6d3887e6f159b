"""bench-node's argument checks: a bad combination is refused (exit 2, named) before any process starts.
(`muscle-ros bench`'s own output is covered by tests/cli/test_model_cmds.py; the tasks' listing by
tests/cli/test_tasks.py.)"""

from __future__ import annotations

import pytest

from muscle_ros.cli import main


@pytest.mark.parametrize("argv", [["--group", "1", "--shards", "2"], ["--shards", "2"],
                                  ["--group", "8,1", "--shards", "2"]])
def test_bench_node_refuses_more_shards_than_muscles_before_starting_anything(capsys, argv):
    assert main(["bench-node", *argv]) == 2
    assert "--shards 2 needs --group sizes of at least 2 muscles" in capsys.readouterr().err
