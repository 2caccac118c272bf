"""CPU time per process from /proc, against the processes' own accounts."""

import os
import subprocess
import sys
import time

import pytest

from l2f_sim.process_cpu import CpuSampler, process_cpu_s

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")

BURN = "import time\nt = time.process_time()\nwhile time.process_time() - t < {s}: pass\n"


def _spin(seconds: float) -> None:
    t = time.process_time()
    while time.process_time() - t < seconds:
        pass


def test_a_process_cpu_time_is_what_it_spent():
    before, own = process_cpu_s(os.getpid()), time.process_time()
    _spin(0.3)
    spent, own = process_cpu_s(os.getpid()) - before, time.process_time() - own
    assert spent == pytest.approx(own, abs=0.05)  # clock ticks of 10 ms


def test_a_finished_process_has_no_cpu_time_to_read():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert process_cpu_s(child.pid) is None


def test_the_sampler_gives_a_window_s_cpu_and_holds_an_exited_process_last_sample():
    # The child burns 0.6 s of CPU, sleeps 0.5 s and exits.
    code = BURN.format(s=0.6) + "time.sleep(0.5)\n"
    child = subprocess.Popen([sys.executable, "-c", code])
    sampler = CpuSampler({"child": child.pid, "me": os.getpid()}, period_s=0.02)
    t0 = time.monotonic()
    while child.poll() is None:
        sampler.sample()
        time.sleep(0.005)
    sampler.sample(force=True)
    t1 = time.monotonic()
    time.sleep(0.1)
    sampler.sample()
    t2 = time.monotonic()
    cpu = sampler.between(t0, t2)
    # Python's start-up before the loop counts too (tens of ms).
    assert 0.55 <= cpu["child"] <= 0.85
    assert cpu["me"] < 0.3 * (t2 - t0)  # this loop mostly sleeps
    after = sampler.between(t1, t2)
    assert after["child"] == 0.0  # gone: its last sample
    assert sampler.between(t2, t1) == {}


def test_the_sampler_refuses_a_non_positive_period():
    with pytest.raises(ValueError, match="period_s must be > 0"):
        CpuSampler({}, period_s=0.0)
