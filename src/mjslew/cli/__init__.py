"""Command-line interface: one module per subcommand, thin wrappers over the package.

Importing it pins BLAS to one thread (:func:`mjslew.threads.pin_blas`, unless the user set
OPENBLAS_NUM_THREADS, OMP_NUM_THREADS or MKL_NUM_THREADS) before numpy loads, and loads
neither MuJoCo nor numba nor scipy: the subcommands import them when they run.  What
``mjslew --help`` says is built by :func:`build_parser` from :data:`_GROUPS`, the commands'
own one-line helps and :data:`mjslew.errors.EXIT`.
"""

from __future__ import annotations

from mjslew.threads import pin_blas

pin_blas()                 # before numpy is imported (mjslew.scenario imports it)

import argparse  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402

from mjslew import scenario as scn  # noqa: E402
from mjslew.cli import boundary, compare, converge, design, figures, margins, model, modes, render, run, scenarios, sweep, validity  # noqa: E402
from mjslew.cli.common import UserError  # noqa: E402
from mjslew.errors import MjslewError  # noqa: E402

__all__ = ["main", "build_parser"]

_COMMANDS = (scenarios, modes, model, run, converge, render, validity, figures, design, sweep, compare, margins, boundary)
_NO_GL = ("run",)          # commands that never render: MuJoCo's GL (glfw, ~0.1 s) is not loaded


_SUMMARY = ("mjslew: fly a minimum-time slew of a flexible spacecraft (Sharony & Meirovitch 1991) - "
            "the paper's compensator, a baseline or your own controller - on its quasimodal model and on "
            "a MuJoCo (or Exudyn FE) truth plant, and compare them.")

# what a user does -> (commands, one example); a command not listed here goes under "other"
_GROUPS = (
    ("run a scenario", ("scenarios", "show", "run"),
     "mjslew run paper-fig6 --plant both --out out/fig6 --require 'mujoco.residual_tip_rms_m < 0.002'"),
    ("compare methods", ("compare",), "mjslew compare paper-fig6 --out out/compare"),
    ("sweep scenario keys", ("sweeps", "sweep"), "mjslew sweep alpha-layout --out out/alpha-layout"),
    ("converge the truth plant", ("converge",), "mjslew converge paper-fig6 --levels 16,32,64"),
    ("render a video", ("render",), "mjslew render paper-fig6 --out out/fig6.mp4"),
    ("inspect the model and the design", ("modes", "model", "design", "margins", "validity"),
     "mjslew modes paper; mjslew design paper-fig6"),
    ("reproduce the paper", ("figures",), "mjslew figures --out out/figs"),
)

_EXIT_TEXT = {"ok": "success", "require": "a --require check failed (the outputs are written)",
              "input": "bad input: a scenario key, an option or a path (nothing computed)",
              "simulation": "a flight failed numerically (what finished is written)",
              "write": "an output could not be written", "user_code": "your controller or maneuver failed",
              "rows": "a sweep or comparison finished with rows that are errors",
              "interrupted": "interrupted (Ctrl-C)", "terminated": "terminated (SIGTERM)"}


def _help_text(sub) -> tuple:
    """``mjslew --help``'s description (the commands by task, an example each) and epilog
    (exit codes, where the docs are), from the registered subcommands' own helps."""
    import textwrap
    from mjslew.errors import EXIT
    helps = {a.dest: a.help or "" for a in sub._choices_actions}
    width = max(map(len, helps), default=8) + 2
    lines, seen = textwrap.wrap(_SUMMARY, 92) + ["", "commands, by what you do (mjslew COMMAND --help for each):"], set()
    other = [n for n in helps if not any(n in names for _, names, _ in _GROUPS)]
    for title, names, example in _GROUPS + (("other", tuple(other), ""),):
        names = [n for n in names if n in helps]
        if not names:
            continue
        lines += ["", f"  {title}:"]
        for n in names:
            lines += textwrap.wrap(helps[n], 92, initial_indent=f"    {n:<{width}}",
                                   subsequent_indent=" " * (4 + width))
        seen.update(names)
        if example:
            lines.append(f"    e.g. {example}")
    epilog = ["exit codes (mjslew.errors.EXIT):"]
    epilog += [f"  {code:<5}{_EXIT_TEXT.get(key, key)}" for key, code in EXIT.items()]
    epilog += ["", "A scenario is a built-in name (mjslew scenarios) or a TOML file; --set KEY=VALUE overrides a",
               "key. Documentation: README.md (a tour), docs/cli.md (every command),",
               "docs/scenario-reference.md (every key), docs/python-api.md (the library)."]
    return "\n".join(lines), "\n".join(epilog)


