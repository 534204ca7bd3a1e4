"""Every key of summary.json checked once: its unit and its definition, from the trajectories.

The reference numbers are recomputed here from the raw samples with the definition the
README gives (not by calling mjslew.analysis.compare), with the foot taken as its legal definition,
0.3048 m exactly. Physical anchors tie the SI units to something outside the code: the
MuJoCo model is SI, and the reported hub torque must contain the commanded I_C c of the
slew (N m), which no choice of unit for the perturbation can fake.
"""
import numpy as np
import pytest

from mjslew.maneuvers import BangBang

FOOT_M = 0.3048            # international foot, exact

# Keys of one plant's summary: name -> unit. Adding a key to compare.metrics without a
# unit here fails test_every_summary_key_has_a_checked_unit.
PLANT_KEYS = {
    "max_abs_tip_m": "m", "max_abs_tip_ft": "ft",
    "tip_at_tf_m": "m", "tip_at_tf_ft": "ft",
    "tip_at_t1_m": "m", "tip_at_t1_ft": "ft",
    "tip_at_th_m": "m", "tip_at_th_ft": "ft",
    "residual_tip_rms_m": "m", "residual_tip_rms_ft": "ft", "settling_time_s": "s",
    "sim_time_s": "s", "wall_s": "s",
    "peak_torque": "N or N m",
    "control_energy_beam_N2m2s": "N^2 m^2 s", "control_energy_hub_N2m2s": "N^2 m^2 s",
    "observer_tip_error_at_t1_m": "m", "observer_tip_error_at_tf_m": "m",
    "observer_tip_error_at_t1_ft": "ft", "observer_tip_error_at_tf_ft": "ft",
}
MUJOCO_ONLY = {"steps_per_s": "1/s", "real_time_factor": "1"}
TOP_KEYS = {"linear", "mujoco", "tip_nrmse", "design",
            # the linear model's small-deflection validity: a ratio to L [-] and a flag
            "linear_tip_max_over_L", "linear_valid_limit_over_L", "linear_valid"}


@pytest.fixture(scope="module")
def fig6(fig6_run):
    s, res = fig6_run
    return s, res, BangBang.from_scenario(s)


def _before(t, th):
    """The last sample at or before th (the left limit of the half-interval [t_i, t_h))."""
    return int(np.flatnonzero(t <= th + 1e-9)[-1])


def test_every_summary_key_has_a_checked_unit(fig6):
    _, res, _ = fig6
    sm = res.summary
    assert set(sm) == TOP_KEYS
    assert set(sm["linear"]) == set(PLANT_KEYS)
    assert set(sm["mujoco"]) == set(PLANT_KEYS) | set(MUJOCO_ONLY)
    assert set(sm["design"]) == {"alpha", "beta", "design_wall_s"}
    s = fig6[0]
    # the validity ratio is dimensionless: the linear model's peak |tip| [m] over L [m]
    assert sm["linear_tip_max_over_L"] == pytest.approx(sm["linear"]["max_abs_tip_m"] / s.beam.length, rel=1e-12)
    assert sm["linear_valid"] == (sm["linear_tip_max_over_L"] <= sm["linear_valid_limit_over_L"])


@pytest.mark.parametrize("plant", ["linear", "mujoco"])
def test_tip_numbers_in_metres_and_feet(fig6, plant):
    s, res, man = fig6
    tr, sm = res.trajectories[plant], res.summary[plant]
    t, tip = tr.t, tr.tip
    i1, i_f = _before(t, man.t1), _before(t, man.tf)
    # definitions (README): peak over the whole run, values at the last sample at or before t_1 / t_f
    assert sm["max_abs_tip_m"] == pytest.approx(np.max(np.abs(tip)), rel=1e-12)
    assert sm["tip_at_t1_m"] == pytest.approx(tip[i1], rel=1e-12)
    assert sm["tip_at_tf_m"] == pytest.approx(tip[i_f], rel=1e-12)
    assert sm["tip_at_th_m"] == pytest.approx([tip[i1], tip[i_f]], rel=1e-12)
    post = t >= man.tf - 1e-12
    assert sm["residual_tip_rms_m"] == pytest.approx(np.sqrt(np.mean(tip[post] ** 2)), rel=1e-12)
    # settling: the sample after the last one with |tip| >= 0.01 ft (README), in seconds
    last_out = max(i for i in range(len(t)) if abs(tip[i]) >= 0.01 * FOOT_M)
    assert last_out < len(t) - 1 and sm["settling_time_s"] == t[last_out + 1]
    # every *_ft is the *_m value in international feet
    for k in ("max_abs_tip", "tip_at_t1", "tip_at_tf", "residual_tip_rms", "observer_tip_error_at_t1",
              "observer_tip_error_at_tf"):
        assert sm[k + "_ft"] == pytest.approx(sm[k + "_m"] / FOOT_M, rel=1e-12), k
    assert sm["tip_at_th_ft"] == pytest.approx([x / FOOT_M for x in sm["tip_at_th_m"]], rel=1e-12)
    # observer error: |estimate - actual| at the half-interval ends, metres like the tip
    assert sm["observer_tip_error_at_t1_m"] == pytest.approx(abs(tr.tip_est[i1] - tip[i1]), rel=1e-12)
    assert sm["observer_tip_error_at_tf_m"] == pytest.approx(abs(tr.tip_est[i_f] - tip[i_f]), rel=1e-12)
    # physical anchor for "m": the MuJoCo model is SI and its tip sensor is in metres; a tip
    # deflection of the 7.3 m beam near 2 cm (README: 0.0678-0.0698 ft peak) cannot be feet
    assert 0.015 < sm["max_abs_tip_m"] < 0.025


