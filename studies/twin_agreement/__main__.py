"""``python -m studies.twin_agreement``: which physical mechanism makes the twin behave like the real room?

The real room's paper CNN beat the centroid baseline at 2, 5 and 10 cm reference-point spacing and did not
at 50, 100 and 200 cm (docs/reference.md §1.4); the twin's default room keeps beating it at 50 cm. This
study generates the paper's layout (8 lines of 5 m, 50 cm apart) in the default room under one variant of
the channel per mechanism, runs the paper CNN against the centroid on random TP and at 10, 50 and 100 cm
spacing (``opencsi benchmark``, medium scale), and prints one row per variant: what it changed, the room's
delay spread and K-factor (TR 38.901 InH-Office: LOS DS ~20 ns, K 7 +- 4 dB), and the medians. Its result
is quoted in ``studies/twin_agreement/README.md``.

    python -m studies.twin_agreement --out DIR [--variant NAME ...] [--seeds 1] [--workers 2]

The maps use a 2 cm step (the study's spacings start at 10 cm), with the recordings 29 s apart: the paper
recorded every 1 cm stop in two working days (3983 stops, 14.5 s apart), so 2 cm stops are 29 s apart.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from opencsi.config.toml_io import toml_value
from opencsi.core.paths import asset

#: the recording interval of a 2 cm map of the paper's survey: two 14.5 s stops (docs/reference.md §1)
RECORDING_INTERVAL_S = 29.0
STEP_M = 0.02
SUBFRAMES = 10
SPACINGS_CM = (10, 50, 100)

#: name -> (what it models, its source, [channel] keys)
VARIANTS: dict[str, tuple[str, str, dict]] = {
    "default": ("the default room as it is", "", {}),
    "walkers-8": (
        "8 people walking through the room (10 dB body loss)",
        "TR 38.901 §7.6.4.2 blocker size; 5-15 dB body shadowing at 2.4 GHz",
        {"people": 8},
    ),
    "dwellers-8-120s": (
        "8 people staying ~2 min at a spot, then walking on",
        "an office in use during the two-day survey (docs/reference.md §1); dwell time assumed",
        {"people": 8, "dwell_s": 120.0},
    ),
    "dwellers-16-300s": (
        "16 people (one per 12 m2) staying ~5 min at a spot",
        "as above, a denser office",
        {"people": 16, "dwell_s": 300.0},
    ),
    "dwellers-16-120s-15dB": (
        "16 people staying ~2 min, 15 dB body loss",
        "the top of the 5-15 dB body-shadowing range",
        {"people": 16, "dwell_s": 120.0, "person_loss_db": 15.0},
    ),
    "drift-2dB-150s": (
        "2 dB transmit-gain drift per port, 150 s correlation",
        "an assumption (no public figure): Dot Tx branches over temperature",
        {"port_gain_drift_db": 2.0, "port_gain_drift_tau_s": 150.0},
    ),
    "drift-4dB-150s": (
        "4 dB transmit-gain drift per port, 150 s correlation",
        "as above, twice the amplitude",
        {"port_gain_drift_db": 4.0, "port_gain_drift_tau_s": 150.0},
    ),
    "drift-2dB-1h": (
        "2 dB transmit-gain drift per port, 1 h correlation",
        "as above, a slow thermal drift",
        {"port_gain_drift_db": 2.0, "port_gain_drift_tau_s": 3600.0},
    ),
}


def write_config(out: Path, name: str) -> Path:
    """The variant's config: the paper layout at :data:`STEP_M` with the variant's ``[channel]`` keys."""
    lines = []
    for line in asset("configs/paper.toml").read_text().splitlines():
        if line.startswith("step_m"):
            line = f"step_m = {STEP_M}"
        elif line.startswith("subframes_per_stop"):
            line = f"subframes_per_stop = {SUBFRAMES}"
        lines.append(line)
    keys = {"recording_interval_s": RECORDING_INTERVAL_S, **VARIANTS[name][2]}
    lines += ["", "[channel]"] + [f"{k} = {toml_value(v)}" for k, v in keys.items()]
    path = out / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def room_stats(config: Path) -> dict:
    """Delay spread and K-factor per port of a variant (the room statistics at 100 positions)."""
    from opencsi.config import load_config
    from opencsi.registry import make_channel
    from opencsi.twin.channel.stats import room_statistics

    s = room_statistics(make_channel(load_config(config)), n_positions=100)
    return {"delay_spread_ns": s["delay_spread_ns"], "k_factor_db": s["k_factor_db"]}


def _opencsi(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "opencsi", *args], check=True)


def run(out: Path, names: list[str], seeds: int, workers: int) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    rows = {}
    for name in names:
        cfg = write_config(out, name)
        m = out / f"{name}.h5"
        if not m.exists():
            _opencsi("generate", "--config", str(cfg), "--out", str(m), "--workers", "1")
        rows[name] = room_stats(cfg)
    bench = ["benchmark", "--split", "random-tp", *[f"--split=spacing:{s}" for s in SPACINGS_CM]]
    bench += [f"--map={n}={out / f'{n}.h5'}" for n in names]
    bench += ["--model", "paper-cnn", "--model", "centroid", "--scale", "medium", "--seeds", str(seeds)]
    _opencsi(*bench, "--workers", str(workers), "--out", str(out / "board"), "--no-plots")
    board = json.loads((out / "board" / "leaderboard.json").read_text())
    for name in names:
        splits = board["maps"][name]["splits"]
        rows[name]["median_cm"] = {
            split: {m: 100 * v["median_m"] for m, v in cell["methods"].items()}
            for split, cell in splits.items()
        }
    (out / "sensitivity.json").write_text(json.dumps(rows, indent=2))
    return rows


def table(rows: dict) -> str:
    """The sensitivity table (markdown): per variant, DS and K ranges over the ports, CNN / centroid."""
    splits = ["random-tp"] + [f"spacing:{s}" for s in SPACINGS_CM]
    head = "| variant | DS (ns) | K (dB) | " + " | ".join(f"{s} CNN / centroid (cm)" for s in splits) + " |"
    out = [head, "|" + "---|" * (3 + len(splits))]
    for name, r in rows.items():
        ds, k = np.array(r["delay_spread_ns"]), np.array(r["k_factor_db"])
        cells = []
        for s in splits:
            c = r["median_cm"].get(s, {})
            cells.append(f"{c.get('paper-cnn', float('nan')):.0f} / {c.get('centroid', float('nan')):.0f}")
        ranges = f"{ds.min():.0f}-{ds.max():.0f} | {k.min():.1f}-{k.max():.1f}"
        out.append(f"| {name} | {ranges} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--variant", action="append", choices=list(VARIANTS), help="default: all")
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    rows = run(a.out, a.variant or list(VARIANTS), a.seeds, a.workers)
    print(table(rows))
    for name in rows:
        what, source, _ = VARIANTS[name]
        print(f"- {name}: {what}" + (f" ({source})" if source else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
