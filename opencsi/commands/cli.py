"""The ``opencsi`` command line.

Each subcommand lives in its own module under :mod:`opencsi.commands` with two functions:
``add_arguments(parser)`` (light: no heavy imports) and ``run(args) -> int`` (imports what it needs).
The commands parse arguments, call the library and print; the work is the library's.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from opencsi._version import code_version
from opencsi.commands.outputs import check_output_paths, check_outputs, check_special_paths, paths_of
from opencsi.errors import OpenCSIError

#: name -> (module under opencsi.commands, one-line help). Order is the order of ``--help``.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "config": ("config", "show or check a configuration file"),
    "survey": ("survey", "drive the rig along the taped lines and record a radio map folder"),
    "convert": ("convert", "convert a radio map folder (srsLTE files) into one HDF5 store"),
    "import-release": ("import_release", "import the published OpenCSI data.h5 into an HDF5 store"),
    "export": ("export", "export an HDF5 store, for example in the published release layout"),
    "preprocess": ("preprocess", "run the paper's preprocessing: store -> features [N, 2, 39, 4]"),
    "experiment": (
        "experiment",
        "run a localization experiment on a split protocol (random-tp, holes, spacing, line-out, buffer, "
        "or yours)",
    ),
    "protocol": (
        "protocol",
        "run the paper's whole localization protocol (random TP, holes, spacing) into one results file",
    ),
    "benchmark": ("benchmark", "compare localization methods over named maps, splits and seeds"),
    "generate": ("generate", "generate a synthetic radio map from the channel twin, no robot"),
    "rooms": ("rooms", "list the channel twin's rooms with their measured statistics"),
    "plot": ("plot", "plot CSI, pipeline steps or a survey"),
    "follow": ("follow", "drive, score, film and tune line followers on a floor or the suite"),
    "demo": ("demo", "the whole mission in the twin: survey, convert, preprocess, localize, report"),
    "srsran": ("srsran", "build srsRAN 4G with the CSI-recording patch (the real UE), or say where it is"),
}

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="opencsi",
        description="OpenCSI Twin: CSI-based indoor localization, in a digital twin or on the real rig.",
    )
    parser.add_argument("--version", action="version", version=f"opencsi {code_version()}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        mod = importlib.import_module(f"opencsi.commands.{module}")
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_module=mod, _parser=p)
    return parser


#: the fields of HDF5's error trace that name the file and the system's reason
_H5_FILENAME = re.compile(r"filename = '([^']*)'")
_H5_REASON = re.compile(r"error message = '([^']*)'")
_H5_ERRNO = re.compile(r"errno = (\d+)")


def _user_path(path: str) -> str:
    """The path a user asked for: a crash-safe writer's ``.<name>.partial`` named as ``<name>``."""
    p = Path(path)
    if p.name.startswith(".") and p.name.endswith(".partial"):
        return str(p.with_name(p.name[1 : -len(".partial")]))
    return str(p)


def _hdf5_os_fault(exc: BaseException) -> OSError | None:
    """An OSError for an HDF5 error that PyTables raises as its own ``HDF5ExtError`` (not an OSError)
    when the cause is the system's (its trace names an ``errno``: a full disk), else None."""
    if type(exc).__name__ != "HDF5ExtError":
        return None
    text = str(exc)
    m = _H5_ERRNO.search(text)
    if not m or int(m.group(1)) == 0:
        return None
    f = _H5_FILENAME.search(text)
    return OSError(int(m.group(1)), os.strerror(int(m.group(1))), f.group(1) if f else None)


def describe_os_error(exc: OSError, written: str | None = None) -> str:
    """One line for a fault of the operating system (disk full, read-only, a missing or wrong-type path):
    the path and the reason, from the exception's fields or, for HDF5's errors, from its message; a
    write to an open file names no path, and then ``written`` (the command's output) is named."""
    text = str(exc)
    path = exc.filename or (m.group(1) if (m := _H5_FILENAME.search(text)) else None)
    if exc.errno:
        reason = os.strerror(exc.errno)
    elif m := _H5_REASON.search(text):
        reason = m.group(1)
    else:
        reason = text.splitlines()[0] if text else type(exc).__name__
    extra = f" -> {exc.filename2}" if exc.filename2 else ""
    if path:
        return f"{_user_path(path)}{extra}: {reason}"
    return f"{written}: {reason} (while writing it)" if written else reason


