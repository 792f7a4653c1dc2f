"""``opencsi survey --config FILE --out DIR [--resume] [--backend sim|hardware]``: record a radio map.

Drives the rig along every taped line of the config's ``[floor]``, stopping every ``survey.step_m`` to
record ``survey.subframes_per_stop`` subframes, into a radio map folder in the original tool's layout.
A killed survey goes on with ``--resume`` from its last complete stop. In the twin the robot is teleported
between lines; on a real floor the command asks the operator to place it and waits for Enter.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from opencsi._version import code_version
from opencsi.config import load_config
from opencsi.registry import check_config, make_rig

log = logging.getLogger(__name__)


#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("config", "floor")
OUTPUTS = ("out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        default=None,
        metavar="NAME|FILE",
        help="a built-in config (sim, paper, hardware) or a TOML file (default: the sim defaults)",
    )
    parser.add_argument(
        "--floor",
        default=None,
        metavar="NAME|FILE",
        help="a built-in floor (paper, demo, small, curve, or a follower suite floor such as s-bend; "
        "`opencsi follow --help` lists them) or a TOML file: its [floor] and [survey] win",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="the radio map folder to write")
    parser.add_argument("--resume", action="store_true", help="go on with an interrupted survey in DIR")
    parser.add_argument("--backend", choices=["sim", "hardware"], default=None, help="override the backend")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-plot", action="store_true", help="do not write DIR/survey.png at the end")


def run(args: argparse.Namespace) -> int:

    # the library loads when the command runs: the parser imports every command module
    from opencsi.acquisition.survey import Survey, operator_prompt
    from opencsi.core.progress import progress_bar

    config = load_config(args.config, floor=args.floor, backend=args.backend)
    check_config(config)  # everything `opencsi config check` checks, before the robot moves
    rig = make_rig(config)
    with rig:
        truth_known = rig.robot.truth() is not None
        prompt = None if truth_known and config.backend == "sim" else operator_prompt
        survey = Survey(
            rig.robot,
            rig.radio,
            rig.clock,
            config,
            Path(args.out),
            resume=args.resume,
            place_prompt=prompt,
            code_version=code_version(),
        )
        with progress_bar(
            "survey",
            "stop",
            total=survey.n_planned,
            initial=len(survey.folder.locations()),
            enabled=not args.no_progress,
        ) as bar:
            survey.on_stop = bar.on_stop
            result = survey.run()
    n = len(survey.folder.locations())
    print(f"{args.out}: {n} of {survey.n_planned} stops ({len(result.recorded)} recorded in this run)")
    for line, err in sorted(result.line_end_error_m.items()):
        if err == err:
            print(f"  line {line}: position error at its last stop {100 * err:.2f} cm (odometry vs truth)")
    if not args.no_plot:
        # the library loads when the command runs: the parser imports every command module
        from opencsi.plots.survey import plot_survey

        png = plot_survey(Path(args.out), Path(args.out) / "survey.png")
        print(f"  plot: {png}")
    return 0
