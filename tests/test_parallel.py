"""unigait.parallel: jobs in forked children come back in order, and a child's failure is raised
in the parent as the same SolveError; a job started early waits for the parent's message."""

import os

import pytest

from unigait.parallel import can_fork, sharing, solve_side_by_side, start_job
from unigait.solve import SolveError

needs_fork = pytest.mark.skipif(not can_fork(), reason="no fork or a single core")


@needs_fork
def test_the_parent_shares_the_cores_while_a_child_runs():
    """``sharing``: True while a started child runs (even before its result is collected), False
    once it has ended; True inside the child."""
    assert not sharing()
    job = start_job(lambda inbox: (inbox.get(), sharing())[1])
    assert sharing()
    job.send("go")
    proc = job._proc
    proc.join(30)
    assert not proc.is_alive() and not sharing()  # ended, not yet collected
    assert job.result() is True


def _pid_and(value):
    return lambda: (os.getpid(), value)


@needs_fork
def test_jobs_run_in_children_and_return_in_order():
    out = solve_side_by_side([_pid_and("a"), _pid_and("b"), _pid_and("c")])
    assert [v for _, v in out] == ["a", "b", "c"]
    pids = [pid for pid, _ in out]
    assert pids[0] == os.getpid()  # the first job runs in the parent
    assert len(set(pids)) == 3  # every other job in a process of its own


def test_serial_fallback_runs_in_the_parent():
    out = solve_side_by_side([_pid_and(1), _pid_and(2)], parallel=False)
    assert out == [(os.getpid(), 1), (os.getpid(), 2)]


@needs_fork
def test_a_childs_solve_error_is_raised_in_the_parent():
    worst = [{"name": "zmp in support polygon", "phase": "ds_flat", "t": 0.4, "violation": 0.003, "unit": "m"}]

    def fails():
        raise SolveError("Maximum_Iterations_Exceeded", worst, 1000)

    with pytest.raises(SolveError) as info:
        solve_side_by_side([_pid_and(0), fails])
    assert info.value.status == "Maximum_Iterations_Exceeded"
    assert info.value.iterations == 1000
    assert info.value.worst == worst


@needs_fork
def test_a_childs_other_error_names_its_traceback():
    def breaks():
        raise ValueError("bad foothold")

    with pytest.raises(RuntimeError, match="bad foothold"):
        solve_side_by_side([_pid_and(0), breaks])


def _echo(inbox):
    """A job: its pid before it waits, then the parent's message and its own pid."""
    before = os.getpid()
    return before, inbox.get(), os.getpid()


@needs_fork
def test_a_started_job_runs_in_a_child_and_gets_the_parents_message():
    job = start_job(_echo)
    job.send({"x": [1.0, 2.0]})
    before, msg, after = job.result()
    assert msg == {"x": [1.0, 2.0]}
    assert before == after != os.getpid()


def test_a_started_job_without_a_child_runs_when_collected():
    ran = []
    job = start_job(lambda inbox: ran.append(inbox.get()) or "done", parallel=False)
    job.send(7)
    assert ran == []  # nothing ran yet: the job runs, whole, in result()
    assert job.result() == "done" and ran == [7]


@needs_fork
def test_a_started_jobs_error_is_raised_and_a_cancelled_job_ends():
    def fails(inbox):
        inbox.get()
        raise SolveError("Infeasible_Problem_Detected", [], 3)

    job = start_job(fails)
    job.send(None)
    with pytest.raises(SolveError, match="Infeasible_Problem_Detected"):
        job.result()
    waiting = start_job(_echo)
    waiting.cancel()  # the parent failed before sending: the child must not hang
    assert not waiting._proc.is_alive() and waiting._proc.exitcode == 0


@needs_fork
def test_a_job_cancelled_after_its_message_is_terminated():
    import time

    def slow(inbox):
        inbox.get()
        time.sleep(30)

    job = start_job(slow)
    job.send(1)
    t0 = time.perf_counter()
    job.cancel()
    assert time.perf_counter() - t0 < 5 and not job._proc.is_alive()