@pytest.mark.parametrize("plant", ["linear", "mujoco"])
def test_time_torque_and_energy_units(fig6, plant):
    s, res, man = fig6
    tr, sm = res.trajectories[plant], res.summary[plant]
    t, U = tr.t, tr.controls
    dt = t[1] - t[0]
    assert sm["sim_time_s"] == pytest.approx(man.tf + s.maneuver.post_s, abs=dt)
    assert sm["sim_time_s"] == pytest.approx(t[-1] - t[0], rel=1e-12)
    names = ["T1", "T2", "T3"] + [f"Te_{i}" for i in range(1, U.shape[1] - 2)]
    assert list(sm["peak_torque"]) == names
    for j, n in enumerate(names):
        assert sm["peak_torque"][n] == pytest.approx(np.max(np.abs(U[:, j])), rel=1e-12), n
    # the hub torque reported is the actual one: the commanded slew torque I_C c = 179 N m
    # plus the perturbation, which is zero at t = 0 where the peak sits (measured: equal to
    # round-off); 2 % covers a perturbation of up to 3.6 N m at the first sample
    assert sm["peak_torque"]["T3"] == pytest.approx(s.inertia_cm * man.c, rel=0.02)
    # energies: int T^2 dt over the samples (rectangle rule; the trapezoid differs by the
    # end samples only, < 1e-3 here)
    assert sm["control_energy_beam_N2m2s"] == pytest.approx(np.trapezoid(np.sum(U[:, 3:] ** 2, axis=1), t),
                                                            rel=1e-3)
    assert sm["control_energy_hub_N2m2s"] == pytest.approx(np.trapezoid(U[:, 2] ** 2, t), rel=1e-3)
    # N m: the total torque on the structure, hub plus beam (T3 = T_r - sum T_i + I_C Omega0'),
    # is the commanded I_C Omega0' plus the small rigid-body correction T_r, so its energy
    # over the run is (I_C c)^2 t_f (measured -0.10 % linear, -0.16 % MuJoCo; tolerance 0.5 %)
    total = U[:, 2] + U[:, 3:].sum(axis=1)
    assert np.trapezoid(total**2, t) == pytest.approx((s.inertia_cm * man.c) ** 2 * man.tf, rel=0.005)
    assert sm["wall_s"] > 0


def test_speed_and_agreement_numbers(fig6):
    s, res, _ = fig6
    sm = res.summary
    mj = sm["mujoco"]
    steps = res.trajectories["mujoco"].meta["steps"]
    assert mj["steps_per_s"] == pytest.approx(steps / mj["wall_s"], rel=1e-9)
    assert mj["real_time_factor"] == pytest.approx(mj["sim_time_s"] / mj["wall_s"], rel=1e-9)
    a, b = res.trajectories["mujoco"].tip, res.trajectories["linear"].tip
    assert sm["tip_nrmse"] == pytest.approx(np.sqrt(np.mean((a - b) ** 2) / np.mean(a**2)), rel=1e-12)
    assert sm["design"]["alpha"] == s.compensator.alpha
    assert sm["design"]["beta"] == 3 * s.compensator.alpha          # beta = 0 in the TOML -> 3 alpha
    assert 0 < sm["design"]["design_wall_s"] < 60