def build_parser() -> argparse.ArgumentParser:
    """The ``mjslew`` parser: ``--version`` and one subcommand per module of this package."""
    from mjslew import __version__
    p = argparse.ArgumentParser(prog="mjslew", usage="mjslew [-h] [--version] COMMAND ...",
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"mjslew {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", help=argparse.SUPPRESS,
                           prog="mjslew")         # "mjslew run ...", not the usage line above
    for mod in _COMMANDS:
        mod.add_parser(sub)
    p.description, p.epilog = _help_text(sub)
    return p


from mjslew.errors import Terminated  # noqa: E402 - SIGTERM as an exception (kept importable here)


def _on_sigterm(signum, frame):
    raise Terminated()


def _skip_gl(command: str) -> None:
    """A process started for a command that never renders does not load MuJoCo's GL context
    (``import mujoco`` loads glfw unless ``MUJOCO_GL=disable``): only from the command line
    (``main()`` without ``argv``, a process of one command), only if the user chose no
    backend and MuJoCo is not loaded yet."""
    import os
    if command in _NO_GL and "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "disable"


def _gc_for_one_command(start: bool) -> None:
    """Garbage collection tuned for a process that runs one command and exits (``main()``
    without ``argv`` only; embedded calls keep Python's defaults).

    * start: the youngest generation collects every 50 000 allocations instead of 700.
      Importing numba, scipy and MuJoCo allocates ~10^6 objects and no cycles worth freeing;
      the default thresholds spend ~0.15 s in ~300 collections of a paper-fig6 run.
    * end: :func:`gc.freeze` moves every live object to the permanent generation, so the
      interpreter's shutdown collections do not traverse them one last time (measured
      0.3-0.5 s of a 1.8 s run).  ``atexit`` handlers still run (Dask and multiprocessing
      clean up there); garbage cycles not yet collected at that point are not finalised
      (``__del__`` not called) - nothing here relies on that: output folders, locks and
      files are closed by context managers before ``main`` returns.
    """
    import gc
    if start:
        gc.set_threshold(50_000, 20, 20)
    else:
        gc.freeze()


def _exit_code(e: BaseException) -> int:
    """The documented exit code of an mjslew error (:data:`mjslew.errors.EXIT`)."""
    from mjslew.errors import EXIT, SimulationError, UserCodeError, WriteError
    if isinstance(e, WriteError):
        return EXIT["write"]
    if isinstance(e, UserCodeError):
        return EXIT["user_code"]
    if isinstance(e, SimulationError):
        return EXIT["simulation"]
    return EXIT["input"]


def main(argv=None) -> int:
    """Entry point of the ``mjslew`` command; returns the exit code (2: user error)."""
    import warnings
    if argv is None:
        _gc_for_one_command(start=True)
    parser = build_parser()
    args = parser.parse_args(argv)
    if argv is None:
        _skip_gl(args.command)
    prev = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:                   # not the main thread (embedded use): leave it alone
        prev = None
    try:
        with warnings.catch_warnings():
            # numpy's overflow/invalid-value warnings are multi-line noise here: numerical
            # failure is detected by the simulators' own checks, reported in one line with its time
            warnings.simplefilter("ignore", RuntimeWarning)
            rc = args.func(args)
        sys.stdout.flush()
    except (MjslewError, scn.ScenarioError, UserError) as e:
        print(f"mjslew: error: {e}", file=sys.stderr)
        return _exit_code(e)
    except KeyboardInterrupt:
        print("mjslew: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("mjslew: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:
        # the reader went away (`mjslew scenarios | head -1`): stop quietly, like a C tool on SIGPIPE
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    finally:
        if prev is not None:
            signal.signal(signal.SIGTERM, prev)
        if argv is None:
            _gc_for_one_command(start=False)
    return rc or 0
