"""One robot in one real type: compile its generated folder and the runtime, link the minimal
image (image_main.c), measure sizes and stack, check the firmware rules. build_pair does the same
for two instances in one image (the controllers of both feet, runtime/c/ifpc.h "Names and
instances"): each folder's objects with its own prefix, linked together with the memory handed
from one to the other (ifpc_export, ifpc_import)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import ifpc.runtime
from ifpc import bundled
from ifpc.manifest import SECOND_SUFFIX, Manifest
from ifpc.runtime.build import BuildError, run

from . import elf
from .rules import Rules, check_image, check_rules
from .stack import read_su, stack_report
from .toolchain import CPU, LDFLAGS, Job, Obj, compile_all, tool
from .violations import Rule, Violation, passed

RUNTIME_C = Path(ifpc.runtime.__file__).resolve().parent / "c"
IMAGE_MAIN = Path(__file__).resolve().parent / "image_main.c"
REALS = ("double", "float")
# runtime entry points measured (with <prefix>_terms); their symbols are <prefix>_ifpc_tick, ...
ENTRIES = ("ifpc_tick", "ifpc_init", "ifpc_reset")
# and in an image of two instances, the support exchange too
PAIR_ENTRIES = ENTRIES + ("ifpc_export", "ifpc_import")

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


def float_folder(robot: str, build_dir: Path, support: str = "first") -> Path:
    """The bundled robot's folder (support "second": its folder rooted at the second foot, <robot>_second)
    derived again with --real float into the build folder (rewritten only if stale)."""
    from ifpc.derive.codegen import diff_folder, write_folder
    from ifpc.derive.pipeline import derive

    name = robot + (SECOND_SUFFIX if support == "second" else "")
    res = derive(bundled.config_path(robot), out=build_dir / f"{name}-float" / name, real="float", support=support)
    if diff_folder(res.files, res.dest):
        write_folder(res.files, res.dest)
    return res.dest


def folder_of(spec: str, real: str, build_dir: Path) -> Path:
    """The generated folder of `spec` in `real`: a bundled robot's (by name), a committed folder
    generated/<name> (e.g. a folder rooted at the second foot, <robot>_second), or a path; for float, a
    bundled robot's or its second foot's folder derived again with --real float into build_dir."""
    if real == "double":
        path = bundled.generated_folder(spec)
        if not path.exists():
            path = bundled.data_root() / "generated" / str(spec)
        return path
    base = str(spec).removesuffix(SECOND_SUFFIX)
    if base != str(spec) and base in robots():
        return float_folder(base, build_dir, support="second")
    return float_folder(spec, build_dir)


def defines_of(name: str, real: str) -> list[str]:
    """The runtime's defines for a folder of prefix `name` in `real`."""
    return [f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}"] + (["-DIFPC_REAL=float"] if real == "float" else [])


@dataclass
class Instance:
    """One generated folder and the runtime compiled for it."""

    folder: Path
    name: str                  # its prefix
    defines: list[str]
    include_dirs: list[Path]
    gen_src: list[Path]
    objs: list[Obj]

    @property
    def gen(self) -> list[Obj]:
        return [o for o in self.objs if o.kind == "generated"]

    @property
    def rt(self) -> list[Obj]:
        return [o for o in self.objs if o.kind == "runtime"]


def compile_instance(folder: Path, real: str, obj_dir: Path, jobs: int | None = None, label: bool = False) -> Instance:
    """Every src/*.c of the folder and runtime/c/*.c with the folder's prefix, into obj_dir; label: name each
    object's source <prefix>/<file> (several instances in one rule check: their static functions stay apart)."""
    manifest = Manifest.load(folder)
    if manifest.real != real:
        raise BuildError(f"{folder}: real type {manifest.real}, expected {real}")
    name = manifest.robot.name
    include_dirs = [folder / "include", RUNTIME_C]
    defines = defines_of(name, real)
    gen_src = sorted((folder / "src").glob("*.c"))
    objs = compile_all([Job(s, "generated", (folder / "include",)) for s in gen_src]
                       + [Job(s, "runtime", tuple(include_dirs), tuple(defines)) for s in sorted(RUNTIME_C.glob("*.c"))],
                       obj_dir, jobs)
    if label:
        objs = [replace(o, source=f"{name}/{o.source}") for o in objs]
    return Instance(folder, name, defines, include_dirs, gen_src, objs)


