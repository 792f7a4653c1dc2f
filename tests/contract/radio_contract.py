"""The radio contract: the same assertions for every radio (the channel twin's, the srsue driver, ...).

A radio's test file subclasses :class:`RadioContract` and provides a ``radio`` fixture: an open
:class:`~opencsi.parts.radio.Radio` ready to record (a twin's radio standing on the contract floor).
"""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.errors import LifecycleError
from opencsi.parts.radio import Radio
from opencsi.testing import check_radio

#: subframes per recording in these cases: a few tens of ms of a real UE
N_SUBFRAMES = 40


class RadioContract:
    """Subclass and provide a ``radio`` fixture."""

    def test_the_checker_passes(self, radio: Radio, tmp_path) -> None:
        check_radio(radio, n_subframes=N_SUBFRAMES, out_dir=tmp_path)

    def test_a_recording_parses_into_measurements_of_four_ports(self, radio: Radio, tmp_path) -> None:
        from opencsi.formats.srsfiles import assemble_csi, parse_ce

        rec = radio.record(N_SUBFRAMES, tmp_path / "stop", recording_id=7)
        ce = parse_ce(rec.ce_path)
        csi = assemble_csi(ce).csi()
        assert csi.ndim == 3 and csi.shape[1] == 4, csi.shape
        assert csi.shape[0] >= 0.9 * N_SUBFRAMES, f"{csi.shape[0]} measurements of {N_SUBFRAMES} subframes"
        assert csi.shape[2] in (400, 1200), f"{csi.shape[2]} subcarriers per port"
        assert np.isfinite(csi).all()
        # every port of every measurement estimated somewhere (a reduced-CRS subframe only in the middle)
        assert (np.abs(csi) > 0).any(axis=2).all()

    def test_recording_takes_a_millisecond_of_the_rig_clock_per_subframe(
        self, radio: Radio, tmp_path
    ) -> None:
        rec = radio.record(N_SUBFRAMES, tmp_path / "stop")
        took_s = rec.t_end_s - rec.t_start_s
        assert took_s >= 0.9 * N_SUBFRAMES * 1e-3, f"{N_SUBFRAMES} subframes took {took_s * 1e3:.1f} ms"

    def test_a_closed_radio_refuses_to_record(self, radio: Radio, tmp_path) -> None:
        radio.close()
        radio.close()
        with pytest.raises(LifecycleError):
            radio.record(N_SUBFRAMES, tmp_path / "stop")
