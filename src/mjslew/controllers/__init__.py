"""Controllers: what closes the loop on either plant, chosen by ``controller.kind``.

A controller is any object with the :class:`Controller` protocol, made by a factory
``factory(scenario, ctx) -> Controller`` where ``ctx`` is a :class:`PlantContext` (the
physics step, the maneuver, the measurement and input layouts, and the linear model on
demand).  One instance flies every plant of a run; :meth:`Controller.reset` is called
before each.

``controller.kind`` names the factory:

* a built-in registered in this package (``"paper"``: the compensator of Secs. V-VII;
  ``"none"``: zero perturbation inputs, the open-loop slew through the closed-loop path;
  ``"lqg"``: the time-invariant LQG on the non-rotating model, the baseline without the paper);
* ``"path/to/file.py:Name"``: ``Name`` from a Python file of the user's (relative paths
  from the working directory);
* ``"package.module:Name"``: ``Name`` from an installed module;
* a name published in the entry-point group ``mjslew.controllers``.

Adding a built-in is one new file in this package that decorates its factory with
:func:`register`.  ``controller.params`` (a TOML table) is passed through untouched for the
controller's own settings.

Optional parts of the protocol: ``estimates()`` (a dict; ``tip_est`` [m] and ``f_est`` are
recorded in the trajectory), ``summary()`` (a dict stored under ``summary["controller"]``),
and ``compiled_mujoco(...)`` (a native MuJoCo callback; without it the Python ``step`` runs
in ``mjcb_control``).
"""

from mjslew.controllers.base import Controller, PlantContext, register, kinds, resolve, make, ENTRY_POINT_GROUP
__all__ = ["Controller", "PlantContext", "register", "kinds", "resolve", "make", "ENTRY_POINT_GROUP"]