def link(folder: Path, name: str, real: str, defines: list[str], objs, img_dir: Path,
         include_dirs: list[Path] | None = None, stem: str | None = None) -> Path:
    """image_main.c compiled (with defines and the include dirs, default the folder's and the runtime's) and
    linked with the objects and newlib-nano's libm; the ELF's path, <stem or name>_<real>.elf (a .map beside it)."""
    img_dir.mkdir(parents=True, exist_ok=True)
    elf_path = img_dir / f"{stem or name}_{real}.elf"
    main_obj = img_dir / "image_main.o"
    incs = [f"-I{d}" for d in (include_dirs or [folder / "include", RUNTIME_C])]
    run([tool("gcc"), *CPU, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", *defines, f"-DFW_REAL={real}",
         *incs, "-c", str(IMAGE_MAIN), "-o", str(main_obj)], "image_main.c")
    run([tool("gcc"), *LDFLAGS, str(main_obj), *[str(o.obj) for o in objs], "-lm",
         f"-Wl,-Map={img_dir / (elf_path.stem + '.map')}", "-o", str(elf_path)], f"link {elf_path.name}")
    return elf_path


def generated_functions(inst: Instance) -> set[str]:
    """The functions of an instance's generated objects (-fstack-usage)."""
    return {fn for o in inst.gen for fn in read_su(o.su)}


def _finish(b: Build, image: Path, rules: Rules, violations: list[Violation], stack: dict, worst: str) -> Build:
    """Image sizes, the stack and the checks of a linked build."""
    img = elf.berkeley(image)
    b.image = img | {"flash": img["text"] + img["data"], "ram_static": img["data"] + img["bss"]}
    b.stack = stack
    b.stack["worst"] = b.stack[worst]["with_library"]
    b.image["ram_total"] = b.image["ram_static"] + b.stack["worst"]
    b.checks = passed(violations) | {
        "fits_flash": b.image["flash"] <= FLASH_BYTES,
        "fits_ram": b.image["ram_total"] <= RAM_BYTES,
        "external_calls": sorted(rules.external),
    }
    b.violations = violations
    return b


def build(robot: str, real: str, build_dir: Path, jobs: int | None = None) -> Build:
    """Compile, link, measure and check `robot` (a bundled robot's name) in `real`, under build_dir/<robot>-<real>/."""
    folder = bundled.generated_folder(robot) if real == "double" else float_folder(robot, build_dir)
    out = build_dir / f"{robot}-{real}"
    inst = compile_instance(folder, real, out / "obj", jobs)
    name = inst.name
    b = Build(robot, real, str(folder))
    b.generated = elf.total(o.obj for o in inst.gen) | {"objects": len(inst.gen)}
    b.runtime_size = elf.total(o.obj for o in inst.rt) | {"objects": len(inst.rt)}
    b.terms_object = elf.berkeley(next(o for o in inst.gen if o.obj.stem == f"{name}_terms").obj)

    rules = check_rules(inst.objs, inst.gen_src, sorted(RUNTIME_C.glob("*.c")), inst.include_dirs, inst.defines, real)
    b.loops = rules.loops

    image = link(folder, name, real, inst.defines, inst.objs, out / "image")
    syms = elf.nm(image)
    violations = rules.violations + check_image(syms, image.name)
    sizes = {s.name: s.size for s in syms}
    b.structs = {k: sizes.get(f"fw_{k}", 0) for k in ("state", "gains", "ref", "out")}
    b.structs["terms (in state)"] = elf.sizeof(f"{name}.h", f"{name}_terms_t", [folder / "include"])
    # the report keys the runtime entries by their unprefixed names (ifpc_tick: the symbol <prefix>_ifpc_tick)
    entries = {f"{name}_terms": f"{name}_terms"} | {e: f"{name}_{e}" for e in ENTRIES}
    stack = stack_report(image, rules.su, rules.graph, rules.defined, entries, generated_functions(inst))
    return _finish(b, image, rules, violations, stack, "ifpc_tick")


