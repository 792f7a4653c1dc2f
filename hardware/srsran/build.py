"""Build srsRAN 4G ``release_23_11`` with the CSI-recording patch, into a cache keyed by tag and patch.

``opencsi srsran build --source DIR`` calls :func:`build`:

1. checks the Debian packages the build needs (``dpkg-query``) and names the missing ones;
2. checks that ``DIR`` holds srsRAN 4G ``release_23_11`` (the digests of the two files the patch and the
   cross-check rely on, :data:`SOURCE_DIGESTS`);
3. copies ``DIR`` (without ``.git`` and test data) to ``<cache>/<tag>-<patch hash>/src`` and applies
   ``opencsi-csi-log.patch`` there; ``DIR`` itself is never written;
4. configures only what the rig needs (no UHD/bladeRF/SoapySDR/Sidekiq/GUI/EPC; ZeroMQ linked in) and
   builds ``srsue`` and ``srsenb``;
5. compiles our two programs in ``crosscheck/`` against the patched PHY library;
6. writes ``build.json`` (inputs, times, binaries). A second call with the same inputs finds it and does
   nothing; a changed cross-check source rebuilds only step 5.

The cache root is ``$OPENCSI_SRSRAN_CACHE`` or ``~/.cache/opencsi/srsran``; :func:`find_build` (tests,
``[channel] estimator = "srsran"``, the ZeroMQ rehearsal) looks there, or at ``$OPENCSI_SRSRAN_BUILD``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from opencsi.errors import OpenCSIError

log = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
PATCH = HERE / "opencsi-csi-log.patch"
TOOLS_DIR = HERE / "crosscheck"
#: our programs built against the patched PHY: the 4-port eNodeB signal and the offline UE
TOOLS = ("opencsi-enbtx", "opencsi-ue-offline")
TAG = "release_23_11"
#: sha256 of files the patch and the cross-check depend on, at the tag (git archive release_23_11)
SOURCE_DIGESTS = {
    "lib/src/phy/ue/ue_dl.c": "5b7585cddcb3f7645905593b76812b07f46df663acf61d0b2c7fbd9a4ab4c09c",
    "lib/src/phy/ch_estimation/chest_dl.c": (
        "5fa7de5d1f57bca3e7dbaf67f209be32ad16d9b519d45ef063c4e1c0d7364492"
    ),
}
#: the Debian packages the build needs (srsRAN 4G's README, "Build Instructions", plus ZeroMQ)
DEBIAN_PACKAGES = (
    "build-essential",
    "cmake",
    "libfftw3-dev",
    "libmbedtls-dev",
    "libboost-program-options-dev",
    "libconfig++-dev",
    "libsctp-dev",
    "libzmq3-dev",
)
#: only what the rig needs: no SDR drivers but ZeroMQ (a USRP build adds UHD: docs/real-rig.md), no GUI,
#: no EPC (CSI needs no attach), the ZeroMQ radio linked in rather than loaded as a plugin
CMAKE_FLAGS = (
    "-DCMAKE_BUILD_TYPE=Release",
    "-DENABLE_UHD=OFF",
    "-DENABLE_BLADERF=OFF",
    "-DENABLE_SOAPYSDR=OFF",
    "-DENABLE_SKIQ=OFF",
    "-DENABLE_GUI=OFF",
    "-DENABLE_WERROR=OFF",
    "-DENABLE_RF_PLUGINS=OFF",
    "-DENABLE_SRSEPC=OFF",
)
TARGETS = ("srsue", "srsenb")
BINARIES = {"srsue": "srsue/src/srsue", "srsenb": "srsenb/src/srsenb"}
STAMP = "build.json"


class SrsranBuildError(OpenCSIError):
    """The build cannot run or failed (missing packages, wrong source, a failed step)."""


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def patch_hash() -> str:
    """The first 12 hex digits of the patch's sha256: half of the cache key."""
    return _sha256(PATCH)[:12]


