"""Controller.tick_packed and the packed references of a whole run (Controller.reference_table,
ifpc.runtime.references.fill_reference_table / extremity_rows_in_base): the same C inputs, so the same
outputs to the bit, as Controller.tick with the Reference of controller_reference."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from ifpc.runtime import load
from ifpc.runtime.controller import Controller, Reference, TickResult, _phase
from ifpc.runtime.planning import scenario
from ifpc.runtime.references import controller_reference, extremity_rows_in_base, fill_reference_table

from test_controller import random_reference  # beside this file (pytest puts a test file's folder on sys.path)

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {"hrp2_sagittal": ROOT / "generated" / "hrp2_sagittal", "talos_rf": ROOT / "generated" / "talos_rf"}


@pytest.fixture(scope="module")
def float_hrp2(tmp_path_factory) -> Path:
    """hrp2_sagittal derived with --real float (the C structs hold floats)."""
    from ifpc import bundled
    from ifpc.derive.codegen import write_folder
    from ifpc.derive.pipeline import derive

    dest = tmp_path_factory.mktemp("float") / "hrp2_sagittal"
    write_folder(derive(bundled.config_path("hrp2_sagittal"), out=dest, real="float").files, dest)
    return dest


def _same(a: TickResult, b: TickResult) -> None:
    for f in fields(TickResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert type(x) is type(y), f.name
        if isinstance(x, np.ndarray):
            assert x.dtype == np.float64 and x.shape == y.shape and np.array_equal(x, y), f.name
            assert x.flags.writeable, f.name
        else:
            assert x == y, f.name


def _random_reference(c: Controller, rng) -> Reference:
    """test_controller's random reference, in double support half of the time when there is a second foot."""
    ref = random_reference(c, rng)
    ref.phase = "double" if c.second_foot is not None and rng.uniform() < 0.5 else "single"
    return ref


def _table_of(c: Controller, refs: list[Reference]):
    table = c.reference_table(len(refs))
    for k, r in enumerate(refs):
        for f in fields(Reference):
            v = getattr(r, f.name)
            table.fields[f.name][k] = _phase(v) if f.name == "phase" else v
    return table


def _check_packed_equals_tick(folder) -> None:
    a, b = Controller(folder), Controller(folder)
    rng = np.random.default_rng(3)
    theta0 = a.posture.copy()
    a.reset(theta0)
    b.reset(theta0)
    refs = [_random_reference(a, rng) for _ in range(6)]
    table = _table_of(b, refs)
    for k, ref in enumerate(refs):
        theta = np.clip(theta0 + rng.normal(0.0, 0.02, a.nj), a.theta_min, a.theta_max)
        dtheta = rng.normal(0.0, 0.2, a.nj)
        pose = a.model.base_pose(theta)[0] if k % 2 else None
        ra = a.tick(theta, dtheta, ref, base_pose=pose)
        rb = b.tick_packed(theta, dtheta, table.raw[k], base_pose=pose)
        _same(ra, rb)
        assert a.snapshot() == b.snapshot()
    # a bad input is refused before the tick, as tick() refuses it
    with pytest.raises(ValueError, match="theta"):
        b.tick_packed(theta0[:-1], theta0, table.raw[0])


@pytest.mark.parametrize("name", list(FOLDERS))
def test_tick_packed_is_tick(name):
    _check_packed_equals_tick(FOLDERS[name])


def test_tick_packed_is_tick_float(float_hrp2):
    _check_packed_equals_tick(float_hrp2)


@pytest.mark.parametrize("name", list(FOLDERS))
def test_read_raw_is_read(name):
    c = Controller(FOLDERS[name])
    c.reset(c.posture)
    res = c.tick(c.posture, np.zeros(c.nj), c.hold_reference())
    slow = c._read(c._out_c)
    fast = c._read_raw(c._out_c, c._out_fields)
    assert list(slow) == list(fast)
    for k in slow:
        assert type(slow[k]) is type(fast[k]), k
        assert np.array_equal(slow[k], fast[k]), k
    assert res.status == slow["status"]


@pytest.mark.parametrize("name", ["paper", "talos-one-foot"])
def test_reference_table_is_controller_reference(name):
    """Every tick's packed reference (time-only parts filled once, the S-frame extremities moved into B with the
    measured base at the tick) holds the same bytes as controller_reference's Reference written by tick()."""
    c = Controller(FOLDERS["hrp2_sagittal" if name == "paper" else "talos_rf"])
    model = load(c.folder)
    sc = scenario(name, model)
    ts = np.linspace(0.0, sc.duration, 9)
    refs = sc.sample_many(ts)
    table = c.reference_table(len(refs))
    in_s = fill_reference_table(table, refs, model)
    assert (name == "paper") == (not in_s)
    rng = np.random.default_rng(5)
    for k, ref in enumerate(refs):
        theta = sc.theta0 + rng.normal(0.0, 0.03, model.nj)
        pose, J = model.base_pose(theta)
        twist = J @ rng.normal(0.0, 0.3, model.nj)
        twist6 = twist if not model.planar else np.array([twist[0], 0.0, twist[1], 0.0, twist[2], 0.0])
        acc = None if k == 0 else rng.normal(0.0, 1.0, 6)
        for i in in_s:
            table.fields["ext_pose"][k, i], table.fields["ext_vel"][k, i], table.fields["ext_acc"][k, i] = \
                extremity_rows_in_base(ref.extremities[model.extremity_names[i]], pose, twist6, acc, model.planar)
        cref = controller_reference(ref, model, theta, base_pose=pose, base_twist=twist6, base_acc=acc)
        c._fill_ref(cref, None)
        assert np.array_equal(c._ref_c.raw, table.raw[k]), k
