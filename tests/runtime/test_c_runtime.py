"""The C runtime on its own: tests/runtime/c/test_ifpc.c under AddressSanitizer and UndefinedBehaviorSanitizer,
strict warnings with gcc and clang, the header from C++, and bounded stack frames."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUNTIME = ROOT / "runtime" / "c"
TEST_C = ROOT / "tests" / "runtime" / "c" / "test_ifpc.c"
MODELS = ["hrp2_sagittal", "talos_rf"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
STRICT = WARN + ["-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes",
                 "-Werror=vla"]
SAN = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


def model_flags(name: str) -> list[str]:
    return [f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}",
            f"-I{ROOT / 'generated' / name / 'include'}", f"-I{RUNTIME}"]


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def sanitizer_works(cc: str, tmp: Path) -> bool:
    src = tmp / "probe.c"
    src.write_text("#include <stdlib.h>\nint main(void) { int *p = malloc(4); p[0] = 1; free(p); return 0; }\n")
    exe = tmp / f"probe_{cc}"
    return run([cc, *SAN, src, "-o", exe]).returncode == 0 and run([exe]).returncode == 0


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("model", MODELS)
def test_c_tests_under_sanitizers(cc, model, tmp_path):
    if not sanitizer_works(cc, tmp_path):
        pytest.skip(f"{cc} has no working ASan/UBSan runtime here")
    terms = ROOT / "generated" / model / "src" / f"{model}_terms.c"
    exe = tmp_path / f"test_ifpc_{model}_{cc}"
    # the generated terms (large, straight-line) at -O0 to keep the build short; instrumented all the same
    res = run([cc, *WARN, "-O0", *SAN, *model_flags(model), "-c", terms, "-o", tmp_path / "terms.o"])
    assert res.returncode == 0, res.stderr
    res = run([cc, *WARN, "-O1", "-g", *SAN, *model_flags(model), TEST_C, RUNTIME / "ifpc.c", RUNTIME / "ifpc_linalg.c",
               tmp_path / "terms.o", "-lm", "-o", exe])
    assert res.returncode == 0, res.stderr
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0", UBSAN_OPTIONS="print_stacktrace=1")
    res = run([exe], env=env, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "ALL OK" in res.stdout, res.stdout
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr, res.stderr


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("model", MODELS)
def test_strict_warnings(cc, model, tmp_path):
    """-O2 with conversion, shadowing and prototype warnings as errors (the firmware flags)."""
    for src in (RUNTIME / "ifpc.c", RUNTIME / "ifpc_linalg.c"):
        res = run([cc, *STRICT, "-O2", *model_flags(model), "-c", src, "-o", tmp_path / (src.stem + ".o")])
        assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("cxx", [c for c in ("g++", "clang++") if shutil.which(c)])
def test_header_from_cpp(cxx, tmp_path):
    src = tmp_path / "use.cpp"
    src.write_text('#include "ifpc.h"\n'
                   "int main() { static ifpc_state_t st; ifpc_gains_t g; ifpc_gains_default(&g);\n"
                   "  return ifpc_init(&st, 0.005, -1) == IFPC_OK ? 0 : 1; }\n")
    res = run([cxx, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic", *model_flags("talos_rf"), "-c", src,
               "-o", tmp_path / "use.o"])
    assert res.returncode == 0, res.stderr


@pytest.mark.skipif(not shutil.which("gcc"), reason="needs gcc for -fstack-usage")
def test_stack_is_bounded(tmp_path):
    """Every runtime function has a static or bounded frame; ifpc_tick's is under 2 KiB (the generated
    <prefix>_terms frame comes on top of it)."""
    frames = {}
    for src in (RUNTIME / "ifpc.c", RUNTIME / "ifpc_linalg.c"):
        res = run(["gcc", *WARN, "-O2", "-fstack-usage", *model_flags("talos_rf"), "-c", src, "-o",
                   tmp_path / (src.stem + ".o")], cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        for line in (tmp_path / (src.stem + ".su")).read_text().splitlines():
            where, size, kind = line.split("\t")
            frames[where.rsplit(":", 1)[-1]] = (int(size), kind)
    assert all(kind in ("static", "dynamic,bounded") for _, kind in frames.values()), frames
    assert frames["talos_rf_ifpc_tick"][0] < 2048, frames["talos_rf_ifpc_tick"]  # runtime symbols carry the model prefix
    assert max(size for size, _ in frames.values()) < 2048, frames


def test_runtime_has_no_mutable_globals_or_allocation():
    """No malloc/free and no file-scope variable that is not const in the runtime sources."""
    for src in (RUNTIME / "ifpc.c", RUNTIME / "ifpc_linalg.c"):
        text = re.sub(r"/\*.*?\*/", "", src.read_text(), flags=re.S)
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text), src
        for line in text.splitlines():
            if re.match(r"^static\s+(?!const\b)(?!inline\b)[\w\s\*]+\s+\w+\s*(\[.*\])?\s*(=|;)", line):
                pytest.fail(f"{src.name}: mutable file-scope variable: {line}")


def c_enums(header: str) -> dict[str, dict[str, int]]:
    """Every `typedef enum { NAME = value, ... } name_t;` of a header: {name_t: {NAME: value}}."""
    text = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    enums = {}
    for body, name in re.findall(r"typedef\s+enum\s*\{(.*?)\}\s*(\w+)\s*;", text, flags=re.S):
        members = [m.split("=") for m in body.split(",") if m.strip()]
        enums[name] = {k.strip(): int(v) for k, v in members}
    return enums


def test_python_enums_mirror_the_header():
    """Every enum of ifpc.h and the IFPC_FLAG_* bits have their IntEnum / IntFlag in ifpc.runtime.controller, value for value."""
    from ifpc.runtime import controller as C

    header = (RUNTIME / "ifpc.h").read_text()
    mirrors = {"ifpc_status_t": (C.Status, "IFPC_"), "ifpc_phase_t": (C.Phase, "IFPC_"),
               "ifpc_struct_t": (C.Struct, "IFPC_STRUCT_"), "ifpc_type_t": (C.FieldType, "IFPC_TYPE_"),
               "ifpc_joint_set_t": (C.JointSet, "IFPC_JOINT_SET_"), "ifpc_vector_t": (C.Vector, "IFPC_VECTOR_"),
               "ifpc_dim_t": (C.Dim, "IFPC_DIM_")}
    enums = c_enums(header)
    assert set(enums) == set(mirrors)
    for c_name, (py, prefix) in mirrors.items():
        assert all(k.startswith(prefix) for k in enums[c_name]), c_name
        assert {m.name: int(m) for m in py} == {k[len(prefix):]: v for k, v in enums[c_name].items()}, c_name
    flags = {k: int(v) for k, v in re.findall(r"#define IFPC_FLAG_(\w+) (\d+)u", header)}
    assert flags and {m.name: int(m) for m in C.Flag if m.value} == flags


# Ticks of a controller from pseudo-random states and references (single and, with a second foot, double support),
# every ifpc_out_t to stdout with tau zeroed, then every tau: the angle-mode build must match the default one.
ANGLE_DRIVER = r"""
#include "ifpc.h"
#include <stdio.h>
#include <string.h>
static unsigned long long rs = 88172645463325252ULL;
static double urand(void) { rs ^= rs << 13; rs ^= rs >> 7; rs ^= rs << 17; return (double)(rs >> 11) / 4503599627370496.0 - 1.0; }
static ifpc_state_t st;
static ifpc_gains_t g;
static ifpc_ref_t ref;
static ifpc_out_t out, outs[400];
int main(void)
{
    static const char *names[] = IFPC_M(_EXT_NAMES);
    ifpc_real theta[IFPC_NJ], dtheta[IFPC_NJ], lo[IFPC_NJ], hi[IFPC_NJ];
    int k, j, r, e, n = 0, foot = -1;
    for (e = 0; e < IFPC_NE; ++e)
        if (strstr(names[e], "foot"))
            foot = e;
    ifpc_gains_default(&g);
    ifpc_model_vector(IFPC_VECTOR_THETA_MIN, lo);
    ifpc_model_vector(IFPC_VECTOR_THETA_MAX, hi);
    if (ifpc_init(&st, 0.005, foot) != IFPC_OK)
        return 1;
    for (k = 0; k < 100; ++k) {
        ifpc_model_vector(IFPC_VECTOR_POSTURE, theta);
        for (j = 0; j < IFPC_NJ; ++j) {
            theta[j] += 0.2 * urand();
            theta[j] = theta[j] < lo[j] ? lo[j] : theta[j] > hi[j] ? hi[j] : theta[j];
            dtheta[j] = 0.5 * urand();
        }
        if (ifpc_reset(&st, theta, dtheta) != IFPC_OK)
            return 1;
        ifpc_ref_hold(&st, &ref);
        ref.phase = foot >= 0 && k % 2 ? IFPC_DOUBLE : IFPC_SINGLE;
        for (r = 0; r < IFPC_NT; ++r) {
            ref.Q[r] = 10.0 * urand();
            ref.iiQ[r] += 0.3 * urand();
            for (e = 0; e < IFPC_NE; ++e)
                ref.ext_acc[e][r] = urand();
        }
        g.inertia_weighted = k % 3 != 0;
        for (j = 0; j < 4; ++j) {
            ifpc_tick(&st, &g, theta, dtheta, j == 1 ? st.terms.base_pose : 0, &ref, &out);
            outs[n++] = out;
        }
    }
    for (k = 0; k < n; ++k) {
        out = outs[k];
        memset(out.tau, 0, sizeof out.tau);
        fwrite(&out, sizeof out, 1, stdout);
    }
    for (k = 0; k < n; ++k)
        fwrite(outs[k].tau, sizeof outs[k].tau, 1, stdout);
    return 0;
}
"""


@pytest.mark.parametrize("model", MODELS)
def test_angle_mode_build_matches(model, tmp_path):
    """-DIFPC_TORQUE=0 (angle mode only) skips eq. 13: every output but tau is bit for bit the default build's, and
    tau is 0 (the control law does not depend on the torques)."""
    cc = COMPILERS[0] if COMPILERS else pytest.skip("no C compiler")
    src = tmp_path / "angle.c"
    src.write_text(ANGLE_DRIVER)
    terms = ROOT / "generated" / model / "src" / f"{model}_terms.c"
    res = run([cc, "-std=c99", "-O0", *model_flags(model), "-c", terms, "-o", tmp_path / "terms.o"])
    assert res.returncode == 0, res.stderr
    outputs = {}
    for mode, flags in (("torque", []), ("angle", ["-DIFPC_TORQUE=0"])):
        exe = tmp_path / f"angle_{mode}"
        res = run([cc, *WARN, "-O2", *flags, *model_flags(model), src, RUNTIME / "ifpc.c", RUNTIME / "ifpc_linalg.c",
                   tmp_path / "terms.o", "-lm", "-o", exe])
        assert res.returncode == 0, res.stderr
        res = subprocess.run([str(exe)], capture_output=True, timeout=120)
        assert res.returncode == 0
        outputs[mode] = res.stdout
    torque, angle = outputs["torque"], outputs["angle"]
    assert len(torque) == len(angle) and len(torque) > 0
    nj = int(re.search(rf"#define {model.upper()}_NJ (\d+)", (ROOT / "generated" / model / "include" / f"{model}.h").read_text()).group(1))
    tau_bytes = 400 * nj * 8
    assert torque[:-tau_bytes] == angle[:-tau_bytes]          # every other output, bit for bit
    assert angle[-tau_bytes:] == bytes(tau_bytes)             # no torques computed
    assert torque[-tau_bytes:] != bytes(tau_bytes)
