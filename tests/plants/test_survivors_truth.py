"""The ``[truth]`` zeta scale against the chain's measured decay (issue 18, the audit's survivors).

A mutant that drops ``truth.zeta_scale`` (the truth chain built with the nominal beam.zeta,
or the scale left out of the "any scale set?" test so a zeta-only perturbation returns the
nominal chain) left every test green.  Here the damping ratio is *measured* on the chain
MuJoCo steps, twice:

* log decrement of a single mode's free decay (:func:`mjslew.analysis.modes.free_decay`,
  the chain's own integrator and step) on :func:`mjslew.run.truth_chain`;
* end to end through :func:`mjslew.run.run`: the modal energy of the beam after t_f of an
  open-loop slew, E_k(t) ~ exp(-2 zeta_k omega_k t) (free chain, modal damping), fitted.

Both against beam.zeta x zeta_scale, and the ratio of two scales against the ratio of the
scales.
"""
import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.analysis import spillover as sp
from mjslew.analysis.modes import free_decay
from mjslew.run import run, truth_chain


@pytest.mark.parametrize("scale", [2.0, 0.5])
def test_zeta_scale_is_the_measured_free_decay_of_the_truth_chain(scale):
    s1 = scenario.load("paper")                                   # 16 links, zeta = 0.01
    ss = scenario.load("paper", [f"truth.zeta_scale={scale}"])
    z1 = [r["zeta_measured"] for r in free_decay(truth_chain(s1), modes=range(3))]
    zs = [r["zeta_measured"] for r in free_decay(truth_chain(ss), modes=range(3))]
    for k in range(3):
        # measured zeta within 3e-4 relative of beam.zeta x scale on modes 1-3 (the scheme's own
        # numerical damping and the extrema fit); 1 %.  Dropping the scale: 100 % (x2) or 50 %.
        assert zs[k] == pytest.approx(s1.beam.zeta * scale, rel=1e-2), k
        assert z1[k] == pytest.approx(s1.beam.zeta, rel=1e-2), k
        assert zs[k] / z1[k] == pytest.approx(scale, rel=1e-2), k


def _post_decay_zeta(s, modes=(0, 1)):
    """zeta of each mode fitted from the post-t_f modal energy of an open-loop run on MuJoCo."""
    res = run(s, ("mujoco",), keep_qpos=True, output_dt=0.005)
    tr = res.trajectories["mujoco"]
    man = maneuvers.from_scenario(s)
    sm = sp.spillover_modes(res.chain, 7)
    E = sp.modal_energy(sm, res.qpos, res.qvel)
    post = tr.t > man.tf + 0.2
    return [-np.polyfit(tr.t[post], np.log(E[post, k]), 1)[0] / (2 * sm.omega[k]) for k in modes]


def test_zeta_scale_is_the_measured_decay_of_a_run():
    """Through run(): the beam ringing after the open-loop bang-bang slew decays at
    2 zeta omega per mode, zeta = beam.zeta x truth.zeta_scale on the chain that flew."""
    base = ["maneuver.post_s=4.0"]
    z1 = _post_decay_zeta(scenario.load("paper", base))
    z2 = _post_decay_zeta(scenario.load("paper", base + ["truth.zeta_scale=2.0"]))
    for k, (a, b) in enumerate(zip(z1, z2)):
        # modes 1 (0.32 Hz) and 2 (1.8 Hz) over 3.8 s: the energy's ripple at 2 omega (of
        # relative size ~zeta) biases the fit by <= 0.3 % (measured); 3 %.  The mutant: 50 %.
        assert a == pytest.approx(0.01, rel=0.03), k
        assert b == pytest.approx(0.02, rel=0.03), k
