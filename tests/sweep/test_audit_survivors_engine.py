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


def test_row_metrics_give_each_length_in_metres_and_feet():
    # audit W1: 0.3048 m is exactly 1 ft; a summary that holds only one of the two units
    from mjslew.sweep.worker import row_metrics
    sm = {"mujoco": {"max_abs_tip_m": 0.3048, "residual_tip_rms_ft": 2.0, "settling_time_s": 3.5}}
    row = row_metrics(sm, ("mujoco",))
    assert row["mujoco.max_abs_tip_ft"] == pytest.approx(1.0, rel=1e-12)
    assert row["mujoco.max_abs_tip_m"] == 0.3048
    assert row["mujoco.residual_tip_rms_m"] == pytest.approx(0.6096, rel=1e-12)
    assert row["mujoco.residual_tip_rms_ft"] == pytest.approx(2.0, rel=1e-12)
    assert row["mujoco.settling_time_s"] == 3.5
