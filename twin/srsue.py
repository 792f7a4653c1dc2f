"""A stand-in for the modified srsLTE ``srsue``: ``python -m opencsi.twin.srsue ue.conf [--section.key=value
...]``.

Behaves like the real program on disk, for testing the hardware srsUE driver without an SDR: after a short
attach delay it appends ``ce.txt``, ``else.txt`` and ``info.txt`` to its working directory, subframe after
subframe (in real time by default), faults included, until SIGINT or SIGTERM, then flushes and exits 0.
The CSI is the channel twin's at a fixed antenna position.

``ue.conf`` is read as srsue reads it (an INI file; other sections are accepted and ignored). A ``[twin]``
section, also settable as ``--twin.key=value`` like srsue's own overrides, chooses:

``config``
    an opencsi TOML file whose ``[channel]`` section is used (default: the built-in defaults);
``x_m``, ``y_m``
    the antenna's floor position (default: the survey-area centre of the room);
``seed``
    overrides ``[channel] seed``;
``realtime``
    ``true`` (default): ``rate_hz`` subframes per second of wall time; ``false``: as fast as it can;
``rate_hz``
    subframes per second when real time (default 1000: the real UE's);
``block_subframes``
    subframes generated and appended at a time (default 50);
``attach_s``
    wall time before the first subframe, like the real UE's cell search and attach (default 0.2);
``max_subframes``
    stop by itself after this many (default 0: only on a signal);
``faults``
    ``false``: no torn records and no reduced-CRS subframes (clean files, a reference to check a reader
    against; default ``true``: the ``[channel]`` table's faults);
``fail_first``
    the first N starts (counted in ``ue.conf``'s ``.starts`` file beside it) exit 1 at once, saying no SDR
    was found, as the real UE does without its radio;
``silent``
    ``true``: attach, then write nothing (a UE that never finds the cell);
``ignore_sigint``
    ``true``: keep writing after SIGINT (a hung UE, for a driver's SIGKILL path; SIGTERM still stops it).

The TTI runs on across blocks (wrapping at 10240); block ``k`` draws its noise, impairments and faults
from recording index ``k`` of the seed.
"""

from __future__ import annotations

import configparser
import dataclasses
import logging
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger("opencsi.twin.srsue")


def _parse(argv: list[str]) -> tuple[Path | None, dict[str, str]]:
    conf: Path | None = None
    overrides: dict[str, str] = {}
    for arg in argv:
        if arg.startswith("--") and "=" in arg:
            key, value = arg[2:].split("=", 1)
            overrides[key] = value
        elif arg in ("-h", "--help"):
            print(__doc__)
            sys.exit(0)
        elif conf is None and not arg.startswith("-"):
            conf = Path(arg)
        else:
            raise SystemExit(f"srsue (twin stand-in): unexpected argument {arg!r}")
    return conf, overrides


def _settings(conf: Path | None, overrides: dict[str, str]) -> dict[str, str]:
    parser = configparser.ConfigParser(inline_comment_prefixes=("#", ";"), strict=False)
    if conf is not None:
        if not conf.is_file():
            raise SystemExit(f"srsue (twin stand-in): config file {conf} not found")
        parser.read(conf, encoding="utf-8")
    twin = dict(parser["twin"]) if parser.has_section("twin") else {}
    for key, value in overrides.items():
        section, _, name = key.partition(".")
        if section == "twin":
            twin[name] = value
    return twin


