"""mjslew: MuJoCo-validated minimum-time slews of flexible spacecraft (Sharony & Meirovitch 1991).

Data flow: scenario -> plant models (continuum beam, quasimodal LTV model, MuJoCo chain) ->
compensator design -> plant x controller x maneuver -> metrics, plots, video.  The command
line is ``mjslew`` (:mod:`mjslew.cli`); the library entry point is :func:`mjslew.run.run`.
Submodules are imported lazily (MuJoCo and numba are heavy), so ``import mjslew`` is cheap.
"""

__version__ = "0.2.0"

__all__ = ["__version__"]
