"""The support exchange (runtime/c/ifpc.h: ifpc_export, ifpc_import; Controller.export_handover, import_handover).

A controller on talos_rf ticks in single then double support; its memory is exported about the new support frame
(the left sole, from its own kinematics, and a generic rigid pose) and checked against the transport computed here
in numpy: linear rows l' = R^T l, angular rows L' = R^T (L - p x l), for the momentum of the last tick (eq. 4), its
integral (eq. 5) and the integral of eq. 20's iiQ error. The transport is checked against the folder rooted at the
second foot too (talos_rf_second: its momentum about the left sole, computed from its own derivation). The
handover is imported into another instance (talos_rf_second when it is committed, else a second talos_rf
controller), whose next tick sums on from the handed-over integrals and integrates from the handed-over
references; an exchange with the identity pose is the identity, and there and back (T, then T^-1) too.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from bundled import REPO

from ifpc.runtime.controller import Controller, ControllerError, Handover, Phase, Status

TALOS = REPO / "generated" / "talos_rf"
SECOND = REPO / "generated" / "talos_rf_second"
HRP2 = REPO / "generated" / "hrp2_sagittal"
HAVE_SECOND = (SECOND / "MANIFEST.json").is_file()
JOINT_FIELDS = ("theta_meas", "theta_ref", "dtheta_ref", "ddtheta_ref", "tau")
ROW_FIELDS = ("h_prev", "int_h", "iii_err")


def transport(pose: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A 6-row momentum-like quantity about the origin of S, S axes -> about the origin p of S', S' axes (pose of S' in S)."""
    R, p = pose[:3, :3], pose[:3, 3]
    v, w = x[:3], x[3:]
    return np.concatenate([R.T @ v, R.T @ (w - np.cross(p, v))])


def transport_planar(pose: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The same in the sagittal plane, rows (x z pitch): the 6-row map on (x 0 z 0 pitch 0)."""
    full = np.zeros(6)
    full[[0, 2, 4]] = x
    return transport(pose, full)[[0, 2, 4]]


def rigid(rng, planar: bool = False) -> np.ndarray:
    """A random rigid transform (a rotation about y and a translation in x, z if planar)."""
    T = np.eye(4)
    if planar:
        a = rng.uniform(-0.5, 0.5)
        T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
        T[[0, 2], 3] = rng.uniform(-0.3, 0.3, 2)
    else:
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        T[:3, :3] = q * np.sign(np.linalg.det(q))
        T[:3, 3] = rng.uniform(-0.3, 0.3, 3)
    return T


def drive(ctl: Controller, phases, rng, theta=None, dtheta=None):
    """Ticks with perfect tracking (the measured state is the previous references) and references off the held ones
    (constant offsets on Q, iQ and iiQ, so that the errors and the integrals of eq. 20 grow); the last TickResult
    and the measured state of that tick."""
    offsets = [rng.normal(0.0, s, ctl.nt) for s in (5.0, 0.5, 0.01)]
    res = None
    for ph in phases:
        if res is not None:
            theta, dtheta = res.theta_ref, res.dtheta_ref
        ref = ctl.hold_reference()
        ref.Q, ref.iQ, ref.iiQ = ref.Q + offsets[0], ref.iQ + offsets[1], ref.iiQ + offsets[2]
        res = ctl.tick(theta, dtheta, ref, phase=ph)
        assert res.ok, res.status
    return res, theta, dtheta


@pytest.fixture(scope="module")
def moved():
    """talos_rf after 4 single- and 6 double-support ticks from a perturbed posture: (controller, last result, theta,
    dtheta of the last tick)."""
    ctl = Controller(TALOS)
    rng = np.random.default_rng(7)
    theta0 = np.clip(ctl.posture + rng.uniform(-0.05, 0.05, ctl.nj), ctl.theta_min, ctl.theta_max)
    ctl.reset(theta0, rng.normal(0.0, 0.05, ctl.nj))
    res, theta, dtheta = drive(ctl, [Phase.SINGLE] * 4 + [Phase.DOUBLE] * 6, rng, theta0, np.zeros(ctl.nj))
    return ctl, res, theta, dtheta


def exchange_pose(ctl: Controller, theta) -> np.ndarray:
    """The pose in S of the second foot (the new support frame), from the controller's own model."""
    return ctl.model.extremity_in_s(ctl.extremity_names[ctl.second_foot], theta)[0]


def assert_same(a: Handover, b: Handover, exact: bool = True, rtol: float = 1e-12):
    for f in fields(Handover):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if exact:
                np.testing.assert_array_equal(x, y, err_msg=f.name)
            else:
                np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * max(1.0, np.abs(y).max()), err_msg=f.name)
        else:
            assert x == y, f.name


# -- export ------------------------------------------------------------------------------------------------------