OBJECTS_PAIR = "instances"   # `where` of a clash between the objects of two instances
GLOBAL_DEFINED = "TDRBCGS"  # nm letters of an external symbol an object defines (lower case: file-local)


def duplicate_definitions(objs: list[Obj]) -> list[Violation]:
    """A violation per external symbol that more than one object defines (two instances must not clash)."""
    where: dict[str, list[str]] = {}
    for o in objs:
        for sym in elf.nm(o.obj):
            if sym.type in GLOBAL_DEFINED:
                where.setdefault(sym.name, []).append(o.source)
    return [Violation(Rule.GLOBALS, OBJECTS_PAIR, f"'{sym}' defined in {', '.join(srcs)}")
            for sym, srcs in sorted(where.items()) if len(srcs) > 1]


def build_pair(specs: tuple[str, str], real: str, build_dir: Path, jobs: int | None = None) -> Build:
    """Two instances in one image (folder_of each spec: e.g. talos_rf and talos_rf_second, the controllers of both
    feet): each folder and the runtime compiled with the folder's prefix, the firmware rules checked on each
    instance and no external symbol defined twice, image_main.c in its two-instance form linked with both (both
    ticks, and the memory handed from the first to the second: ifpc_export, ifpc_import); the stack from every
    entry of both instances, keyed by symbol. Under build_dir/<a>+<b>-<real>/."""
    folders = [folder_of(s, real, build_dir) for s in specs]
    label = "+".join(Path(f).name for f in folders)
    out = build_dir / f"{label}-{real}"
    insts = [compile_instance(f, real, out / "obj" / Path(f).name, jobs, label=True) for f in folders]
    if insts[0].name == insts[1].name:
        raise BuildError(f"build_pair: both folders have the prefix {insts[0].name}")
    b = Build(label, real, ", ".join(str(f) for f in folders))
    all_objs = [o for i in insts for o in i.objs]
    gen = [o for i in insts for o in i.gen]
    rt = [o for i in insts for o in i.rt]
    b.generated = elf.total(o.obj for o in gen) | {"objects": len(gen)}
    b.runtime_size = elf.total(o.obj for o in rt) | {"objects": len(rt)}
    b.terms_object = elf.berkeley(next(o for o in insts[0].gen if o.obj.stem == f"{insts[0].name}_terms").obj)

    per = [check_rules(i.objs, i.gen_src, sorted(RUNTIME_C.glob("*.c")), i.include_dirs, i.defines, real) for i in insts]
    rules = Rules([v for r in per for v in r.violations],
                  {k: v for r in per for k, v in r.su.items()},
                  {k: v for r in per for k, v in r.graph.items()},
                  set().union(*(r.defined for r in per)),
                  set().union(*(r.external for r in per)) - set().union(*(r.defined for r in per)),
                  {i.name: r.loops for i, r in zip(insts, per)})
    b.loops = rules.loops
    violations = rules.violations + duplicate_definitions(all_objs)

    a, s = insts
    defines = [f"-DFW_PREFIX1={a.name}", f"-DFW_PREFIX1_UC={a.name.upper()}", f"-DFW_PREFIX2={s.name}",
               f"-DFW_PREFIX2_UC={s.name.upper()}"] + (["-DIFPC_REAL=float"] if real == "float" else [])
    image = link(folders[0], a.name, real, defines, all_objs, out / "image",
                 include_dirs=[a.folder / "include", s.folder / "include", RUNTIME_C], stem=label.replace("+", "_"))
    syms = elf.nm(image)
    violations += check_image(syms, image.name)
    sizes = {sy.name: sy.size for sy in syms}
    b.structs = {k: sizes.get(f"fw_{k}", 0) for k in ("state_a", "state_b", "gains_a", "gains_b", "ref_a", "ref_b", "out_a",
                                                      "out_b", "handover")}
    entries = {f"{i.name}_{e}": f"{i.name}_{e}" for i in insts for e in ("terms", *PAIR_ENTRIES)}
    stack = stack_report(image, rules.su, rules.graph, rules.defined, entries,
                         generated_functions(a) | generated_functions(s))
    worst = max((f"{i.name}_ifpc_tick" for i in insts), key=lambda e: stack[e]["with_library"])
    return _finish(b, image, rules, violations, stack, worst)
