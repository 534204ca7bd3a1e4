import os

# In-process rendering (tests/cli/test_render.py) needs the GL backend chosen before MuJoCo is
# first imported, as `mjslew render` does (mjslew.analysis.render.ensure_gl_backend).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "osmesa"
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import pytest

from mjslew import scenario


@pytest.fixture(scope="session")
def paper():
    return scenario.load("paper")


@pytest.fixture(scope="session")
def fig6_run():
    """The paper-fig6 closed loop on both plants (one run shared by every test module)."""
    from mjslew.run import run
    s = scenario.load("paper-fig6")
    return s, run(s)


@pytest.fixture(scope="session")
def fig6_design():
    """The paper-fig6 compensator design, made once per test session (designs are immutable)."""
    from mjslew.control import compensator
    return compensator.design(scenario.load("paper-fig6"))
