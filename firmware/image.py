"""One robot in one real type: compile its generated folder and the runtime, link the minimal
image (image_main.c), measure sizes and stack, check the firmware rules."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import ifpc.runtime
from ifpc import bundled
from ifpc.manifest import Manifest
from ifpc.runtime.build import BuildError, run

from . import elf
from .rules import check_image, check_rules
from .stack import stack_report
from .toolchain import CPU, LDFLAGS, Job, compile_all, tool
from .violations import Violation, passed

RUNTIME_C = Path(ifpc.runtime.__file__).resolve().parent / "c"
IMAGE_MAIN = Path(__file__).resolve().parent / "image_main.c"
REALS = ("double", "float")
ENTRIES = ("ifpc_tick", "ifpc_init", "ifpc_reset")   # runtime entry points measured (with <prefix>_terms)

# Part the report is judged against.
FLASH_BYTES = 1024 * 1024
RAM_BYTES = 192 * 1024


def robots() -> list[str]:
    """The bundled robots, by config name (the prefix of their generated folder)."""
    return sorted(bundled.generated_folder(n).name for n in bundled.names())


@dataclass
class Build:
    """The measurements and findings of one build (the JSON report's `builds` entries)."""

    robot: str
    real: str
    folder: str
    generated: dict = field(default_factory=dict)       # text, data, bss over the objects; objects
    runtime_size: dict = field(default_factory=dict)    # the same for runtime/c
    terms_object: dict = field(default_factory=dict)    # <prefix>_terms.o alone
    image: dict = field(default_factory=dict)           # text, data, bss, flash, ram_static, ram_total
    structs: dict = field(default_factory=dict)         # caller-owned struct sizes on the target
    stack: dict = field(default_factory=dict)           # stack.stack_report, and worst
    loops: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)          # rule -> passed, fits_flash, fits_ram, external_calls
    violations: list[Violation] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations


def float_folder(robot: str, build_dir: Path) -> Path:
    """The bundled robot's folder derived again with --real float into the build folder (rewritten only if stale)."""
    from ifpc.derive.codegen import diff_folder, write_folder
    from ifpc.derive.pipeline import derive

    res = derive(bundled.config_path(robot), out=build_dir / f"{robot}-float" / robot, real="float")
    if diff_folder(res.files, res.dest):
        write_folder(res.files, res.dest)
    return res.dest


def link(folder: Path, name: str, real: str, defines: list[str], objs, img_dir: Path) -> Path:
    """image_main.c compiled and linked with the objects and newlib-nano's libm; the ELF's path (a .map beside it)."""
    img_dir.mkdir(parents=True, exist_ok=True)
    elf_path = img_dir / f"{name}_{real}.elf"
    main_obj = img_dir / "image_main.o"
    run([tool("gcc"), *CPU, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", *defines, f"-DFW_REAL={real}",
         f"-I{folder / 'include'}", f"-I{RUNTIME_C}", "-c", str(IMAGE_MAIN), "-o", str(main_obj)], "image_main.c")
    run([tool("gcc"), *LDFLAGS, str(main_obj), *[str(o.obj) for o in objs], "-lm",
         f"-Wl,-Map={img_dir / (elf_path.stem + '.map')}", "-o", str(elf_path)], f"link {elf_path.name}")
    return elf_path


def build(robot: str, real: str, build_dir: Path, jobs: int | None = None) -> Build:
    """Compile, link, measure and check `robot` (a bundled robot's name) in `real`, under build_dir/<robot>-<real>/."""
    folder = bundled.generated_folder(robot) if real == "double" else float_folder(robot, build_dir)
    manifest = Manifest.load(folder)
    if manifest.real != real:
        raise BuildError(f"{folder}: real type {manifest.real}, expected {real}")
    name = manifest.robot.name
    b = Build(robot, real, str(folder))
    out = build_dir / f"{robot}-{real}"
    include_dirs = [folder / "include", RUNTIME_C]
    defines = [f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}"] + (["-DIFPC_REAL=float"] if real == "float" else [])
    gen_src = sorted((folder / "src").glob("*.c"))
    rt_src = sorted(RUNTIME_C.glob("*.c"))
    objs = compile_all([Job(s, "generated", (folder / "include",)) for s in gen_src]
                       + [Job(s, "runtime", tuple(include_dirs), tuple(defines)) for s in rt_src], out / "obj", jobs)
    gen = [o for o in objs if o.kind == "generated"]
    rt = [o for o in objs if o.kind == "runtime"]
    b.generated = elf.total(o.obj for o in gen) | {"objects": len(gen)}
    b.runtime_size = elf.total(o.obj for o in rt) | {"objects": len(rt)}
    b.terms_object = elf.berkeley(next(o for o in gen if o.obj.stem == f"{name}_terms").obj)

    rules = check_rules(objs, gen_src, rt_src, include_dirs, defines, real)
    b.loops = rules.loops

    image = link(folder, name, real, defines, objs, out / "image")
    syms = elf.nm(image)
    violations = rules.violations + check_image(syms, image.name)
    sizes = {s.name: s.size for s in syms}
    b.structs = {k: sizes.get(f"fw_{k}", 0) for k in ("state", "gains", "ref", "out")}
    b.structs["terms (in state)"] = elf.sizeof(f"{name}.h", f"{name}_terms_t", [folder / "include"])
    img = elf.berkeley(image)
    b.image = img | {"flash": img["text"] + img["data"], "ram_static": img["data"] + img["bss"]}

    b.stack = stack_report(image, rules.su, rules.graph, rules.defined, [f"{name}_terms", *ENTRIES], name)
    b.stack["worst"] = b.stack["ifpc_tick"]["with_library"]
    b.image["ram_total"] = b.image["ram_static"] + b.stack["worst"]
    b.checks = passed(violations) | {
        "fits_flash": b.image["flash"] <= FLASH_BYTES,
        "fits_ram": b.image["ram_total"] <= RAM_BYTES,
        "external_calls": sorted(rules.external),
    }
    b.violations = violations
    return b