def test_export_is_the_memory(moved):
    """Without a pose (and with the identity) the handover is the controller's memory, as the last tick reported it."""
    ctl, res, theta, dtheta = moved
    h = ctl.export_handover()
    assert (h.nj, h.nt, h.phase) == (ctl.nj, ctl.nt, Phase.DOUBLE) and h.nj_max >= ctl.nj and h.magic != 0
    for name in ("theta_ref", "dtheta_ref", "ddtheta_ref", "tau"):
        np.testing.assert_array_equal(getattr(h, name), getattr(res, name), err_msg=name)
    np.testing.assert_array_equal(h.theta_meas, theta)
    np.testing.assert_array_equal(h.h_prev, res.iQ)                 # the momentum of the last tick
    np.testing.assert_array_equal(h.int_h[3:], res.iiQ[3:])         # eq. 5's angular rows are the integral of h
    np.testing.assert_array_equal(h.iii_err, res.iiiQ_err)          # eq. 20's third term
    assert np.abs(h.int_h).min() > 0 and np.abs(h.iii_err).min() > 0 and np.abs(h.h_prev).max() > 0.1
    assert_same(ctl.export_handover(np.eye(4)), h)


@pytest.mark.parametrize("which", ["second foot", "generic"])
def test_export_transports_about_the_new_support(moved, which):
    """The 6-row memory about the new support point, in its axes, as computed here; the joint memory is copied."""
    ctl, res, theta, dtheta = moved
    T = exchange_pose(ctl, theta) if which == "second foot" else rigid(np.random.default_rng(3))
    raw, h = ctl.export_handover(), ctl.export_handover(T)
    assert np.abs(T[:3, 3]).max() > 0.05
    for name in ROW_FIELDS:
        x = getattr(raw, name)
        np.testing.assert_allclose(getattr(h, name), transport(T, x), rtol=1e-13, atol=1e-13 * np.abs(x).max(), err_msg=name)
    for name in JOINT_FIELDS:
        np.testing.assert_array_equal(getattr(h, name), getattr(raw, name), err_msg=name)
    assert h.phase == raw.phase == Phase.DOUBLE


@pytest.mark.skipif(not HAVE_SECOND, reason="generated/talos_rf_second not committed yet")
def test_transport_is_the_second_folders_momentum():
    """The map of ifpc_export against the folder rooted at the left foot: for joint velocities that keep both feet
    on the ground, talos_rf_second's momentum about the left sole (its own derivation) is talos_rf's transported,
    and its CoM the transported point."""
    a, b = Controller(TALOS), Controller(SECOND)
    rng = np.random.default_rng(11)
    for _ in range(5):
        theta = np.clip(a.posture + rng.uniform(-0.1, 0.1, a.nj), a.theta_min, a.theta_max)
        T, J = a.model.extremity_in_s("left_foot", theta)
        _, s, vt = np.linalg.svd(J)
        dtheta = vt[np.sum(s > 1e-9):].T @ rng.normal(size=a.nj - np.sum(s > 1e-9))   # left foot still in S
        hA, hB = a.model.momentum(theta, dtheta), b.model.momentum(theta, dtheta)
        np.testing.assert_allclose(hB, transport(T, hA), atol=1e-12 * np.abs(hA).max())
        R, p = T[:3, :3], T[:3, 3]
        np.testing.assert_allclose(b.model.com(theta), R.T @ (a.model.com(theta) - p), atol=1e-14)


# -- import ------------------------------------------------------------------------------------------------------

