"""A second, independent reader in another language: tests/js/check_bag.mjs opens a bag
recorded by a live node with the parsing stack Foxglove itself uses (@mcap/core,
@mcap/support, @foxglove/rosmsg parse(text, {ros2: true}), @foxglove/rosmsg2-serialization
MessageReader), decodes every message and checks counts and JointState array lengths.
rosbags (AnyReader) and mcap-ros2-support read the same bag and must agree on every count.

The npm packages are installed (pinned by tests/js/package-lock.json) by tests/js/install.sh
into a cache folder — by .ci/run, or here on first use.  Skipped only when node/npm are absent.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from repo_paths import JS, REPO

pytestmark = pytest.mark.skipif(
    shutil.which("node") is None or shutil.which("npm") is None,
    reason="node and npm are not installed: the Foxglove-stack bag check (tests/js/check_bag.mjs) "
           "needs Node.js >= 18 with npm (apt install nodejs npm)")

@pytest.fixture(scope="module")
def checker(tmp_path_factory) -> Path:
    cache = Path(os.environ.get("MUSCLE_ROS_JS_CACHE", REPO / ".cache" / "js"))
    r = subprocess.run(["bash", str(JS / "install.sh"), str(cache)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"npm install of the Foxglove stack failed:\n{r.stdout}\n{r.stderr}"
    # ESM resolves packages from the script's own folder: run a copy beside the cache's node_modules
    run_dir = tmp_path_factory.mktemp("js")
    shutil.copy(JS / "check_bag.mjs", run_dir / "check_bag.mjs")
    (run_dir / "node_modules").symlink_to(cache / "node_modules", target_is_directory=True)
    return run_dir / "check_bag.mjs"


def check(script: Path, bag: Path) -> tuple[int, dict]:
    r = subprocess.run(["node", str(script), str(bag)], capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 1), r.stderr
    return r.returncode, json.loads(r.stdout)


def test_checker_rejects_the_old_schema_spelling(checker, tmp_path):
    """The check can fail: `MSG: std_msgs/msg/Header` (our earlier text) is what Foxglove rejects."""
    from mcap.writer import Writer

    from muscle_ros.recording import definition_text
    from recording_support import joint_state_cdr

    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        for name, text in (("new", definition_text("sensor_msgs/msg/JointState")),
                           ("old", definition_text("sensor_msgs/msg/JointState").replace(
                               "MSG: std_msgs/Header", "MSG: std_msgs/msg/Header").replace(
                               "MSG: builtin_interfaces/Time", "MSG: builtin_interfaces/msg/Time"))):
            sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", text.encode())
            cid = w.register_channel(f"/{name}", "cdr", sid)
            w.add_message(cid, 1, joint_state_cdr(3), 1)
        w.finish()
    rc, out = check(checker, path)
    assert rc == 1 and not out["ok"]
    assert out["topics"]["/new"]["schema_ok"] and out["topics"]["/new"]["decoded"] == 1
    assert not out["topics"]["/old"]["schema_ok"]
    assert "Expected 1 top level type definition for 'std_msgs/Header' but found 0" in out["topics"]["/old"]["error"]


@pytest.mark.slow
def test_live_bag_opens_in_three_independent_readers(checker, ros, tmp_path):
    from mcap_ros2.reader import read_ros2_messages

    from recording_support import read_all_rosbags, record_live_node

    bag = tmp_path / "live"
    record_live_node(ros, bag, "/fox", [(("external_force", 1.0 + 0.1 * k), ("activation", 0.3)) for k in range(40)],
                     params=("-p", "form:=M2_II_B2"), name="fox_probe", timeout=90.0)

    code, out = check(checker, bag)
    assert code == 0 and out["ok"], out["problems"]
    from muscle_ros.ros.contract import load_contract

    recorded = len(load_contract().for_node(joint_space=False).topics)   # every topic the node has, in one bag
    assert out["profile"] == "ros2" and out["schemas_parsed"] == out["channels"] == recorded == 12
    assert out["decoded"] == out["messages"] == out["summary_messages"]
    assert out["rosbag2_metadata"] == {"present": True, "bare": True, "version": 9, "keys": ["serialized_metadata"]}
    topics = out["topics"]
    n = 3   # M2_II_B2: points x0..x2
    assert topics["/fox/surface_points"]["joint_state"] == {"names_min": n, "names_max": n,
                                                            "array_length_mismatches": 0}
    assert topics["/fox/applied_input"]["joint_state"]["names_min"] == 6
    assert topics["/fox/lengths"]["joint_state"] == {"names_min": 3, "names_max": 3, "array_length_mismatches": 0}
    assert all(t["trailing_bytes"] == 0 and t["decode_errors"] == 0 for t in topics.values())
    assert topics["/fox/external_force"]["decoded"] >= 35 and topics["/diagnostics"]["decoded"] >= 1

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    foxglove = {k: t["decoded"] for k, t in topics.items()}
    rosbags: dict[str, int] = {}
    for topic, _, _ in read_all_rosbags(bag):
        rosbags[topic] = rosbags.get(topic, 0) + 1
    mcap_ros2: dict[str, int] = {}
    for m in read_ros2_messages(str(bag / "live_0.mcap")):
        mcap_ros2[m.channel.topic] = mcap_ros2.get(m.channel.topic, 0) + 1
    nonzero = {k: v for k, v in listed.items() if v}
    assert foxglove == listed and rosbags == nonzero and mcap_ros2 == nonzero