def tools_hash() -> str:
    """sha256 over the cross-check programs' sources (rebuilds step 5 only when they change)."""
    h = hashlib.sha256()
    for p in sorted(TOOLS_DIR.glob("*.[ch]")):
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def cache_root() -> Path:
    """``$OPENCSI_SRSRAN_CACHE`` or ``~/.cache/opencsi/srsran``."""
    env = os.environ.get("OPENCSI_SRSRAN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "opencsi" / "srsran"


def build_dir(cache: Path | None = None) -> Path:
    """The folder of this tag and patch: ``<cache>/<tag>-<patch hash>``."""
    return (cache or cache_root()) / f"{TAG}-{patch_hash()}"


def missing_packages(packages: Sequence[str] = DEBIAN_PACKAGES) -> list[str]:
    """The Debian packages of ``packages`` that ``dpkg-query`` does not report installed ([] off Debian)."""
    if shutil.which("dpkg-query") is None:
        return []
    missing = []
    for name in packages:
        r = subprocess.run(["dpkg-query", "-W", "-f=${Status}", name], capture_output=True, text=True)
        if r.returncode != 0 or "install ok installed" not in r.stdout:
            missing.append(name)
    return missing


def check_source(source: Path) -> None:
    """Raise unless ``source`` is srsRAN 4G at :data:`TAG` (by :data:`SOURCE_DIGESTS`)."""
    if not (source / "CMakeLists.txt").is_file():
        raise SrsranBuildError(f"--source {source}: no CMakeLists.txt; give a clone of srsRAN 4G {TAG}")
    for rel, digest in SOURCE_DIGESTS.items():
        p = source / rel
        if not p.is_file():
            raise SrsranBuildError(f"--source {source}: {rel} missing; give a clone of srsRAN 4G {TAG}")
        if _sha256(p) != digest:
            raise SrsranBuildError(
                f"--source {source}: {rel} is not {TAG}'s (sha256 differs; already patched, or another "
                f"version): git clone --branch {TAG} https://github.com/srsran/srsRAN_4G"
            )


@dataclasses.dataclass(frozen=True)
class Build:
    """A finished build: its folder and the paths of its programs."""

    root: Path
    stamp: dict

    def binary(self, name: str) -> Path:
        """Path of ``srsue``, ``srsenb``, ``opencsi-enbtx`` or ``opencsi-ue-offline``."""
        return self.root / "bin" / name

    @property
    def build_s(self) -> float:
        return float(self.stamp.get("build_s", 0.0))


def _read_stamp(root: Path) -> dict | None:
    try:
        stamp = json.loads((root / STAMP).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    names = list(BINARIES) + list(TOOLS)
    if not all((root / "bin" / n).is_file() for n in names):
        return None
    return stamp


def find_build(cache: Path | None = None) -> Build | None:
    """The finished build of this patch: ``$OPENCSI_SRSRAN_BUILD`` if set, else the cache's; or None."""
    env = os.environ.get("OPENCSI_SRSRAN_BUILD")
    root = Path(env) if env else build_dir(cache)
    stamp = _read_stamp(root)
    if stamp is None or stamp.get("patch_sha256") != _sha256(PATCH):
        return None
    return Build(root, stamp)


HOW_TO_BUILD = (
    "build srsRAN 4G with the CSI patch: git clone --branch release_23_11 "
    "https://github.com/srsran/srsRAN_4G DIR && opencsi srsran build --source DIR (docs/real-rig.md)"
)


def _run(cmd: Sequence[str], cwd: Path, logf: Path, what: str, nice: int) -> None:
    full = (["nice", "-n", str(nice)] if nice and shutil.which("nice") else []) + list(cmd)
    with open(logf, "ab") as f:
        f.write(f"$ {' '.join(full)}\n".encode())
        f.flush()
        r = subprocess.run(full, cwd=cwd, stdout=f, stderr=subprocess.STDOUT)
    if r.returncode != 0:
        tail = logf.read_text(errors="replace").splitlines()[-15:]
        raise SrsranBuildError(f"{what} failed (exit {r.returncode}); log {logf}:\n" + "\n".join(tail))


def _prepare_source(source: Path, src: Path, logf: Path) -> None:
    """Copy ``source`` to ``src`` (no .git, no test data) and apply the patch, once."""
    if (src / ".opencsi-patched").is_file():
        return
    if src.exists():
        shutil.rmtree(src)
    shutil.copytree(source, src, ignore=shutil.ignore_patterns(".git", "*.data"), symlinks=True)
    _run(["patch", "-p1", "--forward", "-i", str(PATCH)], src, logf, "patch", 0)
    (src / ".opencsi-patched").write_text(_sha256(PATCH) + "\n")


def _compile_tools(root: Path, logf: Path, nice: int) -> None:
    """Compile :data:`TOOLS` against the patched static PHY library."""
    lib = root / "build" / "lib" / "src" / "phy" / "libsrsran_phy.a"
    inc = [f"-I{root / 'src' / 'lib' / 'include'}", f"-I{root / 'build' / 'lib' / 'include'}"]
    cc = shutil.which("cc") or "gcc"
    for name in TOOLS:
        src = TOOLS_DIR / f"{name.removeprefix('opencsi-').replace('-', '_')}.c"
        out = root / "bin" / name
        cmd = [
            cc,
            "-O2",
            "-std=gnu11",
            *inc,
            str(src),
            str(TOOLS_DIR / "common.c"),
            str(lib),
            "-lfftw3f",
            "-lstdc++",
            "-lm",
            "-lpthread",
            "-o",
            str(out),
        ]
        _run(cmd, root, logf, f"compiling {name}", nice)


def build(
    source: Path,
    *,
    cache: Path | None = None,
    jobs: int = 2,
    nice: int = 10,
    say: Callable[[str], None] = log.info,
) -> tuple[Build, bool]:
    """Build (or find) the patched srsue/srsenb and the cross-check programs.

    Args:
        source: a srsRAN 4G ``release_23_11`` source folder (read only).
        cache: the cache root (default :func:`cache_root`).
        jobs: parallel compile jobs (``make -j``).
        nice: niceness of the compile steps (0: none).
        say: where progress lines go.

    Returns:
        ``(build, did_work)``: ``did_work`` is False when the cache already held this build.
    """
    root = build_dir(cache)
    stamp = _read_stamp(root)
    if stamp is not None and stamp.get("tools_sha256") == tools_hash():
        return Build(root, stamp), False
    missing = missing_packages()
    if missing:
        raise SrsranBuildError(
            f"missing Debian packages: {' '.join(missing)} (apt-get install {' '.join(missing)})"
        )
    source = Path(source).resolve()
    check_source(source)
    root.mkdir(parents=True, exist_ok=True)
    logf = root / "build.log"
    t0 = time.perf_counter()
    if stamp is None:
        say(f"patching a copy of {source} in {root / 'src'}")
        _prepare_source(source, root / "src", logf)
        (root / "build").mkdir(exist_ok=True)
        say(f"configuring ({' '.join(CMAKE_FLAGS)})")
        _run(["cmake", str(root / "src"), *CMAKE_FLAGS], root / "build", logf, "cmake", nice)
        say(f"building {' '.join(TARGETS)} with make -j{jobs} (log {logf})")
        _run(["make", f"-j{jobs}", *TARGETS], root / "build", logf, "make", nice)
        (root / "bin").mkdir(exist_ok=True)
        for name, rel in BINARIES.items():
            shutil.copy2(root / "build" / rel, root / "bin" / name)
    say("compiling the cross-check programs")
    (root / "bin").mkdir(exist_ok=True)
    _compile_tools(root, logf, nice)
    elapsed_s = time.perf_counter() - t0
    new = {
        "tag": TAG,
        "patch_sha256": _sha256(PATCH),
        "tools_sha256": tools_hash(),
        "source": str(source),
        "cmake_flags": list(CMAKE_FLAGS),
        "targets": list(TARGETS),
        "jobs": jobs,
        "cpu_count": os.cpu_count(),
        "build_s": round(elapsed_s + (stamp or {}).get("build_s", 0.0), 1),
        "binaries": {n: str(root / "bin" / n) for n in (*BINARIES, *TOOLS)},
    }
    (root / STAMP).write_text(json.dumps(new, indent=2) + "\n")
    return Build(root, new), True
