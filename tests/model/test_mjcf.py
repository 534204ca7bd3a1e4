"""The MuJoCo truth plant against the continuum model and against physics."""
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjslew.model import beam
from mjslew.model import mjcf
from mjslew import scenario
from mjslew.cli import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def chain(paper):
    return mjcf.build(scenario.load("paper", ["actuators.positions=[0.25, 0.5, 0.75, 1.0]",
                                              "sensors.positions=[0.3, 0.6, 1.0]"]))


def test_smoke_random_inputs_one_second_no_warnings(chain):
    m = chain.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    scale = np.array([50.0, 50.0, 50.0] + [1.0] * (m.nu - 3))
    for _ in range(int(round(1.0 / m.opt.timestep))):
        d.ctrl[:] = scale * rng.uniform(-1, 1, m.nu)
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    assert np.all(np.isfinite(d.qpos))


def test_rigid_properties_match_scenario(paper, chain):
    M, I, c = mjcf.rigid_properties(chain.model)
    assert M == pytest.approx(paper.total_mass, rel=1e-9)
    assert I == pytest.approx(paper.inertia_cm, rel=1e-9)
    assert np.allclose(c[:2], 0.0, atol=1e-12)      # mass centre at the world origin


def test_chain_rigid_modes_exactly_zero(chain):
    cm = mjcf.chain_modes(chain.model)
    lam = np.linalg.eigvalsh(np.linalg.solve(np.linalg.cholesky(cm.M), np.linalg.solve(
        np.linalg.cholesky(cm.M), cm.K).T))
    lam = np.sort(lam)
    assert np.all(np.abs(lam[:3]) < 1e-9 * lam[3])


def test_plain_rule_converges_at_second_order(paper):
    # springs at segment centres, k = EI / l: frequency error O(l^2), so doubling links -> ~4x
    target = beam.modes(beam.HubBeam.from_scenario(paper), 7, 40).hz
    errs = [np.abs(mjcf.build(paper, links=n, rule="plain").frequencies_hz[:7] / target - 1)
            for n in (8, 16, 32)]
    for a, b in zip(errs[:-1], errs[1:]):
        ratio = a[:3] / b[:3]                      # modes resolved at every count
        assert np.all((ratio > 3.5) & (ratio < 4.5)), ratio


def test_calibrated_chain_matches_continuum_frequencies(paper, chain):
    # target 0.3 %; Newton on the stiffnesses reaches round-off
    assert np.max(np.abs(chain.frequencies_hz[:7] / chain.target_hz - 1)) < 1e-8
    assert np.all(chain.stiffness > 0)
    # slopes still match the continuum mode shapes (modes 1-3 to 4 nines at 16 links;
    # the MAC of modes 4-7 is limited by the link count, see models/README.md)
    mac = mjcf.slope_mac(chain, beam.modes(beam.HubBeam.from_scenario(paper), 7, 40))
    assert np.all(mac[:3] > 0.999) and np.all(mac > 0.98), mac


def test_modal_damping_applied_by_mujoco(paper, chain):
    # Phi^T (MuJoCo damping force at qdot = Phi_k) = -2 zeta omega_k delta_jk, rigid modes undamped
    m = chain.model
    d = mujoco.MjData(m)
    cm = mjcf.chain_modes(m)
    F = []
    for k in range(cm.Phi.shape[1]):
        mujoco.mj_resetData(m, d)
        d.qvel[:] = cm.Phi[:, k]
        mujoco.mj_forward(m, d)
        F.append(d.qfrc_passive.copy())
    D = -cm.Phi.T @ np.array(F).T
    want = np.diag(2 * paper.beam.zeta * cm.omega)
    assert np.allclose(D, want, atol=1e-9 * want.max())
    # rigid motions (translation, rotation) feel no damping
    for v in ([1, 0, 0], [0, 1, 0], [0, 0, 1]):
        mujoco.mj_resetData(m, d)
        d.qvel[:3] = v
        mujoco.mj_forward(m, d)
        assert np.max(np.abs(d.qfrc_passive)) < 1e-12


