"""The conftest's ROS_DOMAIN_ID allocator (support/domain_support.py): distinct ids within a
session and across sessions running at once (each session its own process, sharing only the lock
folder)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from domain_support import DOMAIN_IDS, DomainAllocator
from repo_paths import SUPPORT


def test_ids_in_the_safe_range_and_distinct_within_a_session(tmp_path):
    a = DomainAllocator(lock_dir=tmp_path)
    got = [a.acquire() for _ in range(len(DOMAIN_IDS))]
    assert sorted(got) == list(DOMAIN_IDS) and min(got) >= 1 and max(got) <= 101
    with pytest.raises(RuntimeError, match="in use"):       # none handed out twice
        a.acquire()
    a.release(got[5])
    assert a.acquire() == got[5]           # a released id is free again
    a.release_all()


def test_a_released_id_is_not_reused_before_the_others(tmp_path):
    a = DomainAllocator(lock_dir=tmp_path)
    first = a.acquire()
    a.release(first)
    assert a.acquire() != first            # sequential: round the whole range first
    a.release_all()


def test_two_sessions_at_once_never_share_an_id(tmp_path):
    """Another process (another pytest session) holding ids: this one gets none of them, and
    gets them once that process has ended (the flocks go with it)."""
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(SUPPORT)!r})
        from pathlib import Path
        from domain_support import DomainAllocator
        a = DomainAllocator(lock_dir=Path({str(tmp_path)!r}))
        print(" ".join(str(a.acquire()) for _ in range(40)), flush=True)
        sys.stdin.read()                   # hold them until told
    """)
    other = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout is not None
        theirs = {int(x) for x in other.stdout.readline().split()}
        assert len(theirs) == 40
        mine = DomainAllocator(lock_dir=tmp_path)
        got = {mine.acquire() for _ in range(len(DOMAIN_IDS) - 40)}
        assert not got & theirs and len(got) == len(DOMAIN_IDS) - 40
        mine.release_all()
    finally:
        other.communicate("", timeout=30)
    again = DomainAllocator(lock_dir=tmp_path)
    assert {again.acquire() for _ in range(len(DOMAIN_IDS))} == set(DOMAIN_IDS)
    again.release_all()
