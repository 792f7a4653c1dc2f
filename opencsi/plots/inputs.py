"""The figures of ``opencsi plot``: whatever can be drawn from a radio map folder, a store or a features file.

- a **radio map folder** (``opencsi survey``): the survey (floor, tape, true path, recorded stops), the raw
  CSI of one stop and the pipeline figures of its subframes;
- a **store** (``opencsi convert`` / ``import-release``): the raw CSI of one location and the map of each
  location's mean port-0 amplitude; the pipeline figures where the store holds raw CSI;
- a **features file** (``opencsi preprocess``): one location's features (amplitude and sanitised phase at
  the 39 points of each port) and the map of each location's mean port-0 feature amplitude.

Every function returns ``[(png, caption), ...]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from opencsi.errors import FormatError
from opencsi.formats.features import read_features
from opencsi.formats.radiomap import RadioMapFolder
from opencsi.formats.srsfiles import assemble_csi, parse_ce
from opencsi.formats.store import RadioMapStore
from opencsi.plots.csi import demo_figures, plot_amplitude_map, plot_csi_subframes
from opencsi.plots.pipeline import plot_pipeline, plot_store_location
from opencsi.plots.survey import plot_survey

Figures = list[tuple[Path, str]]


def kind_of(path: Path | str) -> str:
    """``"map"``, ``"store"`` or ``"features"``: what ``path`` is, from its contents."""
    path = Path(path)
    if path.is_dir():
        if not (path / "locations.json").is_file():
            raise FormatError(f"{path}: a folder without locations.json is not a radio map folder")
        return "map"
    if not path.is_file():
        raise FormatError(f"{path}: no such file or folder")
    import h5py  # heavy: loaded only when a file must be told apart

    try:
        with h5py.File(path, "r") as f:
            return "features" if "features" in f else "store"
    except OSError as exc:
        raise FormatError(
            f"{path}: not a radio map folder, a store or a features file (not HDF5: {exc})"
        ) from None


def _pick(ids: list[int], location: int | None, path: Path) -> int:
    if not ids:
        raise FormatError(f"{path}: holds no location to draw")
    if location is None:
        return int(sorted(ids)[len(ids) // 2])
    if location not in ids:
        raise FormatError(f"{path}: no location {location} (it has {len(ids)}, ids {min(ids)}..{max(ids)})")
    return location


def map_figures(map_dir: Path | str, out_dir: Path | str, *, location: int | None = None) -> Figures:
    """The survey, one stop's raw CSI and the pipeline figures of that stop."""
    map_dir, out = Path(map_dir), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    folder = RadioMapFolder.open(map_dir)
    figs: Figures = [
        (
            plot_survey(map_dir, out / "survey.png"),
            "The survey: tape, the true path where the twin knew it, and the recorded stops.",
        )
    ]
    loc = _pick(list(folder.locations()), location, map_dir)
    m = assemble_csi(parse_ce(folder.paths(loc).ce))
    x, y = folder.locations()[loc]
    where = f"stop {loc} at ({x / 100:.2f}, {y / 100:.2f}) m"
    figs.append(
        (
            plot_csi_subframes(
                m.csi(), out / "csi_subframes.png", tti=m.tti, title=f"{where}: raw estimates"
            ),
            f"Raw CSI of {where}: amplitude (dB) and unsanitised phase of its first subframes.",
        )
    )
    for p in plot_pipeline(m.amplitude[:10], m.phase[:10], out, title=f"{map_dir.name}, {where}"):
        figs.append((p, f"The preprocessing's {p.stem.split('_')[1]} stages on {where}'s subframes."))
    return figs


def store_figures(store_path: Path | str, out_dir: Path | str, *, location: int | None = None) -> Figures:
    """One location's raw CSI, the amplitude map and (raw stores) the pipeline figures."""
    store_path, out = Path(store_path), Path(out_dir)
    with RadioMapStore.open(store_path) as store:
        ids = [int(i) for i in store.locations().id]
        stage = store.stage
        loc = _pick(ids, location, store_path)
        snaps = store.location(loc)
    if location is None:
        figs = demo_figures(store_path, out)
    else:
        where = f"location {loc}"
        figs = [
            (
                plot_csi_subframes(snaps.csi(), out / "csi_subframes.png", tti=snaps.tti, title=where),
                f"Raw CSI of {where}: amplitude (dB) and unsanitised phase of its first subframes.",
            )
        ]
    if stage == "raw":
        for p in plot_store_location(store_path, loc, out):
            figs.append((p, f"The preprocessing's {p.stem.split('_')[1]} stages on location {loc}."))
    return figs


def features_figures(path: Path | str, out_dir: Path | str, *, location: int | None = None) -> Figures:
    """One location's features and the map of each location's mean port-0 feature amplitude."""
    path, out = Path(path), Path(out_dir)
    f = read_features(path)
    ids, first = np.unique(f.location_id, return_index=True)
    loc = _pick([int(i) for i in ids], location, path)
    rows = np.flatnonzero(f.location_id == loc)
    amp, phase = f.features[rows, 0], f.features[rows, 1]  # [n, 39, 4]
    csi = np.transpose(amp * np.exp(1j * phase), (0, 2, 1))  # [n, 4, 39]
    phase_rad = np.transpose(phase, (0, 2, 1))
    x, y = f.position_m[rows[0]]
    figs: Figures = [
        (
            plot_csi_subframes(
                csi,
                out / "features_location.png",
                title=f"location {loc} at ({x:.2f}, {y:.2f}) m: features",
                phase_rad=phase_rad,
                xlabel="point",
                row_name="snapshot",
            ),
            f"The features of location {loc}'s first snapshots: amplitude (dB) and sanitised phase at the "
            "39 points of each port.",
        )
    ]
    level = np.array([20 * np.log10(np.mean(f.features[f.location_id == i, 0, :, 0])) for i in ids])
    figs.append(
        (
            plot_amplitude_map(
                f.position_m[first], level, out / "features_amplitude_map.png",
                title="mean port-0 feature amplitude per location",
            ),
            "Mean port-0 feature amplitude (dB) of each location at its position.",
        )
    )  # fmt: skip
    return figs


def figures_of(path: Path | str, out_dir: Path | str, *, location: int | None = None) -> Figures:
    """The figures of whatever ``path`` is (see the module docstring)."""
    kind = kind_of(path)
    draw = {"map": map_figures, "store": store_figures, "features": features_figures}[kind]
    return draw(path, out_dir, location=location)
