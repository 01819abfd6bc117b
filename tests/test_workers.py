"""seepp.core.workers: a map over forked processes keeps the order and the results, and stops at once."""

import os
import signal
import subprocess
import sys
import time

from seepp.core.workers import map_forked
from tests.conftest import children, outlived


def test_a_forked_map_returns_each_result_in_order_from_other_processes():
    here = os.getpid()
    ticks = []
    results = map_forked(lambda i: (i * i, os.getpid()), 7, workers=2, advance=lambda n=1: ticks.append(n))
    assert [square for square, _ in results] == [i * i for i in range(7)]
    assert here not in {pid for _, pid in results}  # a closure, run where it was forked to
    assert len(ticks) == 7


def test_one_worker_runs_here():
    assert map_forked(lambda i: os.getpid(), 3, workers=1) == [os.getpid()] * 3


def test_a_forked_map_stopped_by_sigterm_kills_its_workers_and_runs_no_queued_item(tmp_path):
    """SIGTERM (what a stage gets when DVC dies) while 2 workers sleep through 40 two-second items: the map
    exits at once with its workers (a pool's own exit would run the ~38 items still queued, a minute on)."""
    script = ("import sys, time; from pathlib import Path; from seepp.core.errors import sigterm_raises_exit\n"
              "from seepp.core.workers import map_forked\n"
              "def task(i):\n    Path(sys.argv[1], str(i)).touch(); time.sleep(2)\n"
              "with sigterm_raises_exit():\n    map_forked(task, 40, workers=2)\n")
    process = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)])
    deadline = time.time() + 60
    while not list(tmp_path.iterdir()) and time.time() < deadline:
        time.sleep(0.05)
    workers = children(process.pid)
    assert len(workers) == 2
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=15) == 128 + signal.SIGTERM
    assert not outlived(workers), "a worker outlived the map"
    assert len(list(tmp_path.iterdir())) <= 4  # the items under way when the signal came, none queued after


def test_a_sigterm_while_the_map_waits_is_raised_in_seepps_code_never_inside_the_pools_locks(tmp_path):
    """The hang in docs/faults.md: a SystemExit raised inside concurrent.futures' lock code left a lock held, and
    the stage never exited. Here a worker sends its parent SIGTERM while the parent waits on the pool: the
    handler must run in seepp/core/workers.py (held, then delivered), not in threading's or the pool's code."""
    script = ("import os, signal, sys, time\n"
              "from seepp.core.workers import map_forked\n"
              "parent = os.getpid()\n"
              "def stop(signum, frame):\n"
              "    if os.getpid() == parent:  # a worker forked with this handler may get one too\n"
              "        with open(sys.argv[1], 'w') as out:\n            out.write(frame.f_code.co_filename)\n"
              "    raise SystemExit(143)\n"
              "signal.signal(signal.SIGTERM, stop)\n"
              "def task(i):\n    time.sleep(0.5)\n    if i == 0: os.kill(os.getppid(), signal.SIGTERM)\n    time.sleep(2)\n"
              "map_forked(task, 6, workers=2)\n")
    where = tmp_path / "where"
    process = subprocess.run([sys.executable, "-c", script, str(where)], timeout=60)
    assert process.returncode == 143
    assert where.read_text().endswith(os.path.join("seepp", "core", "workers.py"))
