"""Inputs that validate used to accept and run then crashed on, hung on, or silently
misread: each is now one line naming the field, exit status 2 from validate and from run,
and nothing written."""

import os

import pytest
import yaml

from mrisim.cli import main

# (id, a change to the small scenario's mapping or a function of its YAML text, what the
# message must name)
MAPPING_CASES = [
    ("fov-inf", lambda d: d["image"].update(fov_mm=float("inf")), "image.fov_mm"),
    ("fov-tiny", lambda d: d["image"].update(fov_mm=1e-300), "image.fov_mm"),
    ("spokes-float", lambda d: d["acquisition"].update(n_spokes=1e9), "acquisition.n_spokes"),
    ("spokes-huge", lambda d: d["acquisition"].update(n_spokes=10**9), "acquisition.n_spokes"),
    ("period-tiny", lambda d: d["tracker"].update(period_ms=1e-6), "would need about"),
    ("seed-huge", lambda d: d.update(seed=2**64 + 1), "seed"),
    ("n-string", lambda d: d["image"].update(n="64"), "image.n"),
    ("n-float", lambda d: d["image"].update(n=64.0), "image.n"),
    ("n-bool", lambda d: d["image"].update(n=True), "image.n"),
    ("sigma-inf", lambda d: d["tracker"].update(sigma_mm=float("inf")), "tracker.sigma_mm"),
    ("sigma-string", lambda d: d["tracker"].update(sigma_mm="0.1"), "tracker.sigma_mm"),
    ("latency-inf", lambda d: d["tracker"].update(latency_ms=float("inf")), "tracker.latency_ms"),
    ("period-inf", lambda d: d["tracker"].update(period_ms=float("inf")), "tracker.period_ms"),
    (
        "vector-length-inf",
        lambda d: d["tracker"].update(vector_length=float("inf")),
        "tracker.vector_length",
    ),
    (
        "points-identical",
        lambda d: d["tracker"].update(points_mm=[[10, 0, 0]] * 4, vectors=[]),
        "all at one place",
    ),
    (
        "points-collinear",
        lambda d: d["tracker"].update(points_mm=[[i, 2 * i, 0] for i in range(4)], vectors=[]),
        "collinear",
    ),
    (
        "points-coplanar",
        lambda d: d["tracker"].update(
            points_mm=[[0, 0, 0], [9, 0, 0], [0, 9, 0], [9, 9, 0]], vectors=[]
        ),
        "coplanar",
    ),
    (
        "point-nan",
        lambda d: d["tracker"].update(points_mm=[[0, 0, float("nan")], [1, 0, 0], [0, 1, 0]]),
        "tracker.points_mm",
    ),
    (
        "no-points-no-vectors",
        lambda d: d["tracker"].update(points_mm=[], vectors=[]),
        "no marker points and no orientation vectors",
    ),
    (
        "both-eps",
        lambda d: d.update(
            estimators=[{"kind": "hankel", "params": {"eps_mm": 0.2, "eps_sigma": 2.0}}]
        ),
        "give eps_sigma or eps_mm, not both",
    ),
    (
        "hankel-odd-window",
        lambda d: d.update(estimators=[{"kind": "hankel", "params": {"window": 11}}]),
        "estimators[0].params.window: must be even",
    ),
    (
        "os-system",
        lambda d: d.update(
            estimators=[{"kind": "os:system", "params": {"command": "touch HACKED"}}]
        ),
        "is not an estimator class",
    ),
    (
        "drift-leaves-the-bore",
        lambda d: d["motion"].append({"type": "drift", "rate_mm_per_s": [1e21, 0, 0]}),
        "motion: the head would move",
    ),
    (
        "drift-overflows",
        lambda d: d["motion"].append({"type": "drift", "rate_mm_per_s": [1e300, 1e300, 0]}),
        "motion: the head would move",
    ),
    (
        "ukf-nu-huge",
        lambda d: d.update(estimators=[{"kind": "ukf", "params": {"nu": 2.0**63}}]),
        "estimators[0].params.nu",
    ),
    ("name-dot", lambda d: d.update(name="."), "name"),
    ("name-parent", lambda d: d.update(name=".."), "name"),
]

