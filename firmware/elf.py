"""Sizes and symbols of objects and images: .text/.data/.bss (arm-none-eabi-size), symbols (nm),
and the size of a C type on the target."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import NamedTuple, Sequence

from ifpc.runtime.build import run

from .toolchain import CPU, tool

WRITABLE_SECTIONS = (".data", ".bss", "COMMON", ".sdata", ".sbss", ".tbss", ".tdata")


class Symbol(NamedTuple):
    type: str      # nm's letter: U undefined, T/t text, D/d data, B/b bss, ...
    name: str
    size: int      # 0 when nm prints none


def section_sizes(path: Path) -> dict[str, int]:
    """Sizes of the allocated sections of an object or image (size -A), by section name."""
    out = {}
    for line in run([tool("size"), "-A", str(path)], "size").splitlines()[2:]:
        parts = line.split()
        if len(parts) >= 2 and parts[1].isdigit():
            out[parts[0]] = int(parts[1])
    return out


def berkeley(path: Path) -> dict[str, int]:
    """text (code + read-only data), data and bss, as arm-none-eabi-size prints them."""
    line = run([tool("size"), str(path)], "size").splitlines()[1].split()
    return {"text": int(line[0]), "data": int(line[1]), "bss": int(line[2])}


def total(paths) -> dict[str, int]:
    """berkeley() summed over several objects."""
    s = {"text": 0, "data": 0, "bss": 0}
    for p in paths:
        for k, v in berkeley(p).items():
            s[k] += v
    return s


def writable_bytes(path: Path) -> int:
    return sum(v for k, v in section_sizes(path).items() if k.startswith(WRITABLE_SECTIONS))


def nm(path: Path) -> list[Symbol]:
    """Every symbol of an object or image."""
    out = []
    for line in run([tool("nm"), "-S", str(path)], "nm").splitlines():
        parts = line.split()
        if len(parts) == 2:            # undefined: "U name"
            out.append(Symbol(parts[0], parts[1], 0))
        elif len(parts) == 3:          # no size: "addr T name"
            out.append(Symbol(parts[1], parts[2], 0))
        elif len(parts) == 4:
            out.append(Symbol(parts[2], parts[3], int(parts[1], 16)))
    return out


def sizeof(header: str, type_name: str, include_dirs: list[Path], defines: Sequence[str] = ()) -> int:
    """sizeof(type_name) on the target, from the symbol size of a probe object that defines one."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text(f'#include "{header}"\n{type_name} fw_probe;\n')
        obj = Path(tmp) / "probe.o"
        run([tool("gcc"), *CPU, "-std=c99", "-fno-common", *defines, *[f"-I{d}" for d in include_dirs],
             "-c", str(src), "-o", str(obj)], "probe")
        return {s.name: s.size for s in nm(obj)}.get("fw_probe", 0)
