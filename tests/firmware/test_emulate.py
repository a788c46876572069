"""firmware/emulate.py: one control tick of each bundled robot's float firmware image, run on an emulated
Cortex-M4F (unicorn), gives the outputs of the host float build within the float budget (docs/float.md, "The
runtime in float"); the instruction counting agrees with a per-instruction hook; the cycle rule is the one
docs/benchmarks.md "Microcontroller" states; the float tick calls no software double and fits a 5 ms period
at 168 MHz with room to spare.

Runs wherever arm-none-eabi-gcc and unicorn are installed; skipped only on a machine without them and outside
CI (CI sets $CI).
"""

from __future__ import annotations

import os
import sys

import pytest
from bundled import REPO

# the firmware tools are the package `firmware` of the checkout (not installed)
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from firmware.toolchain import have_toolchain, tool  # noqa: E402


def _missing(why: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{why} in CI", pytrace=False)
    pytest.skip(why, allow_module_level=True)


if not have_toolchain():
    _missing(f"{tool('gcc')} not installed (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
try:
    import unicorn  # noqa: F401
except ImportError:
    _missing("the unicorn emulator is not installed (pip install 'unicorn>=2.1.4,<2.2')")

from firmware import emulate as E  # noqa: E402

# theta_ref, emulated float tick vs host float tick: the one-tick float budget of docs/float.md (float vs double
# tick, 1e-6 rad). Measured: 6.0e-8 rad (hrp2_sagittal), 1.5e-8 rad (talos_rf): a few float ulps, from gcc's
# fused multiply-adds (vfma) on the target and newlib's sinf/cosf against glibc's.
FLOAT_TICK_BUDGET = 1e-6
# every other real output of ifpc_out_t, max |difference| relative to the field's max |host value|: the float
# tick's law budget (docs/float.md, 1e-4). Measured worst: 8.3e-6 (hrp2_sagittal, iiiQ_err, a one-tick integral),
# 7.5e-6 (talos_rf, iiiQ_err).
FLOAT_OUTPUT_BUDGET = 1e-4
# the double image against the host double build (the firmware loop's bound): 1.8e-16 measured
DOUBLE_OUTPUT_BUDGET = 1e-12
PERIOD_CYCLES_168 = 168e6 * E.PERIOD_S


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """emulate(robot, real) into one build folder per module, validated against UC_HOOK_CODE, cached."""
    build = tmp_path_factory.mktemp("emulate")
    cache = {}

    def get(robot: str, real: str = "float") -> E.Result:
        if (robot, real) not in cache:
            cache[(robot, real)] = E.emulate(robot, real, build, validate=True)
            print(E.text_report(cache[(robot, real)]))
        return cache[(robot, real)]

    return get


@pytest.mark.slow
def test_emulated_float_tick_equals_the_host_float_build(robot, runs):
    r = runs(robot)
    labels = [t.label for t in r.ticks]
    assert labels[:2] == ["single support", "single support, damped"], labels
    if robot == "talos_rf":   # a second foot: double support too
        assert labels[2:] == ["double support", "double support, damped"], labels
    for t in r.ticks:
        assert t.validated, t.label
        assert t.status == t.host_status and t.status >= 0, (t.label, t.status, t.host_status)
        assert (t.status == 1) == t.label.endswith("damped"), (t.label, t.status)
        assert t.diff["theta_ref"]["abs"] <= FLOAT_TICK_BUDGET, (t.label, t.diff["theta_ref"])
        worst = max(t.diff.items(), key=lambda kv: kv[1]["rel"])
        print(f"{robot} {t.label}: theta_ref max |diff| {t.diff['theta_ref']['abs']:.2e} rad, worst relative "
              f"output difference {worst[1]['rel']:.2e} ({worst[0]})")
        assert worst[1]["rel"] <= FLOAT_OUTPUT_BUDGET, (t.label, worst)


@pytest.mark.slow
def test_float_tick_runs_single_precision_and_fits_the_period(robot, runs):
    r = runs(robot)
    for t in r.ticks:
        assert t.instructions > 0 and "other" not in t.instr_by_class, t.instr_by_class
        assert not [f for f in t.functions if E.soft_double(f) or f in ("sin", "cos", "sqrt", "atan2")], sorted(t.functions)
        assert f"{r.name}_terms" in t.functions and f"{r.name}_ifpc_tick" in t.functions   # the runtime's names carry the prefix
        # the terms' share counts every part of the generated function (derive/emit.py splits long ones)
        assert E.helper_share(t, r.name)["terms"]["cycles"] >= t.functions[f"{r.name}_terms"]["cycles"] > 0
        assert t.cycles_low <= t.cycles <= t.cycles_high
        assert 0 < t.stack < E.STACK_SIZE
        # the float tick, every solve damped included, takes under half of a 5 ms period at 168 MHz
        assert t.cycles < 0.5 * PERIOD_CYCLES_168, (t.label, t.cycles)


@pytest.mark.slow
def test_emulated_double_tick_equals_the_host_double_build(runs):
    """hrp2_sagittal's double image: the host's results to rounding, through the software double helpers."""
    r = runs("hrp2_sagittal", "double")
    for t in r.ticks:
        assert t.validated and t.status == t.host_status >= 0
        assert max(d["rel"] for d in t.diff.values()) <= DOUBLE_OUTPUT_BUDGET, t.diff
        soft = sum(v["cycles"] for f, v in t.functions.items() if E.soft_double(f))
        assert soft > 0.5 * t.cycles, (soft, t.cycles)   # an M4F has no double FPU


def _insns(*lines):
    """Instructions laid out from 0x1000 in order: (mnemonic, operands, size)."""
    out, a = {}, 0x1000
    for mnem, ops, size in lines:
        out[a] = E.classify(a, size, mnem, ops)
        a += size
    return E.annotate(out)


def test_terms_functions_are_recognised():
    assert E.is_terms("talos_rf_terms", "talos_rf") and E.is_terms("talos_rf_terms_part17", "talos_rf")
    assert E.is_terms("talos_rf_terms_angle", "talos_rf") and E.is_terms("talos_rf_terms_angle_part3", "talos_rf")
    assert not E.is_terms("talos_rf_second_terms_part1", "talos_rf")   # the other foot's folder
    assert not E.is_terms("talos_rf_ifpc_tick", "talos_rf") and not E.is_terms("talos_rf_terms_t", "talos_rf")


def test_mnemonics_are_classified():
    cases = {"ldrne.w": "ldr", "movs": "mov", "bls": "b", "bics": "bic", "lsls": "lsl", "teq": "teq", "blt": "b",
             "bleq": "bl", "addseq": "add", "vmovgt.f32": "vmov", "vcmpe.f32": "vcmpe", "ldrsh": "ldrsh", "cbnz": "cbnz",
             "itte": "itte", "vldmia": "vldmia", "popgt": "pop", "strbne": "strb"}
    assert {m: E.base_mnemonic(m) for m in cases} == cases
    i = _insns(("vpush", "{d8-d15}", 4), ("pop", "{r4, r5, r6, pc}", 2), ("vmov", "r0, r1, d0", 4),
               ("vldr", "d7, [r3, #8]", 4), ("str.w", "r3, [r4, r2, lsl #2]", 4), ("vdiv.f32", "s0, s1, s2", 4))
    vpush, pop, vmov, vldr, strr, vdiv = (i[a] for a in sorted(i))
    assert (vpush.cls, vpush.words) == ("vmultiple", 16) and (pop.cls, pop.words) == ("multiple", 4)
    assert vmov.wide and vldr.wide and strr.reg_offset
    m = E.ESTIMATE
    assert [m.base(x) for x in (vpush, pop, vmov, vldr, strr, vdiv)] == [17, 5, 2, 3, 2, 14]


def test_cycle_rule():
    """The estimate of docs/benchmarks.md: loads 2 (1 pipelined after a single load whose result is not its
    address), STR #imm 1, VDIV 14, a taken branch 1 + P, an IT-skipped instruction 1."""
    i = _insns(("ldr", "r0, [r1]", 2),            # 2
               ("ldr", "r2, [r3]", 2),            # 1: pipelined
               ("str", "r2, [r4, #4]", 2),        # 1: STR with an immediate offset
               ("ldr", "r5, [r0]", 2),            # 2: nothing pipelines after a store
               ("ldr", "r6, [r5]", 2),            # 2: its address is the previous load's result
               ("vdiv.f32", "s0, s1, s2", 4),     # 14
               ("it", "eq", 2),                   # 1
               ("moveq", "r0, #1", 2),            # skipped: 1
               ("bne.n", "1000", 2))              # taken: 1 + P
    addrs = sorted(i)
    prof = E.Profile()
    for a in addrs:
        prof.counts[a] = 1
    prof.executed[addrs[7]] = 0
    prof.jumps[(addrs[8], addrs[0])] = 1
    assert i[addrs[7]].in_it and not i[addrs[8]].in_it
    assert i[addrs[1]].after_load and not i[addrs[4]].after_load
    assert prof.cycles(i, E.ESTIMATE)["total"] == 2 + 1 + 1 + 2 + 2 + 14 + 1 + 1 + 3
    # high: no pipelining, STR 2, P = 3; low: P = 1, IT folded
    assert prof.cycles(i, E.HIGH)["total"] == 2 + 2 + 2 + 2 + 2 + 14 + 1 + 1 + 4
    assert prof.cycles(i, E.LOW)["total"] == 2 + 1 + 1 + 2 + 2 + 14 + 0 + 1 + 2
    assert prof.skipped(i) == 1
