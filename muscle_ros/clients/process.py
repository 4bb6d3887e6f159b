"""A node (or launch) subprocess that the demo, the benchmarks and the tests start and always end."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterable
from typing import Any

__all__ = ["NodeProcess", "STACKS_ON_SIGUSR1", "check_domain"]


def check_domain(domain_id: int) -> None:
    """Fast DDS ends the whole process (exit code 1) on a domain id over 232: raise ValueError instead."""
    from ..ros.runtime.runner import domain_id_error

    error = domain_id_error({"ROS_DOMAIN_ID": str(domain_id)})
    if error:
        raise ValueError(error)


#: the entry points that print their threads' stacks on SIGUSR1 (muscle_ros.entry)
STACKS_ON_SIGUSR1 = ("muscle_ros.node", "muscle_ros.group")


class NodeProcess:
    """``python -m <module> [extra_args] [--ros-args ros_args]`` in ``domain_id``; stop() always ends it.

    Its output goes to ``log_path`` (appended to with ``append_log``) or a temporary file, never
    a pipe (a chatty node must never block on a full pipe); ``output`` holds it after ``stop``.
    """

    def __init__(self, domain_id: int, ros_args: Iterable[str] = (), *, env: dict[str, str] | None = None,
                 log_path: str | os.PathLike[str] | None = None, preexec_fn: Any = None,
                 module: str = "muscle_ros.node", extra_args: Iterable[str] = (), append_log: bool = False) -> None:
        check_domain(domain_id)
        self.env = {**os.environ, **(env or {}), "ROS_DOMAIN_ID": str(domain_id), "PYTHONUNBUFFERED": "1"}
        argv = [sys.executable, "-m", module, *extra_args]
        ros = list(ros_args)
        if ros:
            argv += ["--ros-args", *ros]
        self.argv = argv
        self._stacks = module in STACKS_ON_SIGUSR1
        self._log: Any = (open(log_path, "a+" if append_log else "w+") if log_path is not None
                          else tempfile.TemporaryFile("w+"))
        self._log_start = self._log.tell()
        self.proc = subprocess.Popen(argv, env=self.env, text=True, preexec_fn=preexec_fn,
                                     stdout=self._log, stderr=subprocess.STDOUT)
        self.pid = self.proc.pid
        self.output = ""
        self.killed = False        # stop() had to SIGKILL it

    def stop(self, sig: int | None = None, timeout: float = 10.0) -> int:
        """Signal it (SIGINT unless ``sig``), wait up to ``timeout`` s, then kill it (a node of
        STACKS_ON_SIGUSR1 first gets SIGUSR1 and prints its threads' stacks); its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig if sig is not None else signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            if self._stacks:       # a node that ignores its stop: its threads' stacks into its output first
                self.proc.send_signal(signal.SIGUSR1)
                try:
                    self.proc.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    pass
            self.proc.kill()
            self.proc.wait()
            self.killed = True
        if self._log is not None:
            self._log.seek(self._log_start)
            self.output = self._log.read()
            self._log.close()
            self._log = None
        return int(self.proc.returncode)

    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.proc.returncode
