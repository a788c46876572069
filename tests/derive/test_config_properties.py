"""Property-based tests of the config parser (hypothesis): random tables and random values must
never produce a traceback, only a parsed config or one ConfigError line naming the file."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ifpc.derive.config import ConfigError, load_config
from ifpc.derive.pipeline import derive

REPO = Path(__file__).resolve().parents[2]
HRP2_XML = REPO / "robots" / "hrp2_sagittal" / "hrp2_sagittal.xml"
GOOD = {
    "name": "bot", "model": str(HRP2_XML), "support_frame": "RF", "base_frame": "waist", "planar": True,
    "extremity": [{"name": "hand", "frame": "hand"}],
    "sole": {"x_front": 0.135, "x_back": -0.105, "y_left": 0.0685, "y_right": -0.0685},
    "posture": {"knee": 0.8},
}
KEYS = sorted(set(GOOD) | {"support_offset", "locked"})


# -- a TOML writer for arbitrary values (inline tables, quoted keys) --------------------------------
def _string(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F or 0xD800 <= ord(ch) <= 0xDFFF:
            out.append(f"\\u{ord(ch):04X}" if not 0xD800 <= ord(ch) <= 0xDFFF else "?")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_string(k)} = {_value(x)}" for k, x in v.items()) + "}"


def to_toml(table: dict) -> str:
    return "".join(f"{_string(k)} = {_value(v)}\n" for k, v in table.items())


scalars = st.one_of(st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True, allow_infinity=True),
                    st.booleans(), st.text(max_size=40))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(min_size=1, max_size=12), inner, max_size=4)), max_leaves=12)
keys = st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=20))

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _parse_or_refuse(tmp_path: Path, text: str | bytes, *, full: bool = False) -> None:
    path = tmp_path / "robot.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    try:
        derive(path, out=tmp_path / "out") if full else load_config(path)
    except ConfigError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(str(path)), msg


def test_writer_round_trips():
    table = {"a": [1, 2.5, "x\"\\\n"], "b": {"c": float("inf"), "d": True}}
    assert tomllib.loads(to_toml(table)) == table


@SETTINGS
@given(table=st.dictionaries(keys, values, max_size=8))
def test_random_tables(tmp_path, table):
    _parse_or_refuse(tmp_path, to_toml(table))


@SETTINGS
@given(key=st.sampled_from(KEYS), value=values)
def test_one_key_of_a_good_config_replaced(tmp_path, key, value):
    table = json.loads(json.dumps(GOOD))
    table[key] = value
    _parse_or_refuse(tmp_path, to_toml(table), full=True)


@SETTINGS
@given(sub=st.sampled_from(["sole", "posture", "extremity"]), key=keys, value=values)
def test_one_nested_value_replaced(tmp_path, sub, key, value):
    table = json.loads(json.dumps(GOOD))
    if sub == "extremity":
        table["extremity"][0][key] = value
    else:
        table[sub][key] = value
    _parse_or_refuse(tmp_path, to_toml(table), full=True)


@SETTINGS
@given(data=st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_random_bytes(tmp_path, data):
    _parse_or_refuse(tmp_path, data)
