"""Several runtime instances in one program (runtime/c/ifpc.h, "Names and instances"): the runtime compiled for
talos_rf, for hrp2_sagittal (another model) and, when it is committed, for talos_rf_second (the same robot rooted
at the second foot) links into one executable; one C file declares every instance, calls each tick and hands the
memory of talos_rf to talos_rf_second at a support exchange (ifpc_export, ifpc_import); nm finds no external
symbol defined twice, and every external symbol of a runtime object carries its instance's prefix."""

from __future__ import annotations

import shutil
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from bundled import REPO

RUNTIME = REPO / "runtime" / "c"
FIRST = "talos_rf"
OTHERS = [n for n in ("hrp2_sagittal", "talos_rf_second") if (REPO / "generated" / n / "MANIFEST.json").is_file()]
INSTANCES = [FIRST, *OTHERS]
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
STRICT = WARN + ["-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes"]
CC = "gcc" if shutil.which("gcc") else "cc"
EXTERNAL = set("TDRBCGS")   # nm letters of an external symbol defined here (lower case: file-local)


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def flags(name: str) -> list[str]:
    return [f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}", f"-I{REPO / 'generated' / name / 'include'}",
            f"-I{RUNTIME}"]


def declare(name: str, first: bool) -> str:
    """The lines that declare instance `name` in a C file (the first one plainly, the others with IFPC_DECLARE_INSTANCE)."""
    lines = [] if first else ["#undef IFPC_PREFIX", "#undef IFPC_PREFIX_UC", "#define IFPC_DECLARE_INSTANCE"]
    return "\n".join(lines + [f"#define IFPC_PREFIX {name}", f"#define IFPC_PREFIX_UC {name.upper()}",
                              '#include "ifpc.h"']) + "\n"


def instance_block(name: str) -> str:
    """C code for one instance: statics of its prefixed types and a function that runs a few ticks on it."""
    p, P = name, name.upper()
    return f"""
static {p}_ifpc_state_t st_{p};
static {p}_ifpc_gains_t g_{p};
static {p}_ifpc_ref_t ref_{p};
static {p}_ifpc_out_t out_{p};

/* init, reset at the posture, three ticks holding it; returns the last status */
static int run_{p}(void)
{{
    static const ifpc_real posture[{P}_NJ] = {P}_POSTURE;
    ifpc_real theta[{P}_NJ], dtheta[{P}_NJ];
    int j, k, status = 0;
    for (j = 0; j < {P}_NJ; ++j) {{
        theta[j] = posture[j];
        dtheta[j] = 0.0;
    }}
    {p}_ifpc_gains_default(&g_{p});
    CHECK({p}_ifpc_init(&st_{p}, 0.005, -1) == IFPC_OK);
    CHECK({p}_ifpc_reset(&st_{p}, theta, dtheta) == IFPC_OK);
    {p}_ifpc_ref_hold(&st_{p}, &ref_{p});
    for (k = 0; k < 3; ++k)
        status = {p}_ifpc_tick(&st_{p}, &g_{p}, theta, dtheta, 0, &ref_{p}, &out_{p});
    CHECK(status >= 0 && out_{p}.status == status);
    CHECK({p}_ifpc_dim(IFPC_DIM_NJ) == {P}_NJ && {p}_ifpc_sizeof(IFPC_STRUCT_STATE) == sizeof st_{p});
    printf("{p}: %d joints, tick status %d (%s)\\n", {P}_NJ, status, {p}_ifpc_status_str(status));
    return status;
}}
"""