def test_import_continues_the_memory(moved):
    """The other instance takes the handover as its memory and ticks on from it: its integrals sum on from the
    handed-over ones (trapezoidal h, eq. 5; eq. 20's third term) and its references integrate from the
    handed-over ones; in double support the closure holds."""
    ctl, res, theta, dtheta = moved
    T = exchange_pose(ctl, theta)
    h = ctl.export_handover(T)
    other = Controller(SECOND if HAVE_SECOND else TALOS)
    other.import_handover(h)
    assert_same(other.export_handover(), h)                       # imported as is
    ref = other.hold_reference()
    assert ref.phase == Phase.DOUBLE
    np.testing.assert_array_equal(ref.iiQ[3:], h.int_h[3:])
    np.testing.assert_allclose(ref.iiQ[:3], other.mass * other.model.com(h.theta_meas), rtol=1e-14)
    if HAVE_SECOND:   # the CoM in the new support frame
        R, p = T[:3, :3], T[:3, 3]
        np.testing.assert_allclose(ref.iiQ[:3] / other.mass, R.T @ (ctl.model.com(theta) - p), atol=1e-12)
    np.testing.assert_array_equal(ref.posture, h.theta_meas)
    ref.Q = ref.Q + 3.0
    out = other.tick(h.theta_ref, h.dtheta_ref, ref)
    assert out.ok and not (out.flags & 8), (out.status, out.flags)   # no phase switch: double support goes on
    dt = other.dt
    np.testing.assert_allclose(out.iiQ[3:], (h.int_h + 0.5 * dt * (h.h_prev + out.iQ))[3:], rtol=1e-13)
    np.testing.assert_allclose(out.iiiQ_err, h.iii_err + dt * (ref.iiQ - out.iiQ), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out.dtheta_ref, h.dtheta_ref + dt * out.ddtheta_ref, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(out.theta_ref, h.theta_ref + dt * out.dtheta_ref, rtol=1e-13, atol=1e-15)
    assert np.abs(out.closure_vel).max() < 1e-9
    if HAVE_SECOND:   # the new instance holds the right foot where it stands: the old support frame, T^-1 in S'
        np.testing.assert_allclose(other.model.extremity_in_s("first_foot", h.theta_meas)[0], np.linalg.inv(T), atol=1e-12)


def test_round_trip_is_the_identity(moved):
    """Exchanging with the identity pose into another controller of the same folder gives the same memory, and the
    same ticks after it, bit for bit; there (T) and back (T^-1) gives the memory back to rounding."""
    ctl, res, theta, dtheta = moved
    twin = Controller(TALOS)
    twin.import_handover(ctl.export_handover(np.eye(4)))
    assert_same(twin.export_handover(), ctl.export_handover())
    snap = ctl.snapshot()
    rng = np.random.default_rng(5)
    try:
        a, _, _ = drive(ctl, [Phase.DOUBLE] * 3 + [Phase.SINGLE] * 2, rng, res.theta_ref, res.dtheta_ref)
        b, _, _ = drive(twin, [Phase.DOUBLE] * 3 + [Phase.SINGLE] * 2, np.random.default_rng(5), res.theta_ref, res.dtheta_ref)
        for f in fields(a):
            np.testing.assert_array_equal(np.asarray(getattr(a, f.name)), np.asarray(getattr(b, f.name)), err_msg=f.name)
    finally:
        ctl.restore(snap)
    T = exchange_pose(ctl, theta)
    other = Controller(SECOND if HAVE_SECOND else TALOS)
    other.import_handover(ctl.export_handover(T))
    back = Controller(TALOS)
    back.import_handover(other.export_handover(np.linalg.inv(T)))
    assert_same(back.export_handover(), ctl.export_handover(), exact=False)


def test_planar_exchange():
    """hrp2_sagittal (rows x z pitch): a pose in the sagittal plane moves the memory by the planar map; a pose out
    of the plane is refused."""
    ctl = Controller(HRP2)
    rng = np.random.default_rng(2)
    ctl.reset(ctl.posture, rng.normal(0.0, 0.2, ctl.nj))
    drive(ctl, [Phase.SINGLE] * 6, rng, ctl.posture, np.zeros(ctl.nj))
    raw = ctl.export_handover()
    T = rigid(rng, planar=True)
    h = ctl.export_handover(T)
    for name in ROW_FIELDS:
        x = getattr(raw, name)
        assert x.shape == (3,)
        np.testing.assert_allclose(getattr(h, name), transport_planar(T, x), rtol=1e-13, atol=1e-13 * np.abs(x).max())
    with pytest.raises(ControllerError) as e:
        ctl.export_handover(rigid(rng))
    assert e.value.status == Status.BAD_INPUT


def test_exchange_errors(moved):
    ctl, res, theta, dtheta = moved
    fresh = Controller(TALOS)
    with pytest.raises(ControllerError) as e:
        fresh.export_handover()
    assert e.value.status == Status.NOT_READY
    bad = np.eye(4)
    bad[0, 0] = 1.1
    for pose, status in ((bad, Status.BAD_INPUT), (np.full((4, 4), np.nan), Status.BAD_INPUT)):
        with pytest.raises(ControllerError) as e:
            ctl.export_handover(pose)
        assert e.value.status == status
    with pytest.raises(ValueError):
        ctl.export_handover(np.eye(3))
    h = ctl.export_handover()
    hrp2 = Controller(HRP2)
    nope = Controller(TALOS, second_foot=None)
    cases = [(hrp2, h, Status.BAD_ARG),                                           # another model: nj, nt
             (nope, h, Status.BAD_ARG),                                           # double support, no second foot
             (fresh, Handover(**{**h.__dict__, "magic": 0}), Status.BAD_ARG),      # not written by ifpc_export
             (fresh, Handover(**{**h.__dict__, "phase": 5}), Status.BAD_ARG),
             (fresh, Handover(**{**h.__dict__, "int_h": np.full(6, np.inf)}), Status.BAD_INPUT),
             (fresh, Handover(**{**h.__dict__, "theta_meas": ctl.theta_max + 0.1}), Status.OUT_OF_LIMITS)]
    for target, hh, status in cases:
        with pytest.raises(ControllerError) as e:
            target.import_handover(hh)
        assert e.value.status == status
    # a failed import leaves the memory as it was: a ready controller keeps it, a fresh one stays not ready
    with pytest.raises(ControllerError) as e:
        fresh.export_handover()
    assert e.value.status == Status.NOT_READY
    before = ctl.export_handover()
    with pytest.raises(ControllerError):
        ctl.import_handover(Handover(**{**h.__dict__, "tau": np.full(ctl.nj, np.nan)}))
    assert_same(ctl.export_handover(), before)
    single = Handover(**{**h.__dict__, "phase": Phase.SINGLE})
    nope.import_handover(single)                      # single support needs no second foot
    assert nope.hold_reference().phase == Phase.SINGLE
