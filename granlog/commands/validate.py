"""``granlog validate [--quick] [-o DIR]``: the validation suite of ``validation/``.

Runs the independent FiPy solve of Eq. (6), the tight scipy solve of Eq. (9), the
continuum-limit study and the mean-field / Eq. (30) comparisons, writes
``DIR/report.md`` with tables, PNG figures and ``DIR/curves.nc``, and returns 1 when an
asserted agreement fails (see docs/validation.md). Imports stay inside :func:`main`.
"""

from __future__ import annotations

__all__ = ["HELP", "add_arguments", "main"]

HELP = "run the validation suite (FiPy, tight Eq. (9), continuum limit, mean field) -> report"


def add_arguments(parser):
    """``--quick``, ``-o/--output DIR`` (default ``validation-out``), ``--no-plots``.

    The options are the runner's own (``granlog_validation.runner.add_arguments``, light to
    import), so ``granlog validate`` and ``python -m granlog_validation`` cannot drift apart.
    """
    from granlog_validation.runner import add_arguments as runner_arguments  # noqa: PLC0415

    runner_arguments(parser)


def main(args):
    """Run the suite; 0 when every asserted agreement holds, 1 otherwise."""
    import os  # noqa: PLC0415

    os.environ.setdefault("FIPY_SOLVERS", "scipy")
    try:
        from granlog_validation.runner import main as run_main  # noqa: PLC0415
    except ImportError as exc:  # the validation package ships with the source tree
        print(f"granlog validate: the validation package is not importable ({exc})")
        return 2
    try:
        import fipy  # noqa: F401, PLC0415
    except ImportError:
        print("granlog validate: FiPy is missing; install the extra: pip install "
              "'granlog[validation]'")
        return 2
    return run_main(args)
