"""Issue-19 audit survivors: the [truth] scales on a vehicle's MuJoCo chain.

Truth: the vehicle scaled by hand (every segment's EI and rho, every appendage's zeta, the
hub inertia, as :func:`mjslew.plants.truth_chain` documents) and its exact Wittrick-Williams
frequencies (:func:`mjslew.model.vehicle.exact_frequencies`, a second method that does not
go through the chain or the FE model).
"""
import dataclasses

import numpy as np

from mjslew import scenario
from mjslew.model import vehicle as V
from mjslew.plants import truth_chain

SCALES = {"EI_scale": 1.3, "rho_scale": 0.8, "zeta_scale": 2.0, "hub_inertia_scale": 0.7}


def _by_hand(v):
    apps = tuple(dataclasses.replace(a, zeta=a.zeta * SCALES["zeta_scale"], segments=tuple(
        V.Segment(g.length, g.rho * SCALES["rho_scale"], g.EI * SCALES["EI_scale"]) for g in a.segments))
        for a in v.appendages)
    return V.Vehicle(dataclasses.replace(v.hub, inertia=v.hub.inertia * SCALES["hub_inertia_scale"]), apps)


def test_truth_scales_reach_every_segment_zeta_and_the_hub_of_a_vehicle():
    s = scenario.load("asymmetric", [f"truth.{k}={x}" for k, x in SCALES.items()] + ["mujoco.links=12"])
    ch = truth_chain(s)
    N = s.model.n_modes
    exact = V.exact_frequencies(_by_hand(s.vehicle), N) / (2 * np.pi)
    # the calibrated chain matches the 40-element FE model to ~1e-12, which is within ~1e-5 of
    # the exact solver for these 7 modes; 1e-3 (the 0.3 % bar, a third of it) is far
    # below what a missed or swapped scale moves (EI/rho swapped: -38 %; hub inertia unscaled:
    # the rotation-coupled modes by > 1 %)
    assert np.max(np.abs(ch.frequencies_hz[:N] / exact - 1)) < 1e-3
    nominal = V.exact_frequencies(s.vehicle, N) / (2 * np.pi)
    assert np.max(np.abs(ch.frequencies_hz[:N] / nominal - 1)) > 0.05      # the scales did act
    # both appendages have zeta = 0.01: every chain mode gets 0.01 x zeta_scale (round-off)
    assert np.allclose(ch.zeta_modes, 0.01 * SCALES["zeta_scale"], rtol=1e-9, atol=0)
