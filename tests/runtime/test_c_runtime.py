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
    assert frames["ifpc_tick"][0] < 2048, frames["ifpc_tick"]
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