# MuJoCo's XML writer prints 6 significant digits (%g).  Two builds whose numbers agree to
# round-off can still print adjacent 6th digits (-0.36571 vs -0.365709 seen on another
# CPU/BLAS), so a written number is known to half a unit in its 6th digit: |a - b| <= 1e-5
# max(|a|, |b|) holds for two roundings of values equal to ~1e-9.  XML_ATOL covers numbers
# that are zero in exact arithmetic and print as round-off (~1e-17); every number in the
# model that is meant to be nonzero is > 1e-7, far above it.
XML_RTOL = 1e-5
XML_ATOL = 1e-12


def _xml_differences(a: str, b: str, rtol=XML_RTOL, atol=XML_ATOL) -> list[str]:
    """Structure (tags, attribute names, order, text) exactly; numeric tokens within rtol/atol."""
    import xml.etree.ElementTree as ET

    def num(tok):
        try:
            return float(tok)
        except ValueError:
            return None

    out = []

    def walk(x, y, where):
        if x.tag != y.tag or sorted(x.attrib) != sorted(y.attrib) or len(x) != len(y):
            out.append(f"{where}: structure {x.tag}{sorted(x.attrib)}[{len(x)}] vs "
                       f"{y.tag}{sorted(y.attrib)}[{len(y)}]")
            return
        for k in x.attrib:
            ta, tb = x.attrib[k].split(), y.attrib[k].split()
            if len(ta) != len(tb):
                out.append(f"{where}@{k}: {x.attrib[k]!r} vs {y.attrib[k]!r}")
                continue
            for u, v in zip(ta, tb):
                fu, fv = num(u), num(v)
                if fu is None or fv is None:
                    if u != v:
                        out.append(f"{where}@{k}: {u!r} vs {v!r}")
                elif abs(fu - fv) > rtol * max(abs(fu), abs(fv)) + atol:
                    out.append(f"{where}@{k}: {u} vs {v}")
        for i, (cx, cy) in enumerate(zip(x, y)):
            walk(cx, cy, f"{where}/{cx.tag}[{i}]" + (f"({cx.get('name')})" if cx.get("name") else ""))

    walk(ET.fromstring(a), ET.fromstring(b), "mujoco")
    return out


def test_xml_comparison_catches_real_differences():
    ref = (ROOT / "models" / "paper_spacecraft.xml").read_text()
    assert _xml_differences(ref, ref) == []
    assert _xml_differences(ref, ref.replace('coef="1"', 'coef="0.99998"', 1))        # 2e-5 relative
    assert _xml_differences(ref, ref.replace('coef="1"', 'coef="-1"', 1))             # a sign
    assert _xml_differences(ref, ref.replace('name="damp_1"', 'name="damp_x"', 1))    # a name
    assert not _xml_differences(ref, ref.replace('coef="1"', 'coef="0.999996"', 1))   # a 6th digit


def test_committed_model_matches_regeneration(tmp_path):
    out = tmp_path / "paper_spacecraft.xml"
    assert main(["model", "paper", "-o", str(out)]) == 0
    diff = _xml_differences(out.read_text(), (ROOT / "models" / "paper_spacecraft.xml").read_text())
    assert not diff, "\n".join(diff[:10])


def test_committed_scene_loads_and_matches(paper):
    m = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "scene.xml"))
    assert m.camera("top") is not None
    # the XML writer keeps 6 significant digits: frequencies agree to ~1e-5
    f = mjcf.chain_modes(m).omega[:7] / (2 * np.pi)
    target = mjcf.build(paper).target_hz
    assert np.max(np.abs(f / target - 1)) < 1e-4


def test_modes_json(capsys):
    assert main(["modes", "paper", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    for k in ("paper_hz", "continuum_hz", "mujoco_hz", "links", "total_mass_kg", "inertia_cm_kg_m2"):
        assert k in rep
    assert len(rep["mujoco_hz"]) == 7 and rep["mujoco_hz"] == sorted(rep["mujoco_hz"])
    # the calibrated chain's frequencies equal the continuum's: Newton stops at 1e-12 in
    # log(omega^2); measured 9e-14 relative. Tolerance 1e-10 (1000x, still 1e7x below the
    # 0.3 % target): a calibration that stops early or matches the wrong target shows here.
    err = np.abs(np.array(rep["mujoco_hz"]) / np.array(rep["continuum_hz"]) - 1)
    assert err.max() < 1e-10
