"""Seed corpus of the ifpc_tick fuzzer (tests/fuzz/fuzz_tick.c): a few valid and a few bad inputs per bundled folder.

    .venv/bin/python tests/fuzz/make_seeds.py           # (re)writes tests/fuzz/corpus/<folder>/<seed>
    .venv/bin/python tests/fuzz/make_seeds.py --check   # exit 1 if a committed seed differs from what it writes

The bytes follow the input format at the top of fuzz_tick.c. The field order comes from the X-macro lists of
runtime/c/ifpc.h (IFPC_REF_FIELDS, IFPC_GAINS_FIELDS) and the sizes from the folder's MANIFEST.json, so a seed stays
what it says when a field is added. Every seed is deterministic (no randomness). SEEDS[folder] maps a seed's name to
(bytes, expected status of each tick): "ok" is any status >= 0, "damped" IFPC_DAMPED, and the negative codes by name;
tests/fuzz/test_fuzz_tick.py runs each seed with IFPC_FUZZ_TRACE=1 and compares. Files named crash-* / regress-* in
a corpus folder are inputs the fuzzer found (README.md): kept as they are, not written here.
"""

from __future__ import annotations

import functools
import json
import re
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORPUS = Path(__file__).resolve().parent / "corpus"
FOLDERS = ["hrp2_sagittal", "talos_rf"]
STATUS = {"ok": None, "damped": 1, "bad_input": -1, "out_of_limits": -2, "bad_arg": -3, "not_ready": -4,
          "numeric": -5, "bad_model": -6}


@functools.lru_cache(maxsize=None)
def struct_fields(macro: str) -> list[tuple[str, str, str, list[str]]]:
    """(kind SCALAR/VECTOR/MATRIX, type, name, dims) of each field of an X-macro list of ifpc.h, in order."""
    text = (ROOT / "runtime" / "c" / "ifpc.h").read_text()
    lines = []
    for line in text[text.index(f"#define {macro}("):].splitlines()[1:]:
        lines.append(line)
        if not line.rstrip().endswith("\\"):
            break
    out = []
    for line in lines:
        line = re.sub(r"/\*.*?\*/", "", line)
        m = re.match(r"\s*(SCALAR|VECTOR|MATRIX)\((.*)\)", line.replace("\\", "").strip())
        if m:
            args = [a.strip() for a in m.group(2).split(",")]
            out.append((m.group(1), args[0], args[1], args[2:]))
    return out


@dataclass
class Model:
    name: str
    nj: int
    nt: int
    ne: int
    joint_names: list[str]
    ext_names: list[str]
    ext_joints: list[list[int]]

    @property
    def ne1(self) -> int:
        return max(self.ne, 1)

    def dim(self, token: str) -> int:
        return {"IFPC_NJ": self.nj, "IFPC_NT": self.nt, "IFPC_NE1": self.ne1}.get(token) or int(token)

    @property
    def foot(self) -> int:
        """The extremity the harness's second-foot mode 1 picks: the last one named *foot*, or -1."""
        feet = [e for e, n in enumerate(self.ext_names) if "foot" in n]
        return feet[-1] if feet else -1

    @property
    def free_joints(self) -> list[int]:
        """Joints in no extremity chain: the support leg (and any posture joint)."""
        used = {j for chain in self.ext_joints for j in chain}
        return [j for j in range(self.nj) if j not in used]


def load_model(folder: str) -> Model:
    robot = json.loads((ROOT / "generated" / folder / "MANIFEST.json").read_text())["robot"]
    ext = robot["extremities"]
    return Model(folder, robot["nj"], robot["nt"], robot["ne"], robot["joint_names"], [e["name"] for e in ext],
                 [e["joints"] for e in ext])


# -- codes of fuzz_tick.c ----------------------------------------------------------------------------------

def u8(v: int) -> bytes:
    return struct.pack("<B", v & 0xFF)


def i8(v: int) -> bytes:
    return struct.pack("<b", v)


# element codes
def e_base() -> bytes:
    return u8(0)


def e_frac(f: float) -> bytes:
    """lo + (hi - lo) f, f in [0, 1] on 16 bits."""
    return u8(1) + struct.pack("<H", round(f * 65535))


def e_nudge(k: int) -> bytes:
    """base + k/127 of 1 % of the range."""
    return u8(2) + i8(k)


def e_raw(x: float) -> bytes:
    return u8(3) + struct.pack("<d", x)


