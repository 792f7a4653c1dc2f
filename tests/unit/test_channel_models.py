"""The channel seam: models through the registry, ``check_channel``, plugin models, every user wired."""

from __future__ import annotations

import dataclasses
import textwrap

import numpy as np
import pytest

from opencsi.config import ChannelConfig, Config, FloorConfig, LineConfig, SurveyConfig, load_config
from opencsi.errors import ConfigError
from opencsi.parts.plugins import PluginError
from opencsi.registry import make_channel, make_channel_model
from opencsi.testing import ContractError, check_channel
from opencsi.twin.channel.geometry import library_rooms
from opencsi.twin.channel.model import ImageSourceModel

PLUGIN = textwrap.dedent(
    '''
    import numpy as np
    from opencsi.twin.channel.model import ImageSourceModel

    class Scaled(ImageSourceModel):
        """The image-source channel with every port's gain raised by gain_db."""

        def __init__(self, room, channel, *, gain_db: float = 0.0):
            super().__init__(room, channel)
            self.scale = 10 ** (gain_db / 20)

        def frequency_response(self, positions_m, f_offset_hz, times_s=None):
            return super().frequency_response(positions_m, f_offset_hz, times_s) * self.scale

    class Noisy(ImageSourceModel):
        """Breaks the contract: a fresh random phase every call."""

        def frequency_response(self, positions_m, f_offset_hz, times_s=None):
            h = super().frequency_response(positions_m, f_offset_hz, times_s)
            return h * np.exp(2j * np.pi * np.random.random())
    '''
)


def _config(tmp_path, channel: str) -> Config:
    (tmp_path / "plug.py").write_text(PLUGIN, encoding="utf-8")
    path = tmp_path / "run.toml"
    path.write_text(
        "[floor]\nlines = [{points = [[1.0, 1.0], [1.05, 1.0]]}]\n[survey]\nstep_m = 0.01\n"
        f"subframes_per_stop = 3\n[channel]\n{channel}\n",
        encoding="utf-8",
    )
    return load_config(path, backend="sim")


@pytest.mark.parametrize("room", library_rooms())
def test_the_image_source_model_keeps_the_contract_in_every_room_of_the_library(room):
    cfg = dataclasses.replace(ChannelConfig(), room=room)
    model = make_channel_model(cfg)
    assert isinstance(model, ImageSourceModel) and model.room.name == room
    check_channel(model)


def test_a_model_that_is_not_deterministic_fails_the_check_naming_the_call(tmp_path):
    config = _config(tmp_path, 'model = "plug.py:Noisy"')
    with pytest.raises(ContractError, match="Noisy.*frequency_response.*not deterministic"):
        check_channel(make_channel(config).model)


def test_a_plugin_model_from_a_file_gets_its_table_keys_and_every_user_gets_it_through_the_registry(tmp_path):
    from opencsi.acquisition.generate import generate_map
    from opencsi.formats.store import RadioMapStore
    from opencsi.registry import make_rig

    config = _config(tmp_path, 'model = "plug.py:Scaled"\ngain_db = 6.0')
    twin = make_channel(config)
    assert type(twin.model).__name__ == "Scaled"
    check_channel(twin.model)
    ref = make_channel(
        dataclasses.replace(
            config, channel=dataclasses.replace(config.channel, model="image-source", params={})
        )
    )
    pos = np.array([[1.0, 1.0], [2.5, 2.0]])
    np.testing.assert_allclose(
        np.abs(twin.pilot_channel(pos)), 10**0.3 * np.abs(ref.pilot_channel(pos)), rtol=1e-5
    )
    out = generate_map(config, tmp_path / "m.h5", progress=False)  # opencsi generate
    with RadioMapStore.open(out["path"]) as store:
        assert store.provenance["config"]["channel"]["model"] == "plug.py:Scaled"
    rig = make_rig(dataclasses.replace(config, robot=dataclasses.replace(config.robot, url="sim://ideal")))
    try:  # the sim radio
        assert type(rig.radio.twin.model).__name__ == "Scaled"
    finally:
        rig.close()


def test_a_parameter_the_plugin_model_does_not_take_is_an_error_naming_the_key(tmp_path):
    config = _config(tmp_path, 'model = "plug.py:Scaled"\ngain = 6.0')
    with pytest.raises(PluginError, match=r"channel\.gain: not a parameter.*did you mean 'gain_db'"):
        make_channel(config)


