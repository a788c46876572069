"""The Cortex-M4F toolchain: Debian's arm-none-eabi-gcc, the flags, and compiling a source into
the shared compile cache (`ifpc.runtime.build`, under `cache_dir()/firmware`)."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ifpc.runtime.build import cached, compiler_id, content_key, headers, parallel, run

PREFIX = os.environ.get("ARM_PREFIX", "arm-none-eabi-")
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion", "-Wconversion",
        "-Wfloat-conversion", "-Werror=vla"]
CFLAGS = CPU + ["-O2"] + WARN + ["-ffunction-sections", "-fdata-sections", "-fstack-usage", "-fcallgraph-info=su"]
LDFLAGS = CPU + ["-O2", "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections",
                 "-Wl,-e,fw_entry"]

Kind = Literal["generated", "runtime"]


def tool(name: str) -> str:
    """The cross tool `name` (gcc, size, nm, objdump) with $ARM_PREFIX."""
    return PREFIX + name


def have_toolchain() -> bool:
    return shutil.which(tool("gcc")) is not None


def gcc_id() -> str:
    """First line of `arm-none-eabi-gcc --version`."""
    return compiler_id(tool("gcc"))


@dataclass(frozen=True)
class Obj:
    """One compiled object and its -fstack-usage / -fcallgraph-info outputs."""

    source: str
    kind: Kind
    obj: Path
    su: Path
    ci: Path


@dataclass(frozen=True)
class Job:
    """A source to compile, with its include directories and defines."""

    src: Path
    kind: Kind
    include_dirs: tuple[Path, ...]
    defines: tuple[str, ...] = ()


def compile_one(src: Path, kind: Kind, include_dirs: list[Path], defines: list[str], out_dir: Path) -> Obj:
    """Compile one source with CFLAGS (cached by content: source, the headers of include_dirs,
    compiler, flags) and copy its object, .su and .ci into out_dir."""
    src = Path(src)
    stem = src.stem
    key = content_key([src, *headers(include_dirs)], compiler=tool("gcc"), flags=[*CFLAGS, *defines])
    incs = [f"-I{Path(d).resolve()}" for d in include_dirs]
    # compiled in the entry's directory so that .su/.ci land there; the source path is absolute
    entry = cached(f"firmware/{key}", lambda tmp: run(
        [tool("gcc"), *CFLAGS, *defines, *incs, "-c", str(src.resolve()), "-o", f"{stem}.o"], src.name, cwd=tmp))
    out_dir.mkdir(parents=True, exist_ok=True)
    for ext in (".o", ".su", ".ci"):
        shutil.copyfile(entry / f"{stem}{ext}", out_dir / f"{stem}{ext}")
    return Obj(src.name, kind, out_dir / f"{stem}.o", out_dir / f"{stem}.su", out_dir / f"{stem}.ci")


def compile_all(jobs: list[Job], out_dir: Path, workers: int | None = None) -> list[Obj]:
    """Compile every job in parallel, the biggest sources first (so that the long compiles start
    at once), each into out_dir/<kind>/; the objects in that order."""
    order = sorted(jobs, key=lambda j: -j.src.stat().st_size)
    return parallel(lambda j: compile_one(j.src, j.kind, list(j.include_dirs), list(j.defines), out_dir / j.kind),
                    order, workers)
