"""A path that is neither a bag nor a form file is named as such by compare, replay and recover."""

from __future__ import annotations

import pytest

from muscle_ros.cli import main


@pytest.mark.parametrize("target", ["/path/that/does/not/exist", "no_such_chain.yaml", "M9_I_A1"])
def test_compare_names_a_target_that_is_neither_bag_nor_form(capsys, target):
    assert main(["compare", target]) == 2
    err = capsys.readouterr().err
    assert f"no bag and no form named '{target}' exists" in err
    assert "unknown form" not in err
    assert "bag directory or .mcap file" in err and "M1_I_A1" in err


def test_compare_names_the_missing_one_among_several(capsys):
    assert main(["compare", "M1_I_A1", "/no/such/bag"]) == 2
    assert "no bag and no form named '/no/such/bag' exists" in capsys.readouterr().err


def test_compare_of_a_missing_mcap_file_says_the_bag_does_not_exist(capsys, tmp_path):
    missing = tmp_path / "gone.mcap"
    assert main(["compare", str(missing)]) == 2
    assert f"bag {missing} does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("cmd", ["replay", "recover"])
def test_replay_and_recover_name_a_missing_path(capsys, tmp_path, cmd):
    missing = tmp_path / "no_bag_here"
    assert main([cmd, str(missing)]) == 2
    assert f"bag {missing} does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("cmd", ["replay", "recover"])
def test_replay_and_recover_name_a_directory_that_is_not_a_bag(capsys, tmp_path, cmd):
    assert main([cmd, str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path}: no metadata.yaml, no {tmp_path.name}_<n>.mcap files and 0 other .mcap files" in err
