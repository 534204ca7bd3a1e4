"""The measurement layout shared by both plants and every controller.

A measurement vector y (one per physics step) holds perturbations of the commanded rigid
motion, in this order (all SI):

====================  =========  ===================================================
slice                 size       contents
====================  =========  ===================================================
``hub_pos``           3          dx, dy [m]: the mass-centre point in the commanded frame;
                                 dtheta [rad]: hub angle minus theta0
``hub_rate``          3          their rates dx', dy' [m/s] (in the commanded frame),
                                 dtheta' [rad/s]
``sen_ang``           m/2        absolute beam-section angle at each sensor minus theta0 [rad]
``sen_rate``          m/2        section rate minus Omega0 [rad/s]
====================  =========  ===================================================

Actuator commands u = [T1, T2, T3, T_e (p)]: forces along the hub axes at the mass-centre
point [N], the hub torque *perturbation* [N m] (the maneuver's feedforward I_C Omega0' is
added by the plant), and point torques at the beam actuators [N m].  Use the names, never
integer offsets.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MeasurementLayout", "InputLayout"]


@dataclass(frozen=True)
class MeasurementLayout:
    """Named slices of the measurement vector for ``n_sensors`` beam angle/rate pairs."""
    n_sensors: int

    X, Y, THETA = 0, 1, 2                      # indices inside hub_pos (and hub_rate)

    @property
    def hub_pos(self) -> slice:
        """Slice of [dx, dy] [m] (mass-centre point, commanded frame) and dtheta [rad]."""
        return slice(0, 3)

    @property
    def hub_rate(self) -> slice:
        """Slice of [dx', dy'] [m/s] and dtheta' [rad/s]."""
        return slice(3, 6)

    @property
    def theta(self) -> int:
        """Index of dtheta [rad]."""
        return 2

    @property
    def theta_rate(self) -> int:
        """Index of dtheta' [rad/s]."""
        return 5

    @property
    def translation(self) -> list:
        """Indices of [dx, dy, dx', dy'] (the rigid translation state up to e1)."""
        return [0, 1, 3, 4]

    @property
    def sen_ang(self) -> slice:
        """Slice of the beam-section angles minus theta0 at the sensors [rad] (n_sensors entries)."""
        return slice(6, 6 + self.n_sensors)

    @property
    def sen_rate(self) -> slice:
        """Slice of the beam-section rates minus Omega0 at the sensors [rad/s] (n_sensors entries)."""
        return slice(6 + self.n_sensors, 6 + 2 * self.n_sensors)

    @property
    def size(self) -> int:
        """Length of the measurement vector: 6 + 2 n_sensors."""
        return 6 + 2 * self.n_sensors


@dataclass(frozen=True)
class InputLayout:
    """Named slots of the actuator command vector for ``n_actuators`` beam torques."""
    n_actuators: int

    T1, T2, T3 = 0, 1, 2

    @property
    def beam(self) -> slice:
        """Slice of the beam actuator torques T_e [N m] (n_actuators entries)."""
        return slice(3, 3 + self.n_actuators)

    @property
    def size(self) -> int:
        """Length of the command vector: 3 + n_actuators."""
        return 3 + self.n_actuators