EXCHANGE = r"""
/* The support exchange talos_rf -> talos_rf_second in double support: the pose of the new support frame (the
   left sole) in the old one from talos_rf's own kinematics, the memory exported about it and imported; then the
   new instance ticks on in double support. A handover of another model (hrp2_sagittal) is refused. */
static void exchange(void)
{
    static const ifpc_real posture[TALOS_RF_NJ] = TALOS_RF_POSTURE;
    static ifpc_handover_t h;
    ifpc_real theta[TALOS_RF_NJ], dtheta[TALOS_RF_NJ] = {0}, pose[16];
    int i, j, k;
    for (j = 0; j < TALOS_RF_NJ; ++j)
        theta[j] = posture[j];
    CHECK(talos_rf_ifpc_init(&st_talos_rf, 0.005, TALOS_RF_SECOND_FOOT) == IFPC_OK);
    CHECK(talos_rf_second_ifpc_init(&st_talos_rf_second, 0.005, TALOS_RF_SECOND_SECOND_FOOT) == IFPC_OK);
    CHECK(talos_rf_ifpc_reset(&st_talos_rf, theta, dtheta) == IFPC_OK);
    talos_rf_ifpc_ref_hold(&st_talos_rf, &ref_talos_rf);
    ref_talos_rf.phase = IFPC_DOUBLE;
    for (k = 0; k < 3; ++k)
        CHECK(talos_rf_ifpc_tick(&st_talos_rf, &g_talos_rf, theta, dtheta, 0, &ref_talos_rf, &out_talos_rf) >= 0);
    /* left sole in S: (B in S) (left foot in B), from the terms of the last tick */
    for (i = 0; i < 4; ++i)
        for (j = 0; j < 4; ++j) {
            ifpc_real s = 0.0;
            for (k = 0; k < 4; ++k)
                s += st_talos_rf.terms.base_pose[i * 4 + k] * st_talos_rf.terms.ext_pose[TALOS_RF_SECOND_FOOT][k * 4 + j];
            pose[i * 4 + j] = s;
        }
    CHECK(talos_rf_ifpc_export(&st_talos_rf, pose, &h) == IFPC_OK && h.phase == IFPC_DOUBLE && h.nj == TALOS_RF_NJ);
    CHECK(talos_rf_second_ifpc_import(&st_talos_rf_second, &h) == IFPC_OK);
    CHECK(hrp2_sagittal_ifpc_import(&st_hrp2_sagittal, &h) == IFPC_BAD_ARG);
    talos_rf_second_ifpc_ref_hold(&st_talos_rf_second, &ref_talos_rf_second);
    CHECK(ref_talos_rf_second.phase == IFPC_DOUBLE);
    for (k = 0; k < 3; ++k)
        CHECK(talos_rf_second_ifpc_tick(&st_talos_rf_second, &g_talos_rf_second, theta, dtheta, 0, &ref_talos_rf_second,
                                        &out_talos_rf_second) >= 0);
    /* the references continue from the handed-over ones */
    printf("exchange: left sole at (%.3f %.3f %.3f) in the right sole's frame; talos_rf_second ticks in double support, "
           "status %d\n", pose[3], pose[7], pose[11], out_talos_rf_second.status);
}
"""


def program(instances: list[str]) -> str:
    text = "/* generated by tests/c/test_two_instances.py */\n"
    for k, name in enumerate(instances):
        text += declare(name, k == 0)
    text += "#include <stdio.h>\n#include <stdlib.h>\n\n"
    text += '#define CHECK(c) do { if (!(c)) { printf("FAIL %s:%d: %s\\n", __FILE__, __LINE__, #c); exit(1); } } while (0)\n'
    text += "".join(instance_block(n) for n in instances)
    if "talos_rf_second" in instances and "hrp2_sagittal" in instances:
        text += EXCHANGE
    text += "\nint main(void)\n{\n"
    text += "".join(f"    run_{n}();\n" for n in instances)
    if "talos_rf_second" in instances and "hrp2_sagittal" in instances:
        text += "    exchange();\n"
    text += '    printf("ALL OK\\n");\n    return 0;\n}\n'
    return text


def defined_externals(path: Path) -> list[str]:
    """The external symbols an object or executable defines (nm)."""
    res = run(["nm", "--defined-only", path])
    assert res.returncode == 0, res.stderr
    return [p[2] for p in (line.split() for line in res.stdout.splitlines()) if len(p) == 3 and p[1] in EXTERNAL]


def clashes(objects: list[Path]) -> dict[str, int]:
    counts = Counter(s for o in objects for s in defined_externals(o))
    return {s: n for s, n in counts.items() if n > 1}


@pytest.fixture(scope="module")
def objects(tmp_path_factory) -> dict[str, list[Path]]:
    """Per instance: its ifpc.o and ifpc_linalg.o (-O1, the strict warnings) and <prefix>_terms.o (-O0: the large
    straight-line terms build fast), each compiled with the instance's prefix."""
    d = tmp_path_factory.mktemp("instances")
    out: dict[str, list[Path]] = {}

    def one(job):
        name, src, opt, warn = job
        obj = d / f"{name}.{src.stem}.o"
        res = run([CC, *warn, opt, *flags(name), "-c", src, "-o", obj])
        assert res.returncode == 0, res.stderr
        return name, obj

    jobs = [(n, RUNTIME / f, "-O1", STRICT) for n in INSTANCES for f in ("ifpc.c", "ifpc_linalg.c")]
    jobs += [(n, REPO / "generated" / n / "src" / f"{n}_terms.c", "-O0", WARN) for n in INSTANCES]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=4) as pool:
        for name, obj in pool.map(one, jobs):
            out.setdefault(name, []).append(obj)
    return out


