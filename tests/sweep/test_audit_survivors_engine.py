"""Survivors of the issue-18 blind mutation audit: the sweep engine's resource checks.

Truth: this machine's memory read from /proc/meminfo (not the engine's sysconf query) and the
documented rule (a worker is ~WORKER_RSS_MIB MiB; at most MEMORY_FRACTION of the memory).
"""
import math
import os

import pytest

from mjslew.errors import ScenarioError
from mjslew.sweep import engine


def _meminfo_mib():
    with open("/proc/meminfo") as f:
        for ln in f:
            if ln.startswith("MemTotal:"):
                return int(ln.split()[1]) / 1024.0
    pytest.skip("no MemTotal in /proc/meminfo")


@pytest.mark.skipif(not os.path.exists("/proc/meminfo"), reason="Linux /proc/meminfo")
def test_worker_count_refused_just_over_the_memory_rule_and_accepted_under_it(capsys):
    # audit E9: the memory rule at its boundary, not at an absurd count. MemTotal is a few %
    # below the physical pages the engine reads (kernel reservations), hence the 5 % margins.
    mem = _meminfo_mib()
    cap = engine.MEMORY_FRACTION * mem / engine.WORKER_RSS_MIB          # workers that fit
    over = math.ceil(1.05 * cap) + 1
    under = max(1, math.floor(0.95 * cap) - 1)
    with pytest.raises(ScenarioError, match=f"--dask-local = {over}"):
        engine.check_worker_count(over, "--dask-local", quiet=True)
    engine.check_worker_count(under, "--dask-local", quiet=True)       # fits: no refusal
