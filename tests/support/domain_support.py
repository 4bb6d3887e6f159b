"""The ROS_DOMAIN_IDs the tests hand out (no tests here): the conftest's fixtures take them
from a ``DomainAllocator``."""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

# ROS_DOMAIN_IDs handed to tests.  ROS 2 allows 0..232 (Fast DDS: UDP port 7400 + 250 * id + ...
# must stay below 65536); on Linux only 0..101 keep every port below the ephemeral range
# (32768+), see the ROS 2 "The ROS_DOMAIN_ID" concept page.  0 is the default and the low
# ids are what a developer sets by hand, so the tests use 20..101.
DOMAIN_IDS = range(20, 102)
_LOCKS = Path(tempfile.gettempdir()) / "muscle_ros_test_domains"


class DomainAllocator:
    """Hands out domain ids no other test of this session and no concurrently running test session
    (on this machine, through this allocator) holds: an id is held by an exclusive ``flock`` on
    ``<tmp>/muscle_ros_test_domains/<id>.lock`` until released (or the process ends).  Ids are
    taken in sequence from a start derived from the pid, so a session does not reuse an id until
    it has gone once round the whole range."""

    def __init__(self, ids: range = DOMAIN_IDS, lock_dir: Path = _LOCKS) -> None:
        self.ids = ids
        self.lock_dir = lock_dir
        self._next = os.getpid() % len(ids)
        self._held: dict[int, int] = {}        # id -> lock file descriptor

    def acquire(self) -> int:
        self.lock_dir.mkdir(parents=True, exist_ok=True)
        for _ in range(len(self.ids)):
            domain = self.ids[self._next]
            self._next = (self._next + 1) % len(self.ids)
            if domain in self._held:
                continue
            fd = os.open(self.lock_dir / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self._held[domain] = fd
            return domain
        raise RuntimeError(f"every test ROS_DOMAIN_ID in {self.ids.start}..{self.ids.stop - 1} is in use")

    def release(self, domain: int) -> None:
        fd = self._held.pop(domain, None)
        if fd is not None:
            os.close(fd)                # closing the descriptor drops the flock

    def release_all(self) -> None:
        for domain in list(self._held):
            self.release(domain)