TEXT_CASES = [
    ("duplicate-key", lambda t: t + "seed: 5\n", "duplicate key 'seed'"),
    ("deep", lambda t: t + "extra: " + "[" * 5000 + "]" * 5000 + "\n", "levels deep"),
    (
        "alias-bomb",
        lambda t: t.replace("estimators:", _BOMB + "estimators:"),
        "once its aliases are expanded",
    ),
]

_BOMB = "bomb0: &b0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"bomb{i + 1}: &b{i + 1} [{', '.join([f'*b{i}'] * 10)}]\n" for i in range(8)
)


def _check(tmp_path, path, needle, capsys):
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        assert main([*command, "--no-progress"] if command[0] == "run" else command) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert needle in err, err
        assert not (tmp_path / "o").exists() and not list(tmp_path.glob(".o*"))
    assert not (tmp_path / "HACKED").exists()


@pytest.mark.parametrize(
    ("change", "needle"), [c[1:] for c in MAPPING_CASES], ids=[c[0] for c in MAPPING_CASES]
)
def test_a_bad_mapping_is_refused_by_validate_and_run(
    tmp_path, small_scenario, write_yaml, capsys, monkeypatch, change, needle
):
    monkeypatch.chdir(tmp_path)
    change(small_scenario)
    _check(tmp_path, write_yaml(small_scenario), needle, capsys)


@pytest.mark.parametrize(
    ("edit", "needle"), [c[1:] for c in TEXT_CASES], ids=[c[0] for c in TEXT_CASES]
)
def test_a_bad_document_is_refused_by_validate_and_run(
    tmp_path, small_scenario, capsys, edit, needle
):
    path = tmp_path / "scenario.yaml"
    path.write_text(edit(yaml.safe_dump(small_scenario, sort_keys=False)))
    _check(tmp_path, path, needle, capsys)


@pytest.mark.parametrize(
    ("encode", "needle"),
    [
        (lambda t: t.encode("utf-16"), "not UTF-8 text"),
        (lambda t: os.urandom(64) + b"\xff\xfe\x00\x00", "not UTF-8 text"),
        (lambda t: b"seed: 1\x00\x01\x02\n", "not valid YAML"),
    ],
    ids=["utf-16", "binary", "nul-bytes"],
)
def test_a_file_that_is_not_utf8_yaml_is_one_line(tmp_path, small_scenario, capsys, encode, needle):
    path = tmp_path / "scenario.yaml"
    path.write_bytes(encode(yaml.safe_dump(small_scenario)))
    _check(tmp_path, path, needle, capsys)


def test_utf8_with_a_bom_reads_for_scenarios_and_traces(tmp_path, small_scenario, capsys):
    (tmp_path / "trace.csv").write_bytes(
        "\ufeff".encode()
        + b"t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n1,1,0,0,0,0,1\n"
    )
    small_scenario["motion"] = [{"type": "replay", "file": "trace.csv"}]
    path = tmp_path / "scenario.yaml"
    path.write_bytes("\ufeff".encode() + yaml.safe_dump(small_scenario).encode())
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err


#: Two plug-in classes beside the scenario that inherit one ``name`` ("first_sample").
TWINS = """
from plugin_estimator import FirstSample


class First(FirstSample):
    pass


class Second(FirstSample):
    pass
"""


def test_two_plugins_of_one_name_are_refused_before_one_replaces_the_other(
    tmp_path, small_scenario, write_yaml, capsys
):
    """Both classes are named "first_sample": a plug-in's label is its class's ``name``, so
    the two would share one entry of the results."""
    (tmp_path / "twin_plugins.py").write_text(TWINS)
    small_scenario["estimators"] = [
        {"kind": "twin_plugins:First"},
        {"kind": "twin_plugins:Second"},
    ]
    _check(
        tmp_path,
        write_yaml(small_scenario),
        "estimator names must be unique; repeated: first_sample",
        capsys,
    )
