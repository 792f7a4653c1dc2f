"""``python -m studies.paper_protocol``: publish a run of the paper's protocol (``opencsi protocol``) as a
results page: the paper's figures redrawn, every number beside the paper's, the statistics layer's
intervals and verdicts, the run's commands, code version, machine and wall time.

    python -m studies.paper_protocol --results RUN/protocol.npz --out docs/results/paper-protocol \\
        [--notes NOTES.md] [--commands COMMANDS.md]

``--notes``: hand-written paragraphs (where the twin agrees with the paper and where not) placed after
the tables; ``--commands``: the commands that made the run, quoted as they are. The results file is
copied beside the page (it is the page's data).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

from opencsi.experiments.protocol import load_results
from studies.paper_protocol.figures import all_figures
from studies.paper_protocol.report import markdown_table, spacing_claims, summarize, write_json


def _wall(meta: dict) -> str:
    walls = meta.get("wall_s") or {}
    parts = [f"{k} {v / 60:.1f} min" for k, v in walls.items()]
    total = sum(walls.values())
    return f"{total / 60:.1f} min in all ({', '.join(parts)})" if walls else "not recorded"


def page(meta: dict, summary: dict, figures: dict, notes: str, commands: str) -> str:
    """The results page (markdown)."""
    claims = spacing_claims(summary)
    claim_rows = "\n".join(
        f"| {c['spacing_cm']} cm | {'beats' if c['paper_beats'] else 'does not beat'} | {c['twin']} | "
        f"{'yes' if c['agree'] else 'no'} |"
        for c in claims
    )
    m = meta.get("machine", {})
    made_by = ", ".join(f"`{v}`" for v in meta["result_code_versions"])
    return f"""# The paper's protocol on the twin — {meta["label"]}

**{meta["label"]}.** {meta["models"]} models; methods {", ".join(meta["methods"])}; experiments
{", ".join(meta["experiments_done"])}.

![median error against spacing]({figures["spacing"]})
![random-TP CDF]({figures["random_tp_cdf"]})
![holes]({figures["holes"]})

## Every number beside the paper's

Errors are per test location (the mean over its test snapshots). "Median of each model": every
model's median over its test locations, then their mean ± standard deviation over the models of the
cell (the paper's figures' spread). "Pooled": each location's error averaged over the models of its
split, the splits of the cell pooled; its 95 % interval is a bootstrap over test locations within the
splits, and the verdicts are paired by location (`opencsi.core.stats`: `median_ci`, `paired`):
*better* when the interval of the difference lies below 0, *worse* above, else *not resolved*.

{markdown_table(summary)}

### Spacing: where the paper CNN beats the baseline (random-input), paper and twin

| spacing | the paper | the twin (pooled, paired) | agree |
|---|---|---|---|
{claim_rows}

{notes.strip()}

## The run

- label: {meta["label"]}
- commands:

{commands.strip()}

- code version: `{meta["code_version"]}` (results made by {made_by})
- features SHA-256: `{", ".join(s[:16] for s in meta["features_sha256"])}…`
- machine: {m.get("cpu")}, {m.get("cores")} cores visible, OMP_NUM_THREADS={m.get("omp_num_threads")},
  device {meta.get("device")}, precision {meta.get("precision", "fp32")}
- wall time: {_wall(meta)}
- data: [`protocol.npz`](protocol.npz) (`opencsi.experiments.protocol.load_results`), the numbers as
  JSON in [`numbers.json`](numbers.json)
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--notes", default=None)
    ap.add_argument("--commands", default=None)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    a, meta = load_results(args.results)
    summary = summarize(a)
    figures = all_figures(a, out, meta["label"])
    write_json(summary, meta, out / "numbers.json")
    notes = Path(args.notes).read_text() if args.notes else ""
    commands = Path(args.commands).read_text() if args.commands else ""
    tmp = out / ".README.md.partial"
    tmp.write_text(page(meta, summary, figures, notes, commands))
    os.replace(tmp, out / "README.md")
    if Path(args.results).resolve() != (out / "protocol.npz").resolve():
        shutil.copyfile(args.results, out / ".protocol.npz.partial")
        os.replace(out / ".protocol.npz.partial", out / "protocol.npz")
    print(json.dumps(spacing_claims(summary)))
    print(f"{meta['label']}: page in {out / 'README.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