def test_the_cli_names_a_bad_model_spec_and_exits_2_without_a_traceback(tmp_path, capsys):
    from opencsi.commands.cli import main

    config = _config(tmp_path, 'model = "plug.py:Nothing"')
    assert main(["generate", "--config", str(config.source), "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err
    assert "plug.py:Nothing" in err and "Traceback" not in err


def test_the_srsue_stand_in_and_the_amplitude_plot_build_their_channel_through_the_registry(
    tmp_path, monkeypatch
):
    from opencsi import registry
    from opencsi.plots.csi import plot_twin_amplitude_map

    calls = []
    real = registry.make_channel_model

    def spy(channel, **kw):
        calls.append(channel.model)
        return real(channel, **kw)

    monkeypatch.setattr(registry, "make_channel_model", spy)
    config = _config(tmp_path, 'model = "plug.py:Scaled"\ngain_db = 1.0')
    plot_twin_amplitude_map(config.channel, tmp_path / "a.png", step_m=1.0, config=config)
    assert calls == ["plug.py:Scaled"]
    from opencsi.twin import srsue

    monkeypatch.chdir(tmp_path)
    argv = [
        f"--twin.config={config.source}",
        "--twin.max_subframes=2",
        "--twin.realtime=false",
        "--twin.attach_s=0",
    ]
    assert srsue.main(argv) == 0
    assert calls[-1] == "plug.py:Scaled" and (tmp_path / "ce.txt").stat().st_size > 0


def test_small_config_keeps_the_default_room_dots():
    cfg = Config(
        floor=FloorConfig(lines=(LineConfig(points=((1.0, 1.0), (1.1, 1.0))),)),
        survey=SurveyConfig(step_m=0.01, subframes_per_stop=2),
    )
    twin = make_channel(cfg)
    assert [d.position_m.tolist() for d in twin.room.dots] == [[2.0, 1.75, 3.15], [3.0, 1.75, 3.15]]


def test_people_walking_through_the_room_make_the_channel_depend_on_the_recording_time():
    from opencsi.twin.channel.people import BODY_SIZE_M, People

    cfg = dataclasses.replace(
        ChannelConfig(), model="opencsi.twin.channel.model:ImageSourceModel", params={"people": 8}
    )
    model = make_channel_model(cfg)
    check_channel(model)
    pos = np.array([[2.5, 1.75, 0.15]] * 50)
    h = model.frequency_response(pos, np.array([0.0]), np.arange(50) * 14.5)
    assert np.ptp(np.abs(h[:, 0, 0])) > 0  # the same spot at other times differs
    still = make_channel_model(dataclasses.replace(cfg, params={}))
    np.testing.assert_allclose(
        np.ptp(np.abs(still.frequency_response(pos, np.array([0.0]), None)), axis=0), 0
    )
    people = People.draw(model.room, 3, seed=1, speed_m_s=1.2)
    p = people.positions(np.linspace(0, 3600, 500))
    assert (p >= people.lo_m - 1e-9).all() and (p <= people.hi_m + 1e-9).all()  # they stay in the room
    step = np.linalg.norm(np.diff(people.positions(np.array([10.0, 10.1])), axis=0), axis=-1)
    assert np.allclose(step, 0.12, atol=1e-9)  # 1.2 m/s
    assert BODY_SIZE_M[0] == 0.3 and BODY_SIZE_M[2] == 1.7


def test_sionna_rt_options_are_its_table_keys_and_a_typo_names_the_option(tmp_path):
    from opencsi.registry import check_config

    check_config(
        _config(tmp_path, 'model = "sionna-rt"\nmax_depth = 3\ndiffraction = true')
    )  # imports no Sionna
    # its options are declared (SionnaRtModel.Params): a typo is refused when the file is read
    with pytest.raises(ConfigError, match=r"channel\.max_dept: unknown key \(did you mean 'max_depth'\?\)"):
        check_config(_config(tmp_path, 'model = "sionna-rt"\nmax_dept = 3'))


def test_dwelling_people_stay_at_a_spot_for_minutes_and_do_not_depend_on_the_query_order():
    from opencsi.twin.channel.people import DwellingPeople

    lo, hi = np.zeros(2), np.array([10.0, 8.0])
    people = DwellingPeople(lo, hi, 10.0, 3, seed=4, speed_m_s=1.0, dwell_s=120.0)
    t = np.arange(0.0, 8 * 3600.0, 14.5)  # a working day of stops
    p = people.positions(t)
    assert (p >= lo - 1e-9).all() and (p <= hi + 1e-9).all()
    moved = np.linalg.norm(np.diff(p, axis=0), axis=-1) > 1e-9  # [stops - 1, people]
    assert 0.8 < 1 - moved.mean() < 0.97  # mostly standing still: a ~5 s walk every ~2 min
    again = DwellingPeople(lo, hi, 10.0, 3, seed=4, speed_m_s=1.0, dwell_s=120.0)
    late_first = np.concatenate([again.positions(t[1000:]), again.positions(t[:1000])])
    np.testing.assert_array_equal(np.concatenate([late_first[-1000:], late_first[:-1000]]), p)
    fine = people.positions(np.arange(0.0, 3600.0, 0.05))
    speed = np.linalg.norm(np.diff(fine, axis=0), axis=-1) / 0.05
    assert speed.max() == pytest.approx(1.0, rel=1e-6)  # walks at 1 m/s between spots
    model = make_channel_model(
        dataclasses.replace(
            ChannelConfig(),
            model="opencsi.twin.channel.model:ImageSourceModel",
            params={"people": 4, "dwell_s": 120.0},
        )
    )
    assert isinstance(model.people, DwellingPeople)
    check_channel(model)