def _label(parser: argparse.ArgumentParser, dest: str) -> str:
    """How the user wrote an argument: its longest option string, or the positional's metavar/dest."""
    for action in parser._actions:
        if action.dest == dest:
            return max(action.option_strings, key=len) if action.option_strings else dest.upper()
    return dest


def _check_outputs(args: argparse.Namespace) -> dict[str, list[Path]]:
    """Refuse an output that is, or lies inside, one of the command's inputs (the module's ``INPUTS`` and
    ``OUTPUTS``), or that cannot be written (``FILE_OUTPUTS``, ``DIR_OUTPUTS``), before the command does
    any work. Returns the outputs, label -> paths."""
    mod, parser = args._module, args._parser

    def named(dests):
        return {_label(parser, d): paths_of(getattr(args, d, None)) for d in dests}

    outputs = named(getattr(mod, "OUTPUTS", ()))
    inputs = named(getattr(mod, "INPUTS", ()))
    check_special_paths(inputs, outputs)
    check_outputs(outputs, inputs)
    kinds = {
        **{_label(parser, d): "file" for d in getattr(mod, "FILE_OUTPUTS", ())},
        **{_label(parser, d): "dir" for d in getattr(mod, "DIR_OUTPUTS", ())},
    }
    check_output_paths(outputs, kinds)
    return outputs


def _run_locked(args: argparse.Namespace) -> int:
    """Run the command holding the run lock of each folder it writes (its ``DIR_OUTPUTS``): a second run
    into one of them stops before any work (:mod:`opencsi.core.folderlock`)."""
    from contextlib import ExitStack

    from opencsi.commands.outputs import paths_of
    from opencsi.core.folderlock import folder_lock

    with ExitStack() as stack:
        for dest in getattr(args._module, "DIR_OUTPUTS", ()):
            for p in paths_of(getattr(args, dest, None)):
                stack.enter_context(folder_lock(p))
        return int(args._module.run(args) or 0)


def _exit_origin(exc: SystemExit) -> str:
    """Where a ``sys.exit`` inside a run came from: the innermost frame's file, line and function."""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    code = tb.tb_frame.f_code if tb is not None else None
    where = f" in {code.co_filename}:{tb.tb_lineno} ({code.co_name})" if code is not None else ""
    return f"a part called sys.exit({exc.code!r}){where}; a part must return or raise, not exit"


def one_line(text: str) -> str:
    """An error message on one line: its lines joined by "; " (a message never spans lines)."""
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def _warnings_to_debug_log() -> None:
    """Send Python warnings (numpy's "invalid value encountered", a library's deprecations) to the debug
    log instead of the terminal: what a user must know is an error or a logged warning of this project's
    own, one line each; ``-vv`` shows the rest."""
    log = logging.getLogger("opencsi.warnings")

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        log.debug("%s:%s: %s: %s", filename, lineno, category.__name__, message)

    warnings.showwarning = show


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    outputs: dict[str, list[Path]] = {}
    _warnings_to_debug_log()
    try:
        outputs = _check_outputs(args)
        return _run_locked(args)
    except OpenCSIError as exc:
        print(f"opencsi {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        logging.getLogger(__name__).debug("the fault's traceback", exc_info=True)
        print(
            f"opencsi {args.command}: error: out of memory; the input is larger than this machine can hold "
            "(a smaller input, or a machine with more memory)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"opencsi {args.command}: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # no command exits by itself: a part (a plug-in) called sys.exit
        print(f"opencsi {args.command}: error: {_exit_origin(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a fault of the system: one line, exit 2 (the traceback with -vv)
        fault = exc if isinstance(exc, OSError) else _hdf5_os_fault(exc)
        if fault is None:
            raise
        logging.getLogger(__name__).debug("the fault's traceback", exc_info=True)
        written = next((f"{name} {ps[0]}" for name, ps in outputs.items() if ps), None)
        reason = one_line(describe_os_error(fault, written))
        print(f"opencsi {args.command}: error: {reason}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
