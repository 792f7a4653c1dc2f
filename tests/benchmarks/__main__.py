"""Run every benchmark: ``python -m tests.benchmarks``."""

import importlib
import pkgutil
import sys
from pathlib import Path

status = 0
for info in sorted(pkgutil.iter_modules([str(Path(__file__).parent)]), key=lambda m: m.name):
    if info.name.startswith("bench_"):
        print(f"== {info.name}", flush=True)
        mod = importlib.import_module(f"tests.benchmarks.{info.name}")
        status |= int(mod.main([]) or 0)
sys.exit(status)
