"""rocky7/threads.py: one pool a name, grown on demand, and a forked child (a batch worker) that can still
use it (a child inherits none of its parent's threads: an inherited pool would take jobs and never run them)."""

from __future__ import annotations

import os
import sys

import pytest

from rocky7.threads import pool


def test_one_pool_a_name_grown_when_more_threads_are_asked_for() -> None:
    a = pool("test-a")
    assert pool("test-a") is a and pool("test-a", 1) is a
    b = pool("test-a", 3)
    assert b is not a and pool("test-a", 2) is b
    assert sorted(f.result(timeout=10) for f in [b.submit(pow, 2, k) for k in range(4)]) == [1, 2, 4, 8]
    assert pool("test-b") is not b


@pytest.mark.skipif(not hasattr(os, "fork") or sys.platform == "darwin", reason="needs os.fork")
def test_a_forked_child_runs_jobs_on_its_own_pool() -> None:
    parent = pool("test-fork")
    assert parent.submit(abs, -3).result(timeout=10) == 3  # the parent's pool has a live, idle thread
    pid = os.fork()
    if pid == 0:  # the child: the job must run (with the parent's pool it would wait for ever)
        ok = False
        try:
            child = pool("test-fork")
            ok = child is not parent and child.submit(abs, -4).result(timeout=10) == 4
        finally:
            os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert pool("test-fork") is parent  # the parent keeps its own
