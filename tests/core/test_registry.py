"""The scenario registry (ifpc.registry): the bundled files load, extends merges, checks evaluate, notes fill,
and a malformed file is one line naming the file and key."""

from __future__ import annotations

import pytest

from ifpc import registry
from ifpc.runtime import load


def test_bundled_scenarios():
    assert registry.names() == ["one-foot", "paper", "talos-one-foot", "talos-walk", "walk"]
    assert registry.robots() == {"paper": "hrp2_sagittal", "talos-one-foot": "talos_rf"}
    assert registry.robots("walk") == {"talos-walk": "talos_rf"}
    assert registry.get("talos-walk").motion == registry.get("walk").motion
    talos, generic = registry.get("talos-one-foot"), registry.get("one-foot")
    # talos-one-foot extends one-foot: the motion tables merge, its own values win
    assert talos.motion["com_ellipse"] == generic.motion["com_ellipse"]
    assert talos.motion["scale"] == "fixed" and generic.motion["scale"] == "leg_length"
    assert talos.motion["halvings"] == 0 and generic.motion["halvings"] > 0
    assert "armature" in talos.sim["servo"] and "armature" not in generic.sim["servo"]


def test_reference_leg_length_is_hrp2s():
    """one-foot's reference length is the sagittal HRP-2's leg length by the same definition."""
    assert registry.get("one-foot").motion["reference_leg_length"] == pytest.approx(
        registry.leg_length(load("hrp2_sagittal")), abs=5e-4)


def test_check_evaluate():
    c = registry.Check(name="margin", metric="zmp.value", op=">=", value=0.01, factor=100.0, show="{:.1f} cm")
    assert c.evaluate({"zmp": {"value": 0.02}}, 18.0) == ("margin", True, "2.0 cm")
    assert c.evaluate({"zmp": {"value": 0.005}}, 18.0) == ("margin", False, "0.5 cm")
    assert c.evaluate({}, 18.0) == ("margin", False, "-")                       # absent: fails by default
    skip = registry.Check(name="x", metric="a", op="<", value=1.0, if_missing="skip", after=6.0)
    assert skip.evaluate({}, 18.0) is None and skip.evaluate({"a": 0.5}, 5.0) is None
    assert skip.evaluate({"a": 0.5}, 7.0)[1] is True


def test_lookup_and_fill():
    m = {"tracking": {"fx": {"0-12 s": {"rms": 0.25}}}, "zmp_peak": {"value": 0.0451}}
    assert registry.lookup(m, "tracking.fx.0-12 s.rms") == 0.25
    assert registry.fill("fx {tracking.fx.0-12 s.rms:.2f} N, peak {zmp_peak.value*100:.1f} cm", m) == "fx 0.25 N, peak 4.5 cm"
    assert registry.fill("{missing:.2f}", m) is None


@pytest.mark.parametrize("text, message", [
    ('name = "bad"\nplanar = false\nduration = 1.0\ndt = 0.005\ncolour = 1\n[sim.servo]\narmature_rule = 0.05\n', "colour: unknown key"),
    ('name = "bad"\nplanar = false\nduration = 1.0\ndt = 0.005\n[sim.servo]\nbandwidth_hz = 20.0\n', "sim.servo: give armature or armature_rule"),
    ('name = "bad"\nplanar = false\nduration = 1.0\ndt = 0.005\n[sim.servo]\narmature_rule = 0.05\n[[checks]]\nname = "c"\n'
     'metric = "m"\nop = "=="\nvalue = 1\n', r"checks\[0\]\.op"),
    ('name = "bad"\nextends = "nowhere"\n', "extends: no scenario 'nowhere'"),
])
def test_malformed_file_is_one_line(tmp_path, monkeypatch, text, message):
    (tmp_path / "bad.toml").write_text(text)
    monkeypatch.setattr(registry, "folder", lambda: tmp_path)
    registry._files.cache_clear()
    registry.get.cache_clear()
    try:
        with pytest.raises(registry.RegistryError, match=message) as err:
            registry.get("bad")
        assert len(str(err.value).splitlines()) == 1 and "bad.toml" in str(err.value)
    finally:
        registry._files.cache_clear()
        registry.get.cache_clear()
