"""The ``[channel]`` section: its keys are validated, and each fault can be switched off."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.config import ChannelConfig, parse_config
from opencsi.errors import ConfigError
from opencsi.twin.channel.twin import ChannelTwin


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("n_subcarriers", 500, "channel.n_subcarriers: must be one of 400, 1200"),
        ("torn_fraction", 1.5, "channel.torn_fraction: must be 0 ≤ x ≤ 1; got 1.5"),
        ("reduced_crs_fraction", -0.1, "reduced_crs_fraction"),
        ("write_buffer_bytes", 4094, "multiple of 4"),
        ("max_reflection_order", 20, "max_reflection_order"),
        ("pci", 600, "pci"),
        ("seed", -1, "seed"),
    ],
)
def test_a_bad_channel_value_is_a_config_error_that_names_the_section(key, value, match):
    with pytest.raises(ConfigError, match=match) as err:
        parse_config({"channel": {key: value}}, "test.toml")
    assert "channel" in str(err.value)


def test_an_unknown_channel_key_is_refused_with_a_suggestion():
    with pytest.raises(ConfigError, match="torn_fraction"):
        parse_config({"channel": {"torn_fractions": 0.1}}, "test.toml")


def test_the_faults_are_on_by_default_and_each_switches_off(tmp_path):
    cfg = ChannelConfig()
    assert cfg.reduced_crs and cfg.torn_records
    assert cfg.reduced_crs_fraction == 0.5 and 0 < cfg.torn_fraction < 0.01
    off = parse_config({"channel": {"reduced_crs": False, "torn_records": False}}, "t.toml").channel
    tw = ChannelTwin(off)
    chunk = tw.simulate(np.array([[2.0, 2.0]]), np.arange(1), 3000)
    assert not chunk.reduced.any()
    torn = tw.write_files(chunk, 0, tmp_path / "ce.txt", tmp_path / "else.txt", tmp_path / "info.txt")
    assert len(torn) == 0
    rec = np.frombuffer((tmp_path / "ce.txt").read_bytes(), "<f4").reshape(-1, 11)
    assert np.all(rec[:, 10] == 123.0)


# --- a built-in model's parameters are keys of [channel] (ImageSourceModel.Params, SionnaRtModel.Params)


def test_the_image_source_models_parameters_are_keys_of_the_channel_table():
    ch = parse_config({"channel": {"people": 3, "person_loss_db": 12, "snr_db": 25.0}}, "t.toml").channel
    assert ch.model == "image-source" and ch.snr_db == 25.0
    assert dict(ch.params) == {"people": 3, "person_loss_db": 12.0}


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ({"peeple": 3}, r"channel\.peeple: unknown key \(did you mean 'people'\?\); 'image-source' takes: "),
        ({"people": -1}, r"channel\.people: must be 0 ≤ x ≤ 100"),
        ({"people": "three"}, r"channel\.people: expected an integer"),
        ({"walking_speed_m_s": -1.0}, r"channel\.walking_speed_m_s: must be"),
        ({"blocking": 1}, r"channel\.blocking: expected a boolean"),
        ({"model": "sionna-rt", "max_dept": 3}, r"did you mean 'max_depth'\?\); 'sionna-rt' takes: "),
        ({"model": "sionna-rt", "scattering_coefficient": 2.0}, r"channel\.scattering_coefficient: must"),
    ],
)
def test_a_bad_built_in_model_parameter_is_a_config_error_naming_the_key(raw, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"channel": raw}, "t.toml")


def test_a_typo_of_a_channel_key_is_still_named_with_the_key():
    with pytest.raises(ConfigError, match=r"did you mean 'snr_db'\?.*known keys here: model, room"):
        parse_config({"channel": {"snr_dbb": 20.0}}, "t.toml")


@pytest.mark.parametrize("model", ["image-source", "sionna-rt"])
def test_the_declared_parameters_are_the_models_keyword_parameters_with_its_defaults(model):
    import dataclasses
    import inspect

    from opencsi.registry import load

    cls = load("channel", model)
    sig = inspect.signature(cls.__init__).parameters
    declared = {f.name: f.default for f in dataclasses.fields(cls.Params)}
    for name, default in declared.items():
        assert sig[name].kind is inspect.Parameter.KEYWORD_ONLY and sig[name].default == default, name
    # every keyword parameter is declared, but one a [channel] key shadows (never reaches the model)
    undeclared = {n for n, p in sig.items() if p.kind is inspect.Parameter.KEYWORD_ONLY} - set(declared)
    assert undeclared <= set(ChannelConfig.__dataclass_fields__), undeclared


def test_config_check_takes_people_under_the_built_in_name_and_refuses_a_bad_value(tmp_path, capsys):
    from opencsi.commands.cli import main

    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text('[channel]\nmodel = "image-source"\npeople = 4\nwalking_speed_m_s = 1.2\n')
    bad.write_text('[channel]\nmodel = "image-source"\npeople = 4\nwalking_speed_m_s = -1.2\n')
    assert main(["config", "check", str(good)]) == 0
    assert main(["config", "check", str(bad)]) == 2
    assert "channel.walking_speed_m_s" in capsys.readouterr().err


def test_generate_with_people_gives_a_map_whose_csi_differs_from_the_empty_room(tmp_path):
    from opencsi.commands.cli import main
    from opencsi.formats.store import RadioMapStore

    amps = {}
    for people in (0, 6):
        cfg = tmp_path / f"p{people}.toml"
        cfg.write_text(
            f'[channel]\nmodel = "image-source"\npeople = {people}\nperson_loss_db = 20.0\n'
            "[survey]\nsubframes_per_stop = 2\n[[floor.lines]]\npoints = [[1.0, 1.0], [1.2, 1.0]]\n"
        )
        out = tmp_path / f"p{people}.h5"
        assert main(["generate", "--config", str(cfg), "--out", str(out), "--workers", "1"]) == 0
        with RadioMapStore.open(out) as store:
            amps[people] = store.read().amplitude
    assert amps[0].shape == amps[6].shape
    assert not np.allclose(amps[0], amps[6])