SPECIAL = {"0": 0, "-0": 1, "1": 2, "-1": 3, "nan": 4, "-nan": 5, "inf": 6, "-inf": 7, "dbl_max": 8, "1e300": 13,
           "-1e300": 14, "1e9": 18, "lo": 20, "hi": 21, "beyond_lo": 22, "beyond_hi": 23, "-base": 27, "0.5": 30,
           "2": 31}


def e_special(name: str) -> bytes:
    return u8(4) + u8(SPECIAL[name])


def e_beyond(upper: bool, k: int) -> bytes:
    """Beyond lo (or hi) by k/127 of 1 % of the range; k = 0: exactly lo / hi."""
    return u8(6) + u8((k << 1) | int(upper))


# field codes (reals)
KEEP = u8(0)


def f_each(codes: list[bytes]) -> bytes:
    return u8(1) + b"".join(codes)


def f_nudge(ks: list[int]) -> bytes:
    """Each element base + k/127 of 5 % of its range."""
    return u8(2) + b"".join(i8(k) for k in ks)


def f_one(index: int, code: bytes) -> bytes:
    return u8(3) + u8(index) + code


def f_spread(fs: list[int]) -> bytes:
    """Each element lo + (hi - lo) f/255."""
    return u8(4) + b"".join(u8(f) for f in fs)


def f_same(code: bytes) -> bytes:
    return u8(5) + code


# int codes
I_KEEP, I_ZERO, I_ONE, I_TOGGLE = u8(0), u8(1), u8(2), u8(3)


def i_small(v: int) -> bytes:
    return u8(4) + i8(v)


# pose codes
P_KEEP = u8(0)


def p_move(rot: tuple[int, int, int], trans: tuple[int, int, int]) -> bytes:
    """base * (rotation vector rot/127 * 0.1 rad, translation trans/127 * 0.05 m)."""
    return u8(1) + b"".join(i8(v) for v in (*rot, *trans))


def p_tweak(index: int, k: int) -> bytes:
    """base with element `index` plus k 2^-24 (|k| > 16: beyond the 1e-6 rigidity tolerance)."""
    return u8(3) + u8(index) + i8(k)


def p_near_pi(axis: tuple[int, int, int], k: int) -> bytes:
    return u8(5) + b"".join(i8(v) for v in axis) + u8(k)


# -- inputs ----------------------------------------------------------------------------------------------

def header(ticks: int, foot: int = 0, dt: int = 0, decoded_reset: bool = False) -> bytes:
    assert 1 <= ticks <= 8
    return u8((ticks - 1) | foot << 3 | dt << 5 | (0x80 if decoded_reset else 0))


class Tick:
    """One tick record; every field kept unless set (by name, as in ifpc.h)."""

    NULL = {"st": 0, "g": 1, "theta": 2, "dtheta": 3, "ref": 4, "out": 5}

    def __init__(self, model: Model, base_pose: int = 0, reset: bool = False, null: str | None = None):
        self.model = model
        self.flags = base_pose | (4 if reset else 0) | (0 if null is None else 8 | self.NULL[null] << 4)
        self.theta = KEEP
        self.dtheta = KEEP
        self.pose = P_KEEP
        self.ref: dict[str, bytes] = {}
        self.gains: dict[str, bytes] = {}

    def keep(self, kind: str, type_: str, dims: list[str], name: str) -> bytes:
        if type_ != "ifpc_real":
            return I_KEEP
        if "pose" in name and dims[-1] == "16":  # one pose code per row, as fuzz_tick.c
            return P_KEEP * self.model.dim(dims[0])
        return KEEP

    def encode(self) -> bytes:
        out = u8(self.flags) + self.theta + self.dtheta
        if self.flags & 3 >= 2:
            out += self.pose
        for macro, values in (("IFPC_REF_FIELDS", self.ref), ("IFPC_GAINS_FIELDS", self.gains)):
            fields = struct_fields(macro)
            names = {f[2] for f in fields}
            assert set(values) <= names, set(values) - names
            for kind, type_, name, dims in fields:
                out += values.get(name, self.keep(kind, type_, dims, name))
        return out


