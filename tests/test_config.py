"""The one YAML loader reads numbers as YAML 1.2 says (config.parse_yaml)."""

from __future__ import annotations

import pytest

from mrisim.config import parse_yaml
from mrisim.run.builder import parse_scenario


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("0100", 100),  # YAML 1.1: octal 64
        ("007", 7),
        ("-12", -12),
        ("+3", 3),
        ("0o17", 15),
        ("0x1F", 31),
        ("1_000", "1_000"),  # YAML 1.1: 1000
        ("1:30", "1:30"),  # YAML 1.1: sexagesimal 90
        ("0b11", "0b11"),  # YAML 1.1: binary 3
        ("1e3", 1000.0),
    ],
)
def test_integers_are_yaml_1_2(text, value):
    got = parse_yaml(f"a: {text}\n", source="t.yaml")["a"]
    assert got == value and type(got) is type(value)


def test_n_spokes_with_a_leading_zero_is_decimal():
    data = parse_yaml(
        "name: z\nphantom: acr_slice1\nimage: {n: 32, fov_mm: 250.0}\n"
        "acquisition: {n_spokes: 0100, tr_ms: 5.0}\nestimators: [none]\n",
        source="t.yaml",
    )
    assert parse_scenario(data, source="t.yaml").acquisition.n_spokes == 100
