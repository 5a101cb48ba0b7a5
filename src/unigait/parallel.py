"""Run independent jobs side by side: each extra job in a forked child process.

A walk's start and stop gaits depend only on the cyclic step's solution, so they can be solved at
the same time on a machine with two cores; the verifier's per-sample pass over a long plan is
split the same way.  The jobs' inputs are built in the parent before the fork (a child inherits
them and needs no rebuild); a child sends back only numbers (x, multipliers, statistics, arrays)
or the reason it failed, and the parent re-raises that as the same ``UnigaitError`` (e.g. a
``SolveError``).  Where ``fork`` does not exist (Windows, and macOS by default) or there is one
core, the jobs run one after another.  (No CasADi here: the verifier uses this module.)
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from unigait.errors import UnigaitError


@functools.cache
def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system has one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


#: the child processes this process started (``Job``), while they may still run
_running: list = []
#: True in a child process of ``Job``
_in_child = False


def sharing() -> bool:
    """True while this process shares the cores with side-by-side jobs: it is one of them, or
    some it started still run.  A solve then gets one core (``unigait.assembly.batch``)."""
    if _in_child:
        return True
    _running[:] = [p for p in _running if p.is_alive()]
    return bool(_running)


def can_fork() -> bool:
    """True where problems can be solved side by side (fork exists and there are >= 2 cores)."""
    return "fork" in multiprocessing.get_all_start_methods() and available_cores() >= 2


def _child(job: Callable[[], Any], conn) -> None:
    """Send ("ok", result) or ("raise", exception): a UnigaitError as it is (a SolveError pickles
    by its fields), anything else as a RuntimeError carrying the child's traceback."""
    global _in_child
    _in_child = True
    try:
        msg = ("ok", job())
    except UnigaitError as exc:
        msg = ("raise", exc)
    except BaseException:
        msg = ("raise", RuntimeError(f"a solve in a child process failed:\n{traceback.format_exc()}"))
    conn.send(msg)
    conn.close()


def solve_side_by_side(jobs: Sequence[Callable[[], Any]], *, parallel: bool | None = None) -> list[Any]:
    """Run every ``jobs[i]()`` (e.g. a solve returning a ``SolveResult``; any picklable result)
    and return their results in order: jobs[1:] in forked children while the parent runs
    jobs[0], when ``parallel`` (default: ``can_fork()``); else one after another.  A failed job
    raises its ``UnigaitError`` (or a RuntimeError with the child's traceback) after every job
    has finished."""
    if parallel is None:
        parallel = can_fork()
    if not parallel or len(jobs) < 2:
        return [job() for job in jobs]
    children = [Job(lambda _inbox, job=job: job(), True) for job in jobs[1:]]
    try:
        msgs = [("ok", jobs[0]())]
    except BaseException as exc:  # still collect the children, then raise
        msgs = [("raise", exc)]
    msgs += [child.collect() for child in children]
    for kind, value in msgs:
        if kind == "raise":
            raise value
    return [value for _, value in msgs]


class Inbox:
    """Where a job started by ``start_job`` waits for the parent's one message (``get``)."""

    def __init__(self, conn=None):
        self._conn, self._msg, self._has = conn, None, False

    def get(self) -> Any:
        """The parent's message (blocks until it is sent); ``JobCancelled`` if the parent cancelled."""
        if self._conn is not None:
            self._msg, self._has, self._conn = self._conn.recv(), True, None
        if not self._has:
            raise RuntimeError("the parent has not sent the job's message")
        if isinstance(self._msg, _Cancel):
            raise JobCancelled()
        return self._msg


class JobCancelled(Exception):
    """Raised in a job whose parent cancelled it instead of sending its message."""


class _Cancel:
    pass


class Job:
    """A job running beside the parent from now: ``start_job``."""

    def __init__(self, job: Callable[[Inbox], Any], parallel: bool):
        self._job, self._proc = job, None
        if not parallel:
            self._inbox = Inbox()
            return
        ctx = multiprocessing.get_context("fork")
        to_child, self._send = ctx.Pipe(duplex=False)
        self._recv, back = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=lambda: _child(lambda: job(Inbox(to_child)), back), daemon=True)
        self._proc.start()
        _running.append(self._proc)
        to_child.close()
        back.close()

    def send(self, msg: Any) -> None:
        """The message the job's ``inbox.get()`` returns (picklable; once)."""
        if self._proc is None:
            self._inbox._msg, self._inbox._has = msg, True
        else:
            self._send.send(msg)
            self._send.close()

    def collect(self) -> tuple[str, Any]:
        """("ok", the child's result) or ("raise", its exception), once the child has ended."""
        try:
            msg = self._recv.recv()
        except EOFError:
            msg = ("raise", RuntimeError(f"the child process (pid {self._proc.pid}) ended without a result"))
        self._proc.join()
        return msg

    def result(self) -> Any:
        """The job's return value (after ``send``); its UnigaitError (or a RuntimeError with the
        child's traceback) re-raised here.  Without a child the job runs now, in this process."""
        if self._proc is None:
            return self._job(self._inbox)
        kind, value = self.collect()
        if kind == "raise":
            raise value
        return value

    def cancel(self) -> None:
        """End the job (the parent failed): before its message it raises JobCancelled in the
        child; after it, the child is terminated."""
        if self._proc is None:
            return
        if self._send.closed:  # the message went: the job is working on it
            self._proc.terminate()
        else:
            self._send.send(_Cancel())
            self._send.close()
        self._proc.join()


def start_job(job: Callable[[Inbox], Any], *, parallel: bool | None = None) -> Job:
    """Start ``job(inbox)`` in a forked child now (default where ``can_fork()``), so its first part
    runs while the parent works; it may wait for one message from the parent (``inbox.get()``,
    sent by ``Job.send``).  ``Job.result()`` collects what it returns.  Without a child the job
    runs, whole, when ``result()`` is called (after ``send``): the same result, one after another."""
    return Job(job, can_fork() if parallel is None else parallel)
