"""The clients' one adapter to rclpy's private wait set binding: it takes real messages with the
installed rclpy, and refuses (Probe: falls back to the executor) on a release it was not written against."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64

from muscle_ros.ros.runtime.polled import PolledGroup
from muscle_ros.clients import rclpy_private
from muscle_ros.clients.probe import READER_QOS, WRITER_QOS, Probe

pytestmark = [pytest.mark.ros]


def test_the_installed_rclpy_is_a_supported_release() -> None:
    found = rclpy_private.rclpy_version()
    assert rclpy_private.check_supported() == found
    assert tuple(int(p) for p in found.split(".")[:2]) in rclpy_private.SUPPORTED


@pytest.mark.parametrize("version", ["3.3.15", "8.0.0", "7.2.0", "garbage"])
def test_an_unsupported_version_is_refused_naming_both(version: str) -> None:
    with pytest.raises(rclpy_private.UnsupportedRclpy) as err:
        rclpy_private.check_supported(version)
    assert f"rclpy {version} is not supported" in str(err.value) and "7.1.x" in str(err.value)


def test_the_version_read_from_package_xml_without_a_distribution(monkeypatch: pytest.MonkeyPatch,
                                                                   tmp_path) -> None:
    """A ROS install (/opt/ros/jazzy) has no 'rclpy' Python distribution, only share/rclpy/package.xml."""
    import importlib.metadata

    def missing(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", missing)
    init = tmp_path / "lib" / "python3.12" / "site-packages" / "rclpy" / "__init__.py"
    init.parent.mkdir(parents=True)
    init.write_text("")
    monkeypatch.setattr(rclpy, "__file__", str(init))
    with pytest.raises(rclpy_private.UnsupportedRclpy, match="cannot tell the rclpy version"):
        rclpy_private.rclpy_version()
    xml = tmp_path / "share" / "rclpy" / "package.xml"
    xml.parent.mkdir(parents=True)
    xml.write_text('<?xml version="1.0"?>\n<package format="3">\n  <name>rclpy</name>\n'
                   "  <version>7.1.9</version>\n</package>\n")
    assert rclpy_private.rclpy_version() == "7.1.9"


def test_a_raw_taker_takes_real_messages(domain_id: int) -> None:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=[])
    node = Node("rclpy_private_test", context=ctx)
    got: list[bytes] = []
    sub = node.create_subscription(Float64, "/rclpy_private_test", lambda _m: None, READER_QOS, raw=True,
                                   callback_group=PolledGroup())
    pub = node.create_publisher(Float64, "/rclpy_private_test", WRITER_QOS)
    taker = rclpy_private.RawTaker(ctx, [(sub, got.append)]).start()
    try:
        end = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.01)
        for k in range(20):
            pub.publish(Float64(data=float(k)))
        while len(got) < 20 and time.monotonic() < end:
            time.sleep(0.01)
    finally:
        taker.stop()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert [deserialize_message(b, Float64).data for b in got] == [float(k) for k in range(20)]
    assert taker.error is None


def test_an_unsupported_rclpy_is_refused_by_the_taker_and_probe_falls_back(monkeypatch: pytest.MonkeyPatch,
                                                                           domain_id: int) -> None:
    monkeypatch.setattr(rclpy_private, "rclpy_version", lambda: "99.0.0")
    with pytest.raises(rclpy_private.UnsupportedRclpy, match=r"rclpy 99\.0\.0 is not supported"):
        rclpy_private.RawTaker(None, [])
    with pytest.warns(RuntimeWarning, match="receiving through the executor instead"):
        probe = Probe(domain_id, bases=("/rclpy_private_fallback",), listen=(), name="fallback_probe")
    try:
        assert probe.listener.fast is False
        # the executor delivers instead: the probe hears its own diagnostics publisher
        diag = probe.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        end = time.monotonic() + 10.0
        while probe.count("/diagnostics") == 0 and time.monotonic() < end:
            diag.publish(DiagnosticArray())
            time.sleep(0.05)
        assert probe.count("/diagnostics") > 0
    finally:
        probe.close()
