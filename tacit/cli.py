"""The ``tacit`` console script: one verb per module in ``tacit.commands``.

Exit codes: 0 success, 2 bad input (one line on stderr, no traceback), 1 internal failure,
3 an approved constraint missed (outputs written), 4 a batch or tune where a demo failed.
Set ``TACIT_DEBUG=1`` to see the traceback of an internal failure. Output into a pipe that its
reader closed (``tacit evaluate --json | head``) stops the verb quietly with 141 (128 + SIGPIPE,
what a shell reports for a command killed by a broken pipe).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import textwrap
import traceback

from tacit.core.errors import InputError, TacitError

BROKEN_PIPE = 141  # 128 + SIGPIPE: the shell's code for a writer whose reader went away

# verb -> module; a verb's module registers its own parser and imports heavy libraries lazily
VERBS = (
    "demo",
    "simulate",
    "track",
    "calibrate",
    "convert",
    "surfaces",
    "detect",
    "approve",
    "compile",
    "reconstruct",
    "export",
    "edit",
    "evaluate",
    "batch",
    "tune",
    "view",
)

# the docs/formats.md sections that describe what each verb reads and writes (its --help says)
FORMATS = {
    "demo": ("Simulation outputs", "Reconstruction outputs"),
    "simulate": ("Simulation outputs",),
    "track": ("Demonstration trajectory (CSV)", "Camera calibration"),
    "calibrate": ("Camera calibration",),
    "convert": ("Demonstration sources", "Demonstration trajectory (CSV)"),
    "surfaces": ("Scene: point clouds and RGB-D", "surfaces.json"),
    "detect": (
        "Demonstration trajectory (CSV)",
        "Demonstration sources",
        "Scene: point clouds and RGB-D",
        "Features file",
    ),
    "approve": ("Features file", "Demonstration sources"),
    "compile": ("Features file", "Task spec", "Demonstration sources"),
    "reconstruct": ("Task spec", "Reconstruction outputs", "Demonstration sources"),
    "evaluate": ("Ground-truth labels and evaluation",),
    "batch": ("Datasets of demonstrations", "Batch outputs"),
    "tune": ("Datasets of demonstrations", "Tuned detector settings"),
    "view": ("Reconstruction outputs",),
    "export": ("Reconstruction outputs", "Exported trajectories"),
    "edit": ("Task spec", "Editing a task", "Demonstration trajectory (CSV)"),
}
EXIT_CODES = (
    "Exit codes: 0 success, 2 bad input (one line on stderr), 1 internal failure, 3 ran and "
    "wrote its outputs but an approved constraint was missed (reconstruct, demo, batch "
    "--reconstruct), 4 ran and wrote its summary but at least one demo failed (batch, tune; "
    f"one line each), 130 interrupted, {BROKEN_PIPE} output pipe closed by its reader."
)


def formats_epilog(verb: str | None = None) -> str:
    """Where a verb's files are documented, and the exit codes, wrapped for ``--help``."""
    sections = FORMATS.get(verb or "", ())
    where = f" ({'; '.join(sections)})" if sections else ""
    text = f"File formats, fields and defaults: docs/formats.md{where}. {EXIT_CODES}"
    return textwrap.fill(text, width=78)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="tacit",
        description="Learn a task from one demonstration and replay it on a robot arm.",
        epilog=formats_epilog(),
    )
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    sub.required = True
    for verb in VERBS:
        name = f"tacit.commands.{verb.replace('-', '_')}"
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue  # a verb without its module has no parser
            raise
        module.register(sub)
        verb_parser = sub.choices[verb]
        epilog = formats_epilog(verb)
        verb_parser.epilog = f"{verb_parser.epilog}\n\n{epilog}" if verb_parser.epilog else epilog
    return parser


def main(argv: list[str] | None = None) -> int:
    # one BLAS thread unless the user sets it: tacit's matrices are small, and a pool of them
    # spins on every core for no gain (read when NumPy and IPOPT load: the verbs import them)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
    except BrokenPipeError:
        # the reader is gone: nothing more can be shown, and the interpreter's own flush at
        # exit must not fail again, so the rest of the output goes nowhere
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return BROKEN_PIPE
    except InputError as err:
        sys.stderr.write(f"tacit {args.verb}: error: {err}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"tacit {args.verb}: interrupted\n")
        return 130
    except TacitError as err:
        sys.stderr.write(f"tacit {args.verb}: internal error: {err}\n")
        return 1
    except Exception as err:  # noqa: BLE001 - the last line of defence of a console script
        if os.environ.get("TACIT_DEBUG"):
            traceback.print_exc()
        sys.stderr.write(f"tacit {args.verb}: internal error: {type(err).__name__}: {err}\n")
        return 1
    return int(result or 0)


def console() -> None:
    """The ``tacit`` console script (and ``python -m tacit``): :func:`main`, then the process
    ends at once. Its objects are not freed one by one on the way out: the graphs of a built
    solver took 0.45 s to free after a reconstruction (carry_glass), for nothing. Output is
    flushed and logging shut down first; every file a verb writes is closed by then. Under a
    profiler or a tracer (cProfile, coverage) the interpreter ends as usual, so that they
    write what they measured."""
    code = main()
    if sys.getprofile() is not None or sys.gettrace() is not None:
        raise SystemExit(code)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass  # the reader is gone or the stream closed: nothing more can be shown
    logging.shutdown()
    os._exit(code)


if __name__ == "__main__":
    console()
