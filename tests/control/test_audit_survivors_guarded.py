"""Survivors of the issue-18 blind mutation audit: what a user controller's estimates() may return.

Truth: the protocol (mjslew.controllers.base.Guarded): ``tip_est`` is one finite real number [m].
"""
import numpy as np
import pytest

from mjslew.controllers.base import Guarded
from mjslew.errors import UserCodeError


class _Est:
    def __init__(self, tip):
        self.tip = tip

    def reset(self):
        pass

    def step(self, t, y):
        return np.zeros(5)

    def estimates(self):
        return {"tip_est": self.tip}


@pytest.mark.parametrize("tip", [np.array([0.1, 0.2]), [0.1], np.zeros((1, 1))])
def test_tip_estimate_that_is_not_one_number_is_one_line(tip):
    # audit G7: an array tip_est (even of one element in a list) is the user's error, named
    g = Guarded(_Est(tip), 5)
    g.plant, g.t = "mujoco", 1.25
    with pytest.raises(UserCodeError) as e:
        g.estimates()
    msg = str(e.value)
    assert "_Est" in msg and "estimates" in msg and "tip_est" in msg and "\n" not in msg


def test_a_number_tip_estimate_is_returned_as_a_float():
    out = Guarded(_Est(np.float32(0.25)), 5).estimates()
    assert type(out["tip_est"]) is float and out["tip_est"] == 0.25
