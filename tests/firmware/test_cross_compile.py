"""firmware/cross_compile.py: the generated code and the runtime cross-compiled for a Cortex-M4F
(arm-none-eabi-gcc) for both bundled robots, double and float, obey the firmware rules; and the
rule checks do catch what they are meant to catch.

Runs wherever arm-none-eabi-gcc is installed; skipped only on a machine without it and outside
CI (CI sets $CI, and scripts/setup.sh installs gcc-arm-none-eabi there).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from bundled import REPO, ROBOTS

# the firmware tools are the package `firmware` of the checkout (not installed)
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from firmware import elf  # noqa: E402
from firmware.loops import have_clang, runtime_loops  # noqa: E402
from firmware.rules import check_rules  # noqa: E402
from firmware.stack import find_cycle, worst_stack  # noqa: E402
from firmware.toolchain import compile_one, have_toolchain, tool  # noqa: E402
from firmware.violations import OBJECTS, SOURCE, Rule  # noqa: E402

from ifpc.runtime.build import BuildError  # noqa: E402

SCRIPT = REPO / "firmware" / "cross_compile.py"

if not have_toolchain():
    if os.environ.get("CI"):
        pytest.fail(f"{tool('gcc')} not found in CI: scripts/setup.sh must install gcc-arm-none-eabi", pytrace=False)
    pytest.skip(f"{tool('gcc')} not installed (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)",
                allow_module_level=True)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("xc")
    res = subprocess.run([sys.executable, str(SCRIPT), "--build", str(out / "build"), "--json", str(out / "report.json")],
                         capture_output=True, text=True)
    print(res.stdout)
    assert res.returncode == 0, res.stdout[-6000:] + res.stderr[-3000:]
    return json.loads((out / "report.json").read_text())


@pytest.mark.slow
def test_every_build_obeys_the_firmware_rules(report):
    builds = {(b["robot"], b["real"]): b for b in report["builds"]}
    assert set(builds) == {(r, t) for r in ROBOTS for t in ("double", "float")}
    for key, b in builds.items():
        assert b["ok"] and not b["violations"], (key, b["violations"])
        for rule in Rule:
            assert b["checks"][rule.value], (key, rule)
        assert b["generated"]["data"] == 0 and b["generated"]["bss"] == 0, key
        assert b["loops"]["generated"]["loops"] == 0, key
        assert b["runtime_size"]["data"] == 0 and b["runtime_size"]["bss"] == 0, key
        assert b["loops"]["runtime"]["constant"] > 0, key
        assert "ifpc_tick" in b["stack"] and b["stack"]["worst"] == b["stack"]["ifpc_tick"]["with_library"], key
        if b["real"] == "float":
            # single precision end to end: only float math, no software-double helper
            assert set(b["checks"]["external_calls"]) <= {"sinf", "cosf", "sqrtf", "atan2f", "fabsf", "memcpy", "memset"}, key
        assert b["checks"]["fits_flash"] and b["checks"]["fits_ram"], key
        assert b["stack"]["worst"] > 0
        # the disassembly estimate used for newlib's frames agrees with -fstack-usage on ours
        est = b["stack"]["estimator"]
        assert est["compared"] >= 1 and est["equal"] == est["compared"], (key, est)


@pytest.mark.slow
def test_flags_are_the_issue_flags(report):
    flags = report["cflags"]
    for f in ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2", "-fstack-usage", "-Werror=vla",
              "-Wdouble-promotion", "-Wconversion", "-Wfloat-conversion", "-Werror"):
        assert f in flags
    assert "arm-none-eabi-gcc" in report["compiler"]


# -- the checks catch violations ----------------------------------------------------------------------

BAD = {
    "malloc.c": ("#include <stdlib.h>\nint f(int n, double *out) { double *p = malloc(8); out[0] = p ? 1.0 : 0.0; free(p); return n; }\n",
                 Rule.ALLOC),
    # (the buffer escapes to g, so that -O2 cannot remove the alloca)
    "alloca.c": ("#include <alloca.h>\nvoid g(double *p);\n"
                 "int f(int n, double *out) { double *p = alloca((unsigned)n * 8u); g(p); out[0] = p[0]; return 0; }\n",
                 Rule.VLA),
    # (two calls, so that -O2 cannot turn the recursion into a loop)
    "recursion.c": ("int f(int n) { return n < 2 ? n : f(n - 1) + f(n - 2); }\n", Rule.RECURSION),
    "mutual.c": ("int g(int n);\nint f(int n) { return n < 2 ? n : g(n - 1) * 3 + g(n - 2); }\n"
                 "int g(int n) { return n < 2 ? 1 : f(n - 1) * 5 + f(n - 2); }\n", Rule.RECURSION),
    "global.c": ("int counter;\nint f(int n) { counter += n; return counter; }\n", Rule.GLOBALS),
    "static_local.c": ("int f(int n) { static int calls; calls += n; return calls; }\n", Rule.GLOBALS),
    "printf.c": ("#include <stdio.h>\nint f(int n) { return printf(\"%d\", n); }\n", Rule.REENTRANT),
    "pointer.c": ("int f(int (*g)(int), int n) { return g(n); }\n", Rule.RECURSION),
}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("IFPC_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path


def _compile(cache, name, text, kind="generated"):
    src = cache / name
    src.write_text(text)
    return src, compile_one(src, kind, [cache], [], cache / "obj")


@pytest.mark.parametrize("name", sorted(BAD))
def test_rule_checks_catch_violations(name, cache):
    text, rule = BAD[name]
    src, obj = _compile(cache, name, text)
    rules = check_rules([obj], [], [], [cache], [])
    assert any(v.rule is rule for v in rules.violations), rules.violations


def test_clean_code_passes(cache):
    src, obj = _compile(cache, "clean.c", "#include <math.h>\nint f(const float *x, float *y) { y[0] = sinf(x[0]) * 2.0f; return 0; }\n")
    rules = check_rules([obj], [src], [], [cache], [], "float")
    assert rules.violations == []
    assert rules.external == {"sinf"}


def test_vla_does_not_compile(cache):
    with pytest.raises(BuildError, match="vla|variable length"):
        _compile(cache, "vla.c", "int f(int n, double *out) { double a[n]; a[0] = 1.0; out[0] = a[0]; return 0; }\n")


def test_float_build_with_double_arithmetic_is_caught(cache):
    # -Wdouble-promotion stops an implicit promotion at compile time; an explicit one is caught on the object
    src, obj = _compile(cache, "dbl.c", "#include <math.h>\nint f(const float *x, float *y) { y[0] = (float)sin((double)x[0]); return 0; }\n")
    rules = check_rules([obj], [src], [], [cache], [], "float")
    assert any(v.rule is Rule.FLOAT and v.where == OBJECTS and "sin" in v.detail for v in rules.violations), rules.violations
    with pytest.raises(BuildError, match="double-promotion"):
        _compile(cache, "promo.c", "float f(float x) { return x * 0.5; }\n")


def test_generated_code_with_a_loop_is_caught(cache):
    src, obj = _compile(cache, "loop.c", "int f(const float *x, float *y) { int i; for (i = 0; i < 3; ++i) y[i] = x[i]; return 0; }\n")
    rules = check_rules([obj], [src], [], [cache], [])
    assert [(v.rule, v.where) for v in rules.violations] == [(Rule.LOOPS, "loop.c")], rules.violations


@pytest.mark.skipif(not have_clang(), reason="clang not installed")
def test_runtime_loop_rules(cache):
    good = cache / "good.c"
    good.write_text("#define N 8\nint f(int n, const int *a) { int i, s = 0; for (i = 0; i < N; ++i) s += a[i];\n"
                    "  for (i = n - 1; i >= 0; --i) s += a[i]; for (i = 0; i + 4 <= n && i < N; i += 4) s += a[i];\n"
                    "  for (i = 0; i < n; ++i) s += a[i]; return s; }\n")
    r = runtime_loops(good, [cache], [])
    assert r.violations == [] and r.counts == {"constant": 3, "invariant": 1}, r
    bad = cache / "bad.c"
    bad.write_text("int f(int n, const int *a) { int i, s = 0; while (s < n) s += a[s];\n"
                   "  for (i = 0; i < n; ++i) { s += a[i]; n += 1; }\n"
                   "  for (i = 0; i < 10; ++i) { i += a[i]; }\n"
                   "  for (i = 0; i < 10; --i) s += 1; return s; }\n")
    r = runtime_loops(bad, [cache], [])
    kinds = " | ".join(map(str, r.violations))
    assert len(r.violations) == 4 and all(v.rule is Rule.LOOPS for v in r.violations), kinds
    assert "WhileStmt" in kinds and "written in the body" in kinds


def test_stack_analysis_sums_the_call_chain():
    graph = {"a": {"b", "c"}, "b": {"d"}, "c": set(), "d": set()}
    frames = {"a": 10, "b": 20, "c": 100, "d": 5}
    assert worst_stack("a", frames, graph) == (110, ["a", "c"])
    assert find_cycle(graph, set(graph)) is None
    graph["d"] = {"a"}
    assert find_cycle(graph, set(graph)) == ["a", "b", "d", "a"]


@pytest.mark.skipif(not have_clang(), reason="clang not installed")
def test_runtime_source_recursion_is_caught(cache):
    # -O2 turns this recursion into a loop in the object; the source-level call graph still has it
    src, obj = _compile(cache, "tail.c", "int f(int n, const int *a) { return n <= 0 ? 0 : a[0] + f(n - 1, a + 1); }\n", kind="runtime")
    assert check_rules([obj], [], [], [cache], []).violations == []
    rules = check_rules([obj], [], [src], [cache], [])
    assert any(v.rule is Rule.RECURSION and v.where == SOURCE and v.detail.startswith("f -> f") for v in rules.violations), \
        rules.violations


# -- two instances in one image ---------------------------------------------------------------------------------

PAIR = ("talos_rf", "talos_rf_second")   # the controllers of both feet (runtime/c/ifpc.h, "Names and instances")


@pytest.mark.slow
@pytest.mark.skipif(not (REPO / "generated" / PAIR[1] / "MANIFEST.json").is_file(), reason=f"generated/{PAIR[1]} not committed yet")
def test_two_instances_in_one_image_obey_the_firmware_rules(tmp_path):
    """firmware/cross_compile.py --pair: both feet's controllers in one image, every rule on each instance, no external
    symbol defined twice, both ticks and the support exchange linked (and measured)."""
    out = tmp_path / "pair"
    res = subprocess.run([sys.executable, str(SCRIPT), "--pair", *PAIR, "--real", "double", "--build", str(out / "build"),
                          "--json", str(out / "report.json")], capture_output=True, text=True)
    print(res.stdout)
    assert res.returncode == 0, res.stdout[-6000:] + res.stderr[-3000:]
    (b,) = json.loads((out / "report.json").read_text())["builds"]
    assert b["robot"] == "+".join(PAIR) and b["ok"] and not b["violations"], b["violations"]
    assert all(b["checks"][rule.value] for rule in Rule)
    assert b["runtime_size"]["objects"] == 4 and b["runtime_size"]["data"] == 0 and b["runtime_size"]["bss"] == 0
    for name in PAIR:
        for entry in ("ifpc_tick", "ifpc_init", "ifpc_reset", "ifpc_export", "ifpc_import"):
            assert b["stack"][f"{name}_{entry}"]["with_library"] > 0, (name, entry)
        assert b["loops"][name]["runtime"]["constant"] > 0
    assert b["stack"]["worst"] == max(b["stack"][f"{n}_ifpc_tick"]["with_library"] for n in PAIR)
    assert b["structs"]["state_a"] > 0 and b["structs"]["state_b"] > 0 and b["structs"]["handover"] > 0
    assert b["checks"]["fits_flash"] and b["checks"]["fits_ram"]


def test_a_clash_between_instances_is_caught(tmp_path, monkeypatch):
    """The pair build's check finds an external symbol two objects define (the runtime compiled twice with one prefix)."""
    from firmware import image

    monkeypatch.setenv("IFPC_CACHE_DIR", str(tmp_path / "cache"))
    folder = REPO / "generated" / "hrp2_sagittal"
    a = image.compile_instance(folder, "double", tmp_path / "a", label=True)
    assert image.duplicate_definitions(a.objs) == []
    assert all(s.name.startswith("hrp2_sagittal_ifpc_") for o in a.rt for s in elf.nm(o.obj) if s.type in image.GLOBAL_DEFINED)
    again = [o for o in image.compile_instance(folder, "double", tmp_path / "b", label=True).rt]
    found = image.duplicate_definitions(a.rt + again)
    assert found and all(v.rule is Rule.GLOBALS for v in found)
    assert any("'hrp2_sagittal_ifpc_tick'" in v.detail for v in found)
