"""Build and drive benchmarks/pinocchio_terms.cpp: Pinocchio (C++) beside a generated `<prefix>_terms`.

    from pinbench import export, executable, check, time_kernels, callgrind
    inputs = export("generated/talos_rf", tmpdir)     # model.bin, spec.txt, states.txt
    exe = executable("generated/talos_rf")             # Pinocchio + the folder's <prefix>_terms.c
    check(exe, inputs)                                 # (worst, {field: worst}) relative difference
    time_kernels(exe, inputs, reps=10000)              # {kernel: median us}
    callgrind([exe, *inputs.args(), "count", "full", "100"], "bench_pinocchio_terms", 100)

The model file is the folder's robot as verify/reference.py builds it (free flyer, support frame
S added, gravity -g0 e_z) with the config's locked joints removed (pinocchio.buildReducedModel),
written with Model.saveToBinary; spec.txt maps theta to the model's q and v indices, names the
frames and gives the `<prefix>_terms_t` layout from MANIFEST.json. The C++ is compiled against the
`pin` wheel's own headers and libraries (the cmeel prefix: Pinocchio, Boost) and cmeel-eigen's
Eigen headers; the generated C with the flags of benchmarks/tick_benchmark.py (-std=c99 -O2).
Both are cached by content in the ifpc cache directory.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ifpc.conventions import PLANAR_ROWS
from ifpc.manifest import Manifest
from ifpc.runtime.build import BuildError, cached, content_key, run
from ifpc.verify.checks import folder_config
from ifpc.verify.reference import PinocchioReference

ROOT = Path(__file__).resolve().parents[1]

SOURCE = ROOT / "benchmarks" / "pinocchio_terms.cpp"
CXX = os.environ.get("CXX", "g++")
CC = os.environ.get("CC", "gcc")
C_FLAGS = ["-std=c99", "-O2"]  # as benchmarks/tick_benchmark.py builds the generated code
# Release flags, the compile definitions of the wheel's pinocchio::pinocchio_default CMake target
CXX_FLAGS = ["-std=c++17", "-O3", "-DNDEBUG", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
             "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
             "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
             "-Wno-deprecated-declarations"]


def cmeel_prefix() -> Path:
    """The cmeel prefix the `pin` wheel installed (include/pinocchio, lib/libpinocchio_default.so)."""
    prefix = Path(pin.__file__).resolve().parents[4]
    if not (prefix / "include" / "pinocchio").is_dir() or not (prefix / "lib" / "libpinocchio_default.so").is_file():
        raise BuildError(f"{prefix}: no Pinocchio headers or libpinocchio_default.so (is the `pin` wheel installed?)")
    return prefix


def include_dirs() -> list[Path]:
    prefix = cmeel_prefix()
    eigen = prefix / "include" / "eigen3"
    if not (eigen / "Eigen" / "Core").is_file():
        raise BuildError(f"{eigen}: no Eigen headers; install the `cmeel-eigen` package (pip install cmeel-eigen)")
    return [prefix / "include", eigen]


def pinocchio_object() -> Path:
    """pinocchio_terms.cpp compiled once (a minute or two: Pinocchio and Boost.Serialization headers)."""
    flags = [*CXX_FLAGS, f"pin={pin.__version__}"]
    key = content_key([SOURCE], compiler=CXX, flags=flags)
    incs = [f"-I{d}" for d in include_dirs()]
    entry = cached(f"pinocchio_terms-{key}",
                   lambda tmp: run([CXX, *CXX_FLAGS, *incs, "-c", str(SOURCE), "-o", str(tmp / "pinocchio_terms.o")],
                                   SOURCE.name))
    return entry / "pinocchio_terms.o"


def executable(folder) -> Path:
    """pinocchio_terms linked with the folder's `<prefix>_terms.c`: `<prefix>_terms` bound to ifpc_bench_terms,
    `<prefix>_terms_angle` to ifpc_bench_terms_angle (`<prefix>_terms` again for a folder without it)."""
    folder = Path(folder).resolve()
    _require_double(folder)
    obj = pinocchio_object()
    name = _name(folder)
    src = folder / "src" / f"{name}_terms.c"
    header = folder / "include" / f"{name}.h"
    lib = cmeel_prefix() / "lib"
    angle = f"{name}_terms_angle" if any(f.name == "terms_angle" for f in Manifest.load(folder).functions) else f"{name}_terms"
    key = content_key([obj, src, header], compiler=CC, flags=[*C_FLAGS, "entry=3", angle])  # entry: the files below

    def make(tmp: Path) -> None:
        t0 = time.perf_counter()
        run([CC, *C_FLAGS, f"-I{folder / 'include'}", "-c", str(src), "-o", str(tmp / "terms.o")], src.name)
        (tmp / "compile_seconds").write_text(f"{time.perf_counter() - t0:.3f}\n")
        sections = re.findall(r"^(\.text\S*)\s+(\d+)", run(["size", "-A", str(tmp / "terms.o")], "size"), re.M)
        (tmp / "terms_text_bytes").write_text(f"{sum(int(n) for _, n in sections)}\n")
        run([CXX, str(obj), str(tmp / "terms.o"), f"-L{lib}", f"-Wl,-rpath,{lib}", "-lpinocchio_default",
             "-lboost_serialization", f"-Wl,--defsym=ifpc_bench_terms={name}_terms",
             f"-Wl,--defsym=ifpc_bench_terms_angle={angle}", "-lm",
             "-o", str(tmp / "pinocchio_terms")], "pinocchio_terms (link)")
        (tmp / "terms.o").unlink()

    return cached(f"pinocchio_terms-{name}-{key}", make) / "pinocchio_terms"


def compile_seconds(exe: Path) -> float:
    """Wall time the compiler took on `<prefix>_terms.c` when `executable` built exe."""
    return float((Path(exe).parent / "compile_seconds").read_text())


def terms_text_bytes(exe: Path) -> int:
    """Machine code of the compiled `<prefix>_terms.c` (its .text sections) that `executable` linked into exe."""
    return int((Path(exe).parent / "terms_text_bytes").read_text())


def _name(folder: Path) -> str:
    return Manifest.load(folder).robot.name


def _require_double(folder: Path) -> None:
    if Manifest.load(folder).real != "double":
        raise ValueError(f"{folder}: a --real float folder; the comparison with Pinocchio needs a double one")


@dataclass(frozen=True)
class Inputs:
    """The three files pinocchio_terms reads."""

    model: Path
    spec: Path
    states: Path

    def args(self) -> list[str]:
        return [str(self.model), str(self.spec), str(self.states)]


def export(folder, dest, *, states: int = 64, seed: int = 0) -> Inputs:
    """Write the reduced Pinocchio model, the spec and `states` random states (within the joint limits)."""
    folder, dest = Path(folder).resolve(), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    manifest, config = folder_config(folder)
    robot = manifest.robot
    ref = PinocchioReference(config.model_path, joint_names=robot.joint_names, locked=config.locked,
                             support_frame=config.support_frame, support_offset=config.support_offset,
                             base_frame=config.base_frame, planar=config.planar,
                             extremities={e.name: e.frame for e in config.extremities})
    full = ref.model
    q_locked = ref.configuration(np.zeros(robot.nj))  # the locked joints at their config values
    locked = sorted(full.getJointId(n) for n in config.locked)
    model = pin.buildReducedModel(full, locked, q_locked) if locked else full.copy()
    model.gravity = full.gravity

    def frame(fid: int) -> int:
        f = full.frames[fid]
        return model.getFrameId(f.name, f.type) if model.existFrame(f.name, f.type) else model.getFrameId(f.name)

    joints = [model.joints[model.getJointId(n)] for n in robot.joint_names]
    offset, fields = 0, []
    for f in manifest.terms_fields:
        fields.append(f"field {f.name} {offset} {f.size}")
        offset += f.size
    lines = [f"nj {robot.nj}", f"nt {robot.nt}", f"size {offset}",
             "rows " + " ".join(map(str, PLANAR_ROWS if robot.planar else range(6))),
             "q_index " + " ".join(str(j.idx_q) for j in joints),
             "q_size " + " ".join(str(j.nq) for j in joints),
             "v_index " + " ".join(str(j.idx_v) for j in joints),
             f"support {frame(ref._s_fid)}", f"base {frame(ref._b_fid)}",
             "ext " + " ".join(str(frame(ref._e_fid[e.name])) for e in robot.extremities), *fields]
    inputs = Inputs(dest / "model.bin", dest / "spec.txt", dest / "states.txt")
    model.saveToBinary(str(inputs.model))
    inputs.spec.write_text("\n".join(lines) + "\n")
    rng = np.random.default_rng(seed)
    rows = [np.concatenate(ref.random_state(rng)[:2]) for _ in range(states)]
    inputs.states.write_text("".join(" ".join(f"{x:.17g}" for x in r) + "\n" for r in rows))
    return inputs


def _run(cmd: list[str], env: dict[str, str] | None = None) -> str:
    res = subprocess.run(list(map(str, cmd)), capture_output=True, text=True,
                         env=None if env is None else {**os.environ, **env})
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} exited {res.returncode}:\n{res.stdout}{res.stderr}")
    return res.stdout


def check(exe: Path, inputs: Inputs) -> tuple[float, dict[str, float]]:
    """(worst relative difference, {field: worst relative difference}) of Pinocchio against
    `<prefix>_terms` over the states: max |pin - ifpc| / max |ifpc| per field. Raises above 1e-9."""
    res = subprocess.run([str(exe), *inputs.args(), "check"], capture_output=True, text=True)
    fields = {m[1]: float(m[2]) for m in re.finditer(r"^field (\S+) abs \S+ rel (\S+)$", res.stdout, re.M)}
    m = re.search(r"^check states \d+ rel_max (\S+)$", res.stdout, re.M)
    if res.returncode != 0 or m is None:
        raise RuntimeError(f"Pinocchio and the generated terms differ (or the check failed):\n{res.stdout}{res.stderr}")
    return float(m[1]), fields


def time_kernels(exe: Path, inputs: Inputs, reps: int, block: int = 100, rounds: int = 1) -> dict[str, float]:
    """Median time per call in us of pinocchio_terms, ifpc_terms, pinocchio_angle and ifpc_angle, measured in
    one run: rounds of `block` calls of each kernel in turn, `reps` calls each. With rounds > 1, the
    program runs that many times and each kernel keeps its lowest median (the least disturbed run)."""
    best: dict[str, float] = {}
    for _ in range(rounds):
        out = _run([exe, *inputs.args(), "time", reps, block])
        for m in re.finditer(r"^time (\S+) median_us (\S+)", out, re.M):
            best[m[1]] = min(best.get(m[1], math.inf), float(m[2]))
    return best


def callgrind(cmd: list, function: str, calls: int) -> float:
    """Instructions per call of `function` (its inclusive count under callgrind, over `calls` calls)."""
    import tick_benchmark  # benchmarks/, beside this file: the environment of every callgrind run

    if shutil.which("valgrind") is None:
        raise BuildError("valgrind not found (apt-get install valgrind)")
    out_file = Path(_run(["mktemp", "--suffix=.callgrind"]).strip())
    try:
        _run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}", f"--toggle-collect={function}",
              *cmd], env=tick_benchmark.CALLGRIND_ENV)
        text = out_file.read_text()
    finally:
        out_file.unlink(missing_ok=True)
    m = re.search(r"^totals:\s+(\d+)", text, re.M) or re.search(r"^summary:\s+(\d+)", text, re.M)
    if m is None:
        raise RuntimeError(f"no totals in callgrind output of {cmd}")
    return int(m[1]) / calls


def write_section(doc: Path, begin: str, end: str, heading: str, table: str) -> None:
    """Put `table` between the markers begin / end of doc, or append it under `heading` if they are missing."""
    text = doc.read_text(encoding="utf-8")
    block = f"{begin}\n{table}\n{end}"
    if begin in text and end in text:
        text = re.sub(re.escape(begin) + r".*?" + re.escape(end), lambda _: block, text, count=1, flags=re.S)
    else:
        text = text.rstrip("\n") + f"\n\n## {heading}\n\n" + block + "\n"
    doc.write_text(text, encoding="utf-8")