def _bool(value: str) -> bool:
    return value.strip().lower() in ("1", "true", "yes", "on")


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    conf, overrides = _parse(sys.argv[1:] if argv is None else argv)
    s = _settings(conf, overrides)

    from opencsi.parts.clock import WallClock

    if _fails_to_start(conf, int(s.get("fail_first", 0))):
        return 1
    twin = _channel_twin(s)
    centre = (twin.room.survey_min_m + twin.room.survey_max_m) / 2
    pos = np.array([[float(s.get("x_m", centre[0])), float(s.get("y_m", centre[1]))]])
    stop = _stop_on_signals(_bool(s.get("ignore_sigint", "false")))
    clock = WallClock()
    out = Path.cwd()
    paths = out / "ce.txt", out / "else.txt", out / "info.txt"
    for p in paths:
        p.write_bytes(b"")
    print(f"Opening RF device... (twin stand-in at x={pos[0, 0]:.3f} m, y={pos[0, 1]:.3f} m)", flush=True)
    clock.sleep(float(s.get("attach_s", 0.2)))
    print(f"Found Cell:  Mode=FDD, PCI={twin.params.pci}, PRB=100, Ports=4, CP=Normal", flush=True)
    while _bool(s.get("silent", "false")) and not stop["flag"]:
        clock.sleep(0.01)
    written = _stream(twin, pos, paths, clock, stop, s)
    print(f"Stopping... wrote {written} subframes", flush=True)
    return 0


def _fails_to_start(conf: Path | None, fail_first: int) -> bool:
    """``fail_first = N``: the first N starts with this conf file fail as srsue does with no SDR (a count
    kept beside the conf)."""
    if conf is None or not fail_first:
        return False
    state = conf.with_suffix(".starts")
    starts = int(state.read_text()) if state.exists() else 0
    state.write_text(str(starts + 1))
    if starts < fail_first:
        print(f"Opening RF device... failed {starts + 1}/{fail_first}: no SDR found", flush=True)
        return True
    return False


def _channel_twin(s: dict[str, str]) -> Any:
    """The channel twin of the settings' config (``faults = false``: no torn records, no reduced CRS)."""
    from opencsi.config import load_config
    from opencsi.registry import make_channel

    config = load_config(s.get("config"))
    if not _bool(s.get("faults", "true")):
        config = dataclasses.replace(
            config, channel=dataclasses.replace(config.channel, torn_records=False, reduced_crs=False)
        )
    return make_channel(config, int(s["seed"]) if "seed" in s else None)


def _stop_on_signals(ignore_sigint: bool) -> dict[str, bool]:
    """A flag that SIGTERM (and SIGINT, unless ignored) raises."""
    stop = {"flag": False}

    def on_signal(signum, frame):  # noqa: ARG001 - signal handler signature
        if not (ignore_sigint and signum == signal.SIGINT):
            stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def _stream(twin: Any, pos: np.ndarray, paths: tuple[Path, ...], clock: Any, stop: dict, s: dict) -> int:
    """Append blocks of subframes to the three files (at ``rate_hz`` in real time) until stopped or
    ``max_subframes`` are written; the number written."""
    from opencsi.formats.srsfiles import ELSE_FIELDS, TTI_MODULO

    realtime = _bool(s.get("realtime", "true"))
    rate_hz = float(s.get("rate_hz", 1000.0))
    block = int(s.get("block_subframes", 50))
    max_subframes = int(s.get("max_subframes", 0))
    tti_col = ELSE_FIELDS.index("TTI")
    tti0 = int(np.random.default_rng(np.random.SeedSequence([twin.seed, 2])).integers(TTI_MODULO))
    t_start = clock.now()
    written = 0
    k = 0
    while not stop["flag"] and (max_subframes <= 0 or written < max_subframes):
        n = block if max_subframes <= 0 else min(block, max_subframes - written)
        chunk = twin.simulate(pos, np.array([k]), n)
        tti = (tti0 + written + np.arange(n)) % TTI_MODULO
        chunk.tti[0] = tti
        chunk.metrics[0][:, tti_col] = tti
        chunk.info[0][:, 4] = tti
        twin.write_files(chunk, 0, *paths, append=True)
        written += n
        k += 1
        if realtime:
            ahead_s = t_start + written / rate_hz - clock.now()
            if ahead_s > 0:
                clock.sleep(ahead_s)
    return written


if __name__ == "__main__":
    sys.exit(main())