def test_instances_link_into_one_program(objects, tmp_path):
    """One C file declares every instance; the program links, runs every tick (and the exchange) and prints ALL OK."""
    assert len(INSTANCES) >= 2
    main = tmp_path / "main.c"
    main.write_text(program(INSTANCES))
    incs = [f"-I{REPO / 'generated' / n / 'include'}" for n in INSTANCES] + [f"-I{RUNTIME}"]
    res = run([CC, *STRICT, "-O1", *incs, "-c", main, "-o", tmp_path / "main.o"])
    assert res.returncode == 0, res.stderr
    exe = tmp_path / "instances"
    res = run([CC, tmp_path / "main.o", *[o for n in INSTANCES for o in objects[n]], "-lm", "-o", exe])
    assert res.returncode == 0, res.stderr
    res = run([exe], timeout=120)
    print(res.stdout)
    assert res.returncode == 0 and "ALL OK" in res.stdout, res.stdout + res.stderr
    if "talos_rf_second" in INSTANCES:
        assert "exchange:" in res.stdout
    # nm: no external symbol defined twice, in the objects or in the program
    assert clashes([tmp_path / "main.o", *[o for n in INSTANCES for o in objects[n]]]) == {}
    syms = defined_externals(exe)
    assert [s for s, k in Counter(syms).items() if k > 1] == []
    for n in INSTANCES:
        assert f"{n}_ifpc_tick" in syms and f"{n}_ifpc_la_solve_damped" in syms and f"{n}_terms" in syms


def test_runtime_symbols_carry_the_prefix(objects):
    """Every external symbol of a runtime object is <prefix>_ifpc_..., and the instances share none."""
    for n in INSTANCES:
        for obj in objects[n][:2]:
            syms = defined_externals(obj)
            assert syms and all(s.startswith(f"{n}_ifpc_") for s in syms), (obj.name, [s for s in syms if not s.startswith(f"{n}_ifpc_")])
    assert clashes([o for n in INSTANCES for o in objects[n]]) == {}


def test_the_nm_check_sees_a_clash(objects, tmp_path):
    """The check is not vacuous: the runtime of one model compiled twice with the same prefix clashes."""
    again = tmp_path / "again.o"
    res = run([CC, *WARN, "-O1", *flags(FIRST), "-c", RUNTIME / "ifpc.c", "-o", again])
    assert res.returncode == 0, res.stderr
    dup = clashes([objects[FIRST][0], again])
    assert f"{FIRST}_ifpc_tick" in dup and len(dup) >= 10
    res = run([CC, objects[FIRST][0], again, *objects[FIRST][1:], "-lm", "-o", tmp_path / "x"])
    assert res.returncode != 0 and "multiple definition" in res.stderr


@pytest.mark.skipif(not shutil.which("g++"), reason="needs g++")
def test_instances_declared_from_cpp(tmp_path):
    """The header declares several instances in one C++ file too."""
    src = tmp_path / "use.cpp"
    src.write_text("".join(declare(n, k == 0) for k, n in enumerate(INSTANCES))
                   + "int main() {\n"
                   + "".join(f"  static {n}_ifpc_state_t s{k}; {n}_ifpc_gains_t g{k}; {n}_ifpc_gains_default(&g{k});\n"
                             f"  if ({n}_ifpc_init(&s{k}, 0.005, -1) != IFPC_OK) return 1;\n" for k, n in enumerate(INSTANCES))
                   + "  ifpc_handover_t h; (void)h; return 0; }\n")
    incs = [f"-I{REPO / 'generated' / n / 'include'}" for n in INSTANCES] + [f"-I{RUNTIME}"]
    res = run(["g++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic", *incs, "-c", src, "-o", tmp_path / "use.o"])
    assert res.returncode == 0, res.stderr


def test_header_included_twice_declares_once(tmp_path):
    """Including ifpc.h again (one instance, through two headers of an application) is harmless."""
    src = tmp_path / "twice.c"
    src.write_text('#include "ifpc.h"\n#include "ifpc.h"\n#include "ifpc_linalg.h"\n'
                   "int f(void);\nint f(void) { static ifpc_state_t st; return ifpc_init(&st, 0.005, -1); }\n")
    res = run([CC, *STRICT, *flags(FIRST), "-c", src, "-o", tmp_path / "twice.o"])
    assert res.returncode == 0, res.stderr
    assert defined_externals(tmp_path / "twice.o") == ["f"]
