"""Where the project's assets live (the repository's ``assets/`` folder)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
ASSETS = REPO_ROOT / "assets"
CONFIGS = ASSETS / "configs"
DEFAULT_CONFIG = CONFIGS / "sim.toml"