def seeds(model: Model) -> dict[str, tuple[bytes, list[str]]]:
    nj, nt = model.nj, model.nt
    s: dict[str, tuple[bytes, list[str]]] = {}

    def tick(**kw) -> Tick:
        return Tick(model, **kw)

    def lean(t: Tick, k: int) -> Tick:
        """The com reference k/127 of 1 % of 0.2 m_T (2 mm at k = 127) ahead of the measured one (iiQ row x)."""
        t.ref["iiQ"] = f_one(0, e_nudge(k))
        return t

    # valid inputs (status >= 0), single support
    s["ok_hold"] = (header(1) + tick().encode(), ["ok"])
    s["ok_lean_8_ticks"] = (header(8) + b"".join(lean(tick(base_pose=1 if i % 2 else 0), 127).encode()
                                                 for i in range(8)), ["ok"] * 8)
    t = lean(tick(base_pose=2), -100)
    t.pose = p_move((3, -2, 1), (2, 0, -1))
    t.ref["Q"] = f_nudge([(17 * i) % 41 - 20 for i in range(nt)])
    t.ref["iQ"] = f_nudge([(29 * i) % 31 - 15 for i in range(nt)])
    t.ref["ext_pose"] = b"".join(p_move((5, 0, -5), (10, -10, 5)) for _ in range(model.ne1))
    t.ref["ext_vel"] = f_nudge([(7 * i) % 15 - 7 for i in range(model.ne1 * nt)])
    t.ref["posture"] = f_nudge([(11 * i) % 21 - 10 for i in range(nj)])
    s["ok_targets_base_pose"] = (header(2) + t.encode() + tick(base_pose=1).encode(), ["ok", "ok"])
    t = lean(tick(), 60)
    t.gains["kF_v"] = f_nudge([(13 * i) % 51 - 25 for i in range(nt)])
    t.gains["kP_p"] = f_nudge([(5 * i) % 41 - 20 for i in range(model.ne1 * nt)])
    t.gains["kJ_v"] = f_spread([(37 * i + 40) % 200 for i in range(nj)])
    t.gains["integrate_measured"] = I_ONE
    t.gains["inertia_weighted"] = I_ZERO
    t.gains["limit_weight"] = f_one(0, e_frac(0.5))
    s["ok_gains_perturbed"] = (header(3) + t.encode() + lean(tick(), 60).encode() + lean(tick(), 60).encode(),
                               ["ok"] * 3)
    reset_state = f_spread([100 + (53 * i) % 56 for i in range(nj)]) + f_nudge([(19 * i) % 61 - 30 for i in range(nj)])
    s["ok_decoded_reset"] = (header(2, dt=1, decoded_reset=True) + reset_state + tick().encode() + tick().encode(),
                             ["ok", "ok"])
    t = tick()
    t.ref["ext_pose"] = b"".join(p_near_pi((1, 2, 3), 0) for _ in range(model.ne1))
    s["ok_ext_target_rotated_pi"] = (header(1) + t.encode(), ["ok"])
    # the straight support leg: IFPC_DAMPED (every joint in no extremity chain at 0)
    straight = f_each([e_special("0") if j in model.free_joints else e_base() for j in range(nj)])
    t = tick(reset=True)
    t.theta = straight
    s["damped_straight_leg"] = (header(2) + t.encode() + lean(tick(), 127).encode(), ["damped", "damped"])

    # double support (a model with a foot extremity)
    if model.foot >= 0:
        def phase(t: Tick, code: bytes) -> Tick:
            t.ref["phase"] = code
            return t
        s["ok_double_support"] = (header(4, foot=1) + phase(lean(tick(), 100), I_ONE).encode()
                                  + b"".join(phase(lean(tick(), 100), I_KEEP).encode() for _ in range(3)),
                                  ["ok"] * 4)
        t = phase(lean(tick(base_pose=1), 80), I_ONE)
        t.gains["kC_p"] = f_same(e_frac(0.25))
        s["ok_single_double_single"] = (header(5, foot=1) + lean(tick(), 80).encode() + t.encode()
                                        + phase(lean(tick(), 80), I_KEEP).encode()
                                        + phase(lean(tick(), 80), I_ZERO).encode() + lean(tick(), 80).encode(),
                                        ["ok"] * 5)
        t = phase(tick(), I_ONE)
        t.theta = straight
        s["damped_double_straight_leg"] = (header(1, foot=1) + t.encode(), ["damped"])

    # bad inputs (status < 0), some after valid ticks so that the memory is not the reset one
    t = tick()
    t.theta = f_one(0, e_special("nan"))
    s["bad_nan_theta"] = (header(1) + t.encode(), ["bad_input"])
    t = tick()
    t.dtheta = f_one(nj - 1, e_special("-inf"))
    s["bad_inf_dtheta_after_ticks"] = (header(3) + lean(tick(), 127).encode() * 2 + t.encode(),
                                       ["ok", "ok", "bad_input"])
    t = tick()
    t.theta = f_one(1, e_beyond(True, 127))
    s["bad_theta_beyond_limit"] = (header(2) + lean(tick(), 127).encode() + t.encode(), ["ok", "out_of_limits"])
    t = tick()
    t.ref["phase"] = i_small(5)
    s["bad_phase"] = (header(1) + t.encode(), ["bad_arg"])
    t = tick()
    t.ref["phase"] = I_ONE
    s["bad_double_without_foot"] = (header(1) + t.encode(), ["bad_arg"])
    t = tick(base_pose=2)
    t.pose = p_tweak(0, 127)
    s["bad_base_pose_not_rigid"] = (header(1) + t.encode(), ["bad_input"])
    t = tick()
    t.ref["ext_pose"] = p_tweak(5, -100) + P_KEEP * (model.ne1 - 1)
    s["bad_ext_pose_not_rigid"] = (header(2) + lean(tick(), 127).encode() + t.encode(), ["ok", "bad_input"])
    t = tick()
    t.gains["rcond_support"] = f_one(0, e_special("1"))
    s["bad_gain_rcond"] = (header(1) + t.encode(), ["bad_arg"])
    t = tick()
    t.gains["kJ_p"] = f_one(nj // 2, e_special("nan"))
    s["bad_gain_nan"] = (header(1) + t.encode(), ["bad_arg"])
    s["bad_dt_zero_not_ready"] = (header(2, dt=3) + e_special("0") + tick().encode() * 2,
                                  ["not_ready", "not_ready"])
    t = tick(reset=True)
    t.theta = f_one(0, e_special("inf"))
    s["bad_failed_reset_not_ready"] = (header(2) + lean(tick(), 127).encode() + t.encode(), ["ok", "not_ready"])
    # ifpc_reset: IFPC_NUMERIC (the momentum overflows; not in ifpc.h's list for ifpc_reset), so not ready
    s["bad_reset_numeric_not_ready"] = (header(1, decoded_reset=True) + KEEP + f_one(0, e_special("dbl_max"))
                                        + tick().encode(), ["not_ready"])
    if model.ne > 1:
        # a hand as the second foot: its chain shares the torso with the other hand
        s["bad_model_hand_as_foot"] = (header(1, foot=2) + u8(0) + tick().encode(), ["not_ready"])
    # one NULL argument: IFPC_BAD_ARG, nothing changed; with st given, out keeps the last valid references (known
    # bug 4 of README.md for g, theta, dtheta and ref)
    s["bad_null_state_and_out"] = (header(3) + lean(tick(), 127).encode() + tick(null="st").encode()
                                   + tick(null="out").encode(), ["ok", "bad_arg", "bad_arg"])
    s["bad_null_gains_after_tick"] = (header(2) + lean(tick(), 127).encode() + tick(null="g").encode(),
                                      ["ok", "bad_arg"])
    # finite but huge: a solve or an output overflows (the regression of the first fuzzer crash, README.md)
    t = tick()
    t.dtheta = f_one(nj // 2, e_special("-1e300"))
    s["numeric_huge_dtheta"] = (header(2) + lean(tick(), 127).encode() + t.encode(), ["ok", "numeric"])
    t = tick()
    t.ref["Q"] = f_same(e_special("dbl_max"))
    s["numeric_huge_wrench"] = (header(1) + t.encode(), ["numeric"])
    t = tick()
    t.ref["Q"] = f_one(0, e_special("1e300"))
    s["ok_huge_finite_wrench"] = (header(1) + t.encode(), ["ok"])  # theta_ref about 1e295: finite, so valid
    return s


SEEDS = {folder: seeds(load_model(folder)) for folder in FOLDERS}


def main(argv: list[str]) -> int:
    check = "--check" in argv
    bad = 0
    for folder, table in SEEDS.items():
        d = CORPUS / folder
        d.mkdir(parents=True, exist_ok=True)
        for name, (data, _) in table.items():
            path = d / name
            if check:
                if not path.is_file() or path.read_bytes() != data:
                    print(f"{path.relative_to(ROOT)}: differs from make_seeds.py", file=sys.stderr)
                    bad = 1
            else:
                path.write_bytes(data)
        stale = [p.name for p in d.iterdir() if p.name not in table and not p.name.startswith(("crash-", "regress-"))]
        for name in stale:
            if check:
                print(f"{(d / name).relative_to(ROOT)}: not a seed of make_seeds.py", file=sys.stderr)
                bad = 1
            else:
                (d / name).unlink()
    return bad


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
