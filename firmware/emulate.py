#!/usr/bin/env python3
"""One control tick on an emulated Cortex-M4F: instructions, estimated cycles and time per tick.

    python firmware/emulate.py                              # both bundled robots, float
    python firmware/emulate.py --robot talos_rf --real float --real double --validate --markdown

For each robot and real type it links the image firmware/cross_compile.py links (the same objects,
flags and firmware/image_main.c, through the same compile cache: the same ELF, without the rule
checks), maps the ELF's PT_LOAD segments (program headers read with `struct`) into the `unicorn`
emulator (UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS, CPU model UC_CPU_ARM_CORTEX_M4), zeroes .bss,
sets up a 256 kB main stack, sets CPACR's CP10/CP11 to full access as a reset handler does, and calls
the image's own functions by the AAPCS (hard-float) with a return address where emulation stops:
ifpc_init(&fw_state, dt, second foot), ifpc_reset(&fw_state, fw_theta, fw_dtheta), then one
ifpc_tick(&fw_state, &fw_gains, fw_theta, fw_dtheta, NULL, &fw_ref, &fw_out), which evaluates
`<prefix>_terms` and runs the control law (their symbols carry the folder's prefix:
<prefix>_ifpc_init, ..., runtime/c/ifpc.h "Names and instances"). The statics' addresses come from the ELF symbols (nm);
gains and references are written into them in the target's layout, which is the host's
(ifpc_layout: only ifpc_real, int and unsigned fields; the struct sizes are checked against the
symbol sizes). The inputs are random states and references as tests/firmware/test_float_runtime.py
draws them, in single support and (a robot with a second foot) double support, each with the
default gains and again with every solve damped (rcond thresholds 0.999: the tick's longest path).
The host build of the same folder (`ifpc.runtime.controller.Controller`) runs the same ticks;
tests/firmware/test_emulate.py compares the outputs.

Counting: a UC_HOOK_BLOCK hook counts every translation block run (its instructions from
`arm-none-eabi-objdump -d`) and every non-sequential transfer; a UC_HOOK_CODE hook on each
instruction inside an IT block counts those whose condition passed (unicorn runs no code hook for
a failed one). --validate also counts every instruction with UC_HOOK_CODE and checks the two agree.
Cycles, from the Cortex-M4 Technical Reference Manual (instruction timings, table 3-1, and the
FPU's instruction table), for zero-wait-state memory:

  1        data processing, moves, compares, shifts, bit fields, extends, IT, NOP, barriers;
           MUL, MLA, MLS, SMULL, UMULL, SMLAL, UMLAL (the M4's single-cycle multiplier);
  12       SDIV, UDIV (2 to 12, early termination);
  2        LDR* (and STR* with a register offset); 1 when it directly follows a single load whose
           result is not one of its address registers (the TRM's pipelined neighbours: N loads in
           a row take N + 1; nothing pipelines after a store); STR* with an immediate offset: 1
           (the TRM: "always one cycle", the write buffer);
  2        VLDR, VSTR .32 (3 for .64), pipelined after a single load like LDR;
  3        LDRD, STRD;
  1 + N    LDM, STM, PUSH, POP, VLDM, VSTM, VPUSH, VPOP (N registers, in 32-bit words);
  1        VADD, VSUB, VMUL, VNMUL, VABS, VNEG, VCMP, VCVT, VMOV, VMRS, VMSR (.F32);
  2        VMOV of two core registers to or from a D register or an S pair;
  3        VMLA, VMLS, VNMLA, VNMLS, VFMA, VFMS, VFNMA, VFNMS (.F32);
  14       VDIV, VSQRT (.F32);
  + P      every taken branch or write to the PC (B, BL, BX, BLX, CBZ, CBNZ, TBB/TBH (3 + P),
           POP/LDM/LDR into PC, ...), P = 2 (the pipeline refill, 1 to 3 in the TRM); a branch
           not taken costs its base cycle only;
  1        an instruction of an IT block whose condition failed.

Software double arithmetic (`__aeabi_dadd`, `__muldf3`, ...: the double build only) and newlib's
libm (`sinf`, `cosf`) get no fixed cost: their instructions are emulated and costed like ours.
"low" and "high" bound the rule: P = 1, SDIV = 2, IT folded (0) against P = 3, SDIV = 12, IT 1,
STR 2 and no load pipelining. The us are cycles / 168 MHz (an STM32F4-class Cortex-M4F) and
/ 480 MHz (the same cycle count at an STM32H7's clock: an M7 dual-issues, so that is pessimistic
there). Needs `unicorn` (pip: unicorn>=2.1.4,<2.2) and arm-none-eabi-gcc. docs/benchmarks.md,
"Microcontroller", has the numbers and what the rule leaves out.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import re
import struct
import sys
import time
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

if not __package__:
    # run as a script: import this folder as the package `firmware` of the checkout
    _HERE = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
    sys.path.insert(0, str(_HERE.parent))

import numpy as np  # noqa: E402

from ifpc import bundled  # noqa: E402
from ifpc.manifest import Manifest  # noqa: E402
from ifpc.runtime.build import BuildError, run  # noqa: E402

from firmware import image  # noqa: E402
from firmware.toolchain import Job, compile_all, have_toolchain, tool  # noqa: E402

CLOCKS_MHZ = (168, 480)
PERIOD_S = 0.005                      # the controller's period (ifpc.runtime.controller.DEFAULT_DT)

# Emulated memory besides the image's segments.
PAD = 0x1000_0000                     # return address of every call: emulation stops when PC reaches it
                                      # (page 0 stays unmapped: a NULL dereference faults)
STACK_BASE, STACK_SIZE = 0x2000_0000, 256 * 1024   # main stack (SRAM region), SP starts at the top
STACK_FILL = 0xA5                     # painted before each call: the untouched bytes give the stack high-water mark
SCS_BASE, CPACR = 0xE000_E000, 0xE000_ED88         # System Control Space page, Coprocessor Access Control
PAGE = 0x1000
TIMEOUT_US = 30 * 60 * 1_000_000


# -- image ---------------------------------------------------------------------------------------------------
@dataclass
class Image:
    robot: str
    real: str
    name: str          # the folder's prefix
    folder: Path
    elf: Path


def link_image(robot: str, real: str, build_dir: Path, jobs: int | None = None) -> Image:
    """The image firmware/image.py links for `robot` in `real` (same objects, defines and image_main.c,
    compiled through the shared cache), under build_dir/<robot>-<real>/image/, without the rule checks."""
    folder = bundled.generated_folder(robot) if real == "double" else image.float_folder(robot, build_dir)
    manifest = Manifest.load(folder)
    if manifest.real != real:
        raise BuildError(f"{folder}: real type {manifest.real}, expected {real}")
    name = manifest.robot.name
    defines = [f"-DIFPC_PREFIX={name}", f"-DIFPC_PREFIX_UC={name.upper()}"] + (["-DIFPC_REAL=float"] if real == "float" else [])
    include_dirs = (folder / "include", image.RUNTIME_C)
    out = build_dir / f"{robot}-{real}"
    objs = compile_all([Job(s, "generated", (folder / "include",)) for s in sorted((folder / "src").glob("*.c"))]
                       + [Job(s, "runtime", include_dirs, tuple(defines)) for s in sorted(image.RUNTIME_C.glob("*.c"))],
                       out / "obj", jobs)
    elf = image.link(folder, name, real, defines, objs, out / "image")
    return Image(robot, real, name, folder, elf)


# -- ELF: segments, symbols, instructions ----------------------------------------------------------------------
def load_segments(path: Path) -> tuple[int, list[tuple[int, bytes, int]]]:
    """The entry point and the PT_LOAD segments (vaddr, file bytes, memsz) of a 32-bit little-endian ARM ELF."""
    data = Path(path).read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        raise ValueError(f"{path}: not a 32-bit little-endian ELF")
    (_, e_machine, _, e_entry, e_phoff, _, _, _, e_phentsize, e_phnum) = struct.unpack_from("<HHIIIIIHHH", data, 16)
    if e_machine != 40:  # EM_ARM
        raise ValueError(f"{path}: e_machine {e_machine}, not ARM")
    segs = []
    for i in range(e_phnum):
        p_type, p_offset, p_vaddr, _, p_filesz, p_memsz, _, _ = struct.unpack_from("<8I", data, e_phoff + i * e_phentsize)
        if p_type == 1 and p_memsz:  # PT_LOAD
            segs.append((p_vaddr, data[p_offset:p_offset + p_filesz], p_memsz))
    return e_entry, segs


@dataclass(frozen=True)
class Symbol:
    name: str
    addr: int
    size: int
    type: str


def symbols(path: Path) -> dict[str, Symbol]:
    """The image's symbols with an address (nm -S), by name (a local static shadowing a global: the first)."""
    out: dict[str, Symbol] = {}
    for line in run([tool("nm"), "-S", str(path)], "nm").splitlines():
        parts = line.split()
        if len(parts) == 4:
            s = Symbol(parts[3], int(parts[0], 16), int(parts[1], 16), parts[2])
        elif len(parts) == 3:
            s = Symbol(parts[2], int(parts[0], 16), 0, parts[1])
        else:
            continue
        out.setdefault(s.name, s)
    return out


COND = {"eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le", "al"}

# base mnemonic -> class; the class's cycles are in CostModel.
_CLASSES = {
    "alu": """adc add addw adr and asr bfc bfi bic clz cmn cmp eor lsl lsr mov movt movw mvn neg nop orn orr rbit rev rev16
              revsh ror rrx rsb sbc sbfx sel ssat sxtab sxtah sxtb sxth teq tst ubfx usat uxtab uxtah uxtb uxth sub subw
              qadd qsub qdadd qdsub uqadd8 uqsub8 sadd8 uadd8 ssub8 usub8 pkhbt pkhtb dmb dsb isb sev wfi wfe yield""",
    "it": "it itt ite ittt itte itet itee itttt ittte ittet ittee itett itete iteet iteee",
    "mul": """mul mla mls smull umull smlal umlal umaal smulbb smulbt smultb smultt smulwb smulwt smlabb smlabt smlatb
              smlatt smlawb smlawt smmul smmla smmls smlad smlsd smuad smusd smlald smlsld usad8 usada8""",
    "div": "sdiv udiv",
    "load": "ldr ldrb ldrh ldrsb ldrsh ldrt ldrbt ldrht ldrsbt ldrsht ldrex ldrexb ldrexh",
    "store": "str strb strh strt strbt strht strex strexb strexh",
    "ldrd": "ldrd strd",
    "multiple": "ldm ldmia ldmfd ldmdb ldmea stm stmia stmea stmdb stmfd push pop",
    "branch": "b bl bx blx cbz cbnz",
    "table": "tbb tbh",
    "vload": "vldr",
    "vstore": "vstr",
    "vmultiple": "vldm vldmia vldmdb vstm vstmia vstmdb vpush vpop",
    "fp": "vadd vsub vmul vnmul vabs vneg vcmp vcmpe vcvt vcvtr vcvtb vcvtt vmov vmrs vmsr",
    "fmac": "vmla vmls vnmla vnmls vfma vfms vfnma vfnms",
    "fdiv": "vdiv vsqrt",
}
CLASS_OF = {m: c for c, ms in _CLASSES.items() for m in ms.split()}
LOAD_STORE_SINGLE = {"load", "store", "vload", "vstore"}
SINGLE_LOADS = {"load", "vload"}


def base_mnemonic(mnemonic: str) -> str:
    """`ldrne.w` -> `ldr`, `movs` -> `mov`, `bls` -> `b`, `vmovgt.f32` -> `vmov`, `addseq` -> `add` (UAL: op{s}{cond})."""
    m = mnemonic.split(".")[0].lower()
    cands = [m]
    if m[-2:] in COND:
        cands.append(m[:-2])
    cands += [c[:-1] for c in list(cands) if c.endswith("s")]
    return next((c for c in cands if c in CLASS_OF), m)


@dataclass(frozen=True)
class Insn:
    addr: int
    size: int            # bytes, 2 or 4
    mnemonic: str        # as objdump prints it, e.g. ldr.w, vaddeq.f32
    ops: str
    cls: str             # a key of _CLASSES, or "other"
    words: int           # registers moved by a load/store multiple (32-bit words), else 0
    wide: bool           # VLDR/VSTR/VMOV of a D register
    reg_offset: bool = False   # a single load/store addressed [Rn, Rm{, lsl #k}]
    dest: str = ""             # a single load's destination register
    addr_regs: tuple[str, ...] = ()   # a single load/store's address registers
    in_it: bool = False  # in an IT block (conditional: issued even when its condition fails)
    after_load: bool = False   # the instruction just before it in memory is a single load (LDR*, VLDR) whose
                               # destination is not one of this load/store's address registers (pipelined)


_DREG = re.compile(r"\bd\d+\b")
_SREG = re.compile(r"\bs\d+\b")
_CORE = re.compile(r"r\d+|ip|lr|sl|fp|sb|sp|pc")


def _reglist_words(ops: str) -> int:
    """32-bit words in a register list {r4-r7, lr} or {d8-d9} or {s16-s17}."""
    m = re.search(r"\{([^}]*)\}", ops)
    if not m:
        return 0
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        width = 2 if part.startswith("d") else 1
        if "-" in part:
            a, b = (int(re.sub(r"\D", "", x)) for x in part.split("-"))
            n += (b - a + 1) * width
        elif part:
            n += width
    return n


def classify(addr: int, size: int, mnemonic: str, ops: str) -> Insn:
    b = base_mnemonic(mnemonic)
    cls = CLASS_OF.get(b, "other")
    words = _reglist_words(ops) if cls in ("multiple", "vmultiple") else 0
    wide = False
    if cls in ("vload", "vstore"):
        wide = bool(_DREG.search(ops.split(",")[0]))
    elif b == "vmov":
        regs = [r.strip() for r in ops.split(",")]
        # vmov d0, r0, r1 / vmov r0, r1, d0 / vmov s0, s1, r0, r1: two core registers at once
        wide = len(regs) >= 3 and any(_DREG.fullmatch(r) or _SREG.fullmatch(r) for r in regs) \
            and sum(bool(_CORE.fullmatch(r)) for r in regs) == 2
    reg_offset, dest, addr_regs = False, "", ()
    if cls in LOAD_STORE_SINGLE:
        m = re.search(r"\[([^\]]*)\]", ops)
        addr_regs = tuple(r.strip() for r in m.group(1).split(",") if _CORE.fullmatch(r.strip())) if m else ()
        reg_offset = len(addr_regs) > 1
        dest = ops.split(",")[0].strip()
    return Insn(addr, size, mnemonic, ops, cls, words, wide, reg_offset, dest, addr_regs)


def disassemble(path: Path) -> dict[int, Insn]:
    """Every instruction of the image's code (objdump -d; literal pools, marked data, are left out), by address."""
    out: dict[int, Insn] = {}
    line_re = re.compile(r"^\s*([0-9a-f]+):\t([0-9a-f ]+?)\s*\t(\S+)(?:\t(.*))?$")
    for line in run([tool("objdump"), "-d", str(path)], "objdump").splitlines():
        m = line_re.match(line)
        if not m or m.group(3).startswith("."):
            continue
        addr, raw, mnem, ops = int(m.group(1), 16), m.group(2), m.group(3), (m.group(4) or "").split(";")[0].split("@")[0].strip()
        size = sum(len(w) for w in raw.split()) // 2
        out[addr] = classify(addr, size, mnem, ops)
    return annotate(out)


def annotate(insns: dict[int, Insn]) -> dict[int, Insn]:
    """The instructions (by address) with in_it and after_load set from their neighbours in memory."""
    out = dict(insns)
    it_left, prev = 0, None
    for a in sorted(out):
        i = out[a]
        contiguous = prev is not None and prev.addr + prev.size == a
        flags = {"in_it": it_left > 0 and contiguous,
                 "after_load": contiguous and prev.cls in SINGLE_LOADS and prev.dest not in i.addr_regs}
        it_left = len(base_mnemonic(i.mnemonic)) - 1 if i.cls == "it" else max(it_left - 1, 0) if contiguous else 0
        out[a] = prev = replace(i, **flags)
    return out


# -- cycle model ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CostModel:
    """Cycles per instruction class (Cortex-M4 TRM; see the module doc)."""

    P: int = 2                 # pipeline refill of a taken branch (TRM: 1 to 3)
    div: int = 12              # SDIV/UDIV (TRM: 2 to 12)
    it: int = 1                # IT (TRM: may fold onto a preceding 16-bit instruction: 0)
    pipeline: bool = True      # neighbouring single loads and stores pipelined (N + 1)
    str_imm: int = 1           # STR with an immediate offset (TRM: "always one cycle", the write buffer)

    def base(self, i: Insn) -> int:
        c = i.cls
        if c == "store" and not i.reg_offset:
            return self.str_imm
        if c in ("load", "store"):
            return 2
        if c in ("vload", "vstore"):
            return 3 if i.wide else 2
        if c == "ldrd":
            return 3
        if c in ("multiple", "vmultiple"):
            return 1 + i.words
        if c == "div":
            return self.div
        if c == "it":
            return self.it
        if c == "table":
            return 3            # the load, the add (+ P)
        if c == "fp":
            return 2 if i.wide else 1
        if c == "fmac":
            return 3
        if c == "fdiv":
            return 14
        return 1                # alu, mul, branch (+ P when taken), other


ESTIMATE = CostModel()
LOW = CostModel(P=1, div=2, it=0)
HIGH = CostModel(P=3, div=12, it=1, pipeline=False, str_imm=2)


@dataclass
class Profile:
    """What one emulated call executed: instructions issued per address (every instruction of every translation
    block run, IT-skipped ones included), the IT-block instructions whose condition passed, and the
    non-sequential transfers."""

    counts: Counter = field(default_factory=Counter)   # address -> times issued
    executed: Counter = field(default_factory=Counter) # address in an IT block -> times its condition passed
    jumps: Counter = field(default_factory=Counter)    # (from address, to address) -> times, to != from + size
    check: Counter | None = None                       # validate=True: address -> times UC_HOOK_CODE saw it run

    @property
    def instructions(self) -> int:
        return sum(self.counts.values())

    def skipped(self, insns: dict[int, Insn]) -> int:
        """IT-block instructions issued with their condition failing."""
        return sum(n - self.executed.get(a, 0) for a, n in self.counts.items() if insns[a].in_it)

    def cycles(self, insns: dict[int, Insn], model: CostModel = ESTIMATE) -> dict:
        """Estimated cycles: total, by class, and the parts of the rule (base, branch refills, pipelining saved)."""
        taken_from: Counter = Counter()
        entered: Counter = Counter()
        for (a, b), n in self.jumps.items():
            taken_from[a] += n
            entered[b] += n
        by_class: Counter = Counter()
        base = refill = saved = 0
        for a, n in self.counts.items():
            i = insns[a]
            run = self.executed.get(a, 0) if i.in_it else n      # a skipped IT instruction: one cycle
            c = model.base(i) * run + (n - run)
            r = model.P * taken_from.get(a, 0)
            s = 0
            if model.pipeline and i.cls in LOAD_STORE_SINGLE and i.after_load and model.base(i) > 1:
                # one cycle less for every sequential arrival at a: it comes from the single load just before it
                s = max(min(run, n - entered.get(a, 0)), 0)
            by_class[i.cls] += c + r - s
            base += c
            refill += r
            saved += s
        return {"total": base + refill - saved, "base": base, "refill": refill, "pipelined_saved": saved,
                "by_class": dict(by_class)}

    def by_function(self, insns: dict[int, Insn], funcs: list[Symbol], model: CostModel = ESTIMATE) -> dict[str, dict]:
        """Instructions and estimated cycles per function of the image (each address attributed to its symbol)."""
        starts = [f.addr for f in funcs]

        def owner(a: int) -> str:
            k = bisect.bisect_right(starts, a) - 1
            return funcs[k].name if k >= 0 else "?"

        parts: dict[str, Profile] = defaultdict(Profile)
        for a, n in self.counts.items():
            parts[owner(a)].counts[a] = n
        for a, n in self.executed.items():
            parts[owner(a)].executed[a] = n
        for (a, b), n in self.jumps.items():
            parts[owner(a)].jumps[(a, b)] = n
        return {name: {"instructions": p.instructions, "cycles": p.cycles(insns, model)["total"]} for name, p in parts.items()}


# -- the emulated Cortex-M4F ------------------------------------------------------------------------------------
class EmulationError(RuntimeError):
    pass


class Machine:
    """The image in unicorn's Cortex-M4: segments mapped, stack, FPU enabled; call() runs one of its functions."""

    def __init__(self, elf: Path):
        import unicorn
        from unicorn import arm_const as A

        self.U, self.A = unicorn, A
        self.elf = Path(elf)
        self.entry, segs = load_segments(self.elf)
        self.syms = symbols(self.elf)
        self.insns = disassemble(self.elf)
        self.it_addrs = sorted(a for a, i in self.insns.items() if i.in_it)
        self.funcs = sorted((s for s in self.syms.values() if s.type in "Tt" and s.size), key=lambda s: s.addr)
        uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB | unicorn.UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(A.UC_CPU_ARM_CORTEX_M4)
        self.uc = uc
        pages: set[int] = set()
        for vaddr, _, memsz in segs:
            pages.update(range(vaddr // PAGE, (vaddr + memsz + PAGE - 1) // PAGE))
        if PAD // PAGE in pages:
            raise EmulationError(f"{elf}: a segment covers the return pad at {PAD:#x}")
        pages.add(PAD // PAGE)
        for lo, hi in _runs(sorted(pages)):
            uc.mem_map(lo * PAGE, (hi - lo) * PAGE)
        for vaddr, data, memsz in segs:
            uc.mem_write(vaddr, data + bytes(memsz - len(data)))      # .bss zeroed, as the startup code would
        uc.mem_write(PAD, b"\xfe\xe7")                                  # b . (never executed: the stop address)
        uc.mem_map(STACK_BASE, STACK_SIZE)
        # the reset handler's FPU enable: CPACR.CP10 = CP11 = full access (bits 20-23). unicorn maps no SCS and its
        # M-profile core executes VFP instructions without it, so the register is written for the record.
        uc.mem_map(SCS_BASE, PAGE)
        uc.mem_write(CPACR, struct.pack("<I", 0xF << 20))
        uc.reg_write(A.UC_ARM_REG_C1_C0_2, uc.reg_read(A.UC_ARM_REG_C1_C0_2) | (0xF << 20))
        self.stack_used = 0

    def addr(self, name: str) -> int:
        if name not in self.syms:
            raise EmulationError(f"{self.elf.name}: no symbol {name}")
        return self.syms[name].addr

    def size(self, name: str) -> int:
        return self.syms[name].size

    def write(self, addr: int, data: bytes) -> None:
        self.uc.mem_write(addr, bytes(data))

    def read(self, addr: int, n: int) -> bytes:
        return bytes(self.uc.mem_read(addr, n))

    def call(self, fn: str, args=(), reals=(), real: str = "float", profile: Profile | None = None,
             validate: bool = False) -> int:
        """fn(args...) by the AAPCS with the hard-float variant: integer and pointer args in r0-r3 then on the
        stack, real args in s0.. (float) or d0.. (double). Returns r0 as a signed int. With `profile`, records
        what executed (Machine._hooks; validate=True: also every instruction through UC_HOOK_CODE)."""
        U, A, uc = self.U, self.A, self.uc
        top = STACK_BASE + STACK_SIZE
        uc.mem_write(STACK_BASE, bytes([STACK_FILL]) * STACK_SIZE)
        extra = [int(a) & 0xFFFFFFFF for a in args[4:]]
        sp = (top - 4 * len(extra)) & ~7
        for k, a in enumerate(extra):
            uc.mem_write(sp + 4 * k, struct.pack("<I", a))
        for k, a in enumerate(args[:4]):
            uc.reg_write(A.UC_ARM_REG_R0 + k, int(a) & 0xFFFFFFFF)
        for k, x in enumerate(reals):
            if real == "float":
                uc.reg_write(A.UC_ARM_REG_S0 + k, struct.unpack("<I", struct.pack("<f", x))[0])
            else:
                uc.reg_write(A.UC_ARM_REG_D0 + k, struct.unpack("<Q", struct.pack("<d", x))[0])
        uc.reg_write(A.UC_ARM_REG_SP, sp)
        uc.reg_write(A.UC_ARM_REG_LR, PAD | 1)
        hooks = []
        if profile is not None:
            hooks = self._hooks(profile, validate)
            uc.ctl_flush_tb()   # translated blocks carry their hooks: retranslate
        try:
            uc.emu_start(self.addr(fn) | 1, PAD, timeout=TIMEOUT_US)
        except U.UcError as exc:
            raise EmulationError(f"{fn}: {exc} at pc {uc.reg_read(A.UC_ARM_REG_PC):#x}") from exc
        finally:
            for h in hooks:
                uc.hook_del(h)
            if profile is not None:
                finish(profile)
        pc = uc.reg_read(A.UC_ARM_REG_PC)
        if pc != PAD:
            raise EmulationError(f"{fn}: stopped at pc {pc:#x} (timeout?)")
        painted = self.read(STACK_BASE, STACK_SIZE)
        untouched = len(painted) - len(painted.lstrip(bytes([STACK_FILL])))
        self.stack_used = top - (STACK_BASE + untouched)
        r0 = uc.reg_read(A.UC_ARM_REG_R0)
        return r0 - (1 << 32) if r0 & 0x80000000 else r0

    def _hooks(self, prof: Profile, validate: bool) -> list:
        """A block hook (issued instructions, transfers), a code hook on each IT-block instruction (those whose
        condition passed: unicorn runs no code hook for a failed one) and, to validate, one on every instruction."""
        U, insns = self.U, self.insns
        jumps, executed = prof.jumps, prof.executed
        state = [None, None]   # address after the last block's last instruction, and that instruction's
        blocks: dict[tuple[int, int], tuple[int, ...]] = {}
        seen: Counter = Counter()

        def on_block(uc, address, size, _):
            if address == PAD:
                return
            if state[0] is not None and address != state[0]:
                jumps[(state[1], address)] += 1
            key = (address, size)
            seen[key] += 1
            if key not in blocks:
                addrs, a = [], address
                while a < address + size:
                    if a not in insns:
                        raise EmulationError(f"{self.elf.name}: block {address:#x}+{size} runs {a:#x}, not an instruction")
                    addrs.append(a)
                    a += insns[a].size
                blocks[key] = tuple(addrs)
            last = blocks[key][-1]
            state[0], state[1] = last + insns[last].size, last

        def on_it(uc, address, size, _):
            executed[address] += 1

        hooks = [self.uc.hook_add(U.UC_HOOK_BLOCK, on_block)]
        hooks += [self.uc.hook_add(U.UC_HOOK_CODE, on_it, begin=a, end=a) for a in self.it_addrs]
        if validate:
            prof.check = check = Counter()

            def on_code(uc, address, size, _):
                check[address] += 1
            hooks.append(self.uc.hook_add(U.UC_HOOK_CODE, on_code))
        prof._blocks, prof._seen = blocks, seen   # type: ignore[attr-defined]  (expanded by finish())
        return hooks


def finish(prof: Profile) -> Profile:
    """The issued-instruction counts from the translation blocks recorded by Machine._hooks."""
    blocks, seen = getattr(prof, "_blocks", None), getattr(prof, "_seen", None)
    if blocks is not None:
        for key, n in seen.items():
            for a in blocks[key]:
                prof.counts[a] += n
        del prof._blocks, prof._seen   # type: ignore[attr-defined]
    return prof


def _runs(pages: list[int]):
    lo = prev = pages[0]
    for p in pages[1:]:
        if p != prev + 1:
            yield lo, prev + 1
            lo = p
        prev = p
    yield lo, prev + 1


# -- the controller on the target --------------------------------------------------------------------------------
class Target:
    """An image's controller in the emulator, fed and read through the layout of the public structs."""

    def __init__(self, img: Image, host):
        from ifpc.runtime.controller import Struct, c_layout

        self.img, self.host = img, host           # host: ifpc.runtime.controller.Controller of the same folder
        self.m = Machine(img.elf)
        self.real = img.real
        self.dtype = np.float32 if img.real == "float" else np.float64
        self.layout = {s: c_layout(host.lib, s) for s in (Struct.GAINS, Struct.REF, Struct.OUT)}
        for s, sym in ((Struct.GAINS, "fw_gains"), (Struct.REF, "fw_ref"), (Struct.OUT, "fw_out")):
            n = host.lib.ifpc_sizeof(int(s))
            if n != self.m.size(sym):
                raise EmulationError(f"{sym}: {self.m.size(sym)} bytes on the target, {n} on the host")
        self.Struct = Struct

    def _pack(self, which, values: dict) -> bytes:
        from ifpc.runtime.controller import FieldType

        buf = bytearray(self.host.lib.ifpc_sizeof(int(which)))
        for f in self.layout[which]:
            v = values[f.name]
            if not f.shape:
                if f.type == FieldType.REAL:
                    struct.pack_into("<f" if self.real == "float" else "<d", buf, f.offset, float(v))
                else:
                    struct.pack_into("<i" if f.type == FieldType.INT else "<I", buf, f.offset, int(v))
                continue
            a = np.zeros(f.shape, dtype=self.dtype)
            x = np.asarray(v, dtype=float)
            if len(f.shape) == 1:
                a[...] = np.broadcast_to(x, f.shape)
            elif self.host.ne:
                a[: self.host.ne] = x.reshape(self.host.ne, f.shape[1])
            buf[f.offset:f.offset + a.nbytes] = a.astype("<" + a.dtype.str[1:]).tobytes()
        return bytes(buf)

    def _unpack(self, which, data: bytes) -> dict:
        from ifpc.runtime.controller import FieldType

        out = {}
        for f in self.layout[which]:
            if not f.shape:
                fmt = {FieldType.REAL: "<f" if self.real == "float" else "<d", FieldType.INT: "<i",
                       FieldType.UNSIGNED: "<I"}[f.type]
                out[f.name] = struct.unpack_from(fmt, data, f.offset)[0]
                continue
            a = np.frombuffer(data, dtype="<" + np.dtype(self.dtype).str[1:], count=int(np.prod(f.shape)),
                              offset=f.offset).reshape(f.shape).astype(float)
            out[f.name] = a[: self.host.ne] if len(f.shape) == 2 else a
        return out

    def _vec(self, sym: str, x) -> int:
        a = np.ascontiguousarray(x, dtype="<" + np.dtype(self.dtype).str[1:])
        self.m.write(self.m.addr(sym), a.tobytes())
        return self.m.addr(sym)

    def set_gains(self, g) -> None:
        """fw_gains = g (an ifpc.runtime.controller.Gains with every field given, e.g. Controller.gains)."""
        self.m.write(self.m.addr("fw_gains"), self._pack(self.Struct.GAINS, {f.name: getattr(g, f.name) for f in fields(g)}))

    def _fn(self, name: str) -> str:
        """The image's symbol of runtime function `name`: <prefix>_ifpc_..."""
        return f"{self.img.name}_{name}"

    def init(self, dt: float, second_foot: int | None) -> None:
        rc = self.m.call(self._fn("ifpc_init"), [self.m.addr("fw_state"), -1 if second_foot is None else second_foot], [dt], self.real)
        if rc != 0:
            raise EmulationError(f"ifpc_init: status {rc}")

    def reset(self, theta0, dtheta0) -> None:
        rc = self.m.call(self._fn("ifpc_reset"), [self.m.addr("fw_state"), self._vec("fw_theta", theta0), self._vec("fw_dtheta", dtheta0)])
        if rc != 0:
            raise EmulationError(f"ifpc_reset: status {rc}")

    def tick(self, theta, dtheta, ref, profile: Profile | None = None, validate: bool = False) -> dict:
        """One ifpc_tick(&fw_state, &fw_gains, fw_theta, fw_dtheta, NULL, &fw_ref, &fw_out); the fields of fw_out."""

        vals = {f.name: getattr(ref, f.name) for f in fields(ref)}
        vals["phase"] = int(ref.phase)
        self.m.write(self.m.addr("fw_ref"), self._pack(self.Struct.REF, vals))
        m = self.m
        rc = m.call(self._fn("ifpc_tick"), [m.addr("fw_state"), m.addr("fw_gains"), self._vec("fw_theta", theta),
                                  self._vec("fw_dtheta", dtheta), 0, m.addr("fw_ref"), m.addr("fw_out")],
                    profile=profile, validate=validate)
        out = self._unpack(self.Struct.OUT, m.read(m.addr("fw_out"), m.size("fw_out")))
        if out["status"] != rc:
            raise EmulationError(f"ifpc_tick returned {rc}, out.status {out['status']}")
        return out


# -- scenarios ---------------------------------------------------------------------------------------------------
#: gains that put every solve of the tick on its damped path (rcond thresholds just below 1, the largest
#: ifpc_tick accepts): the tick's longest path, with the same states and references
DAMPED = {"rcond_support": 0.999, "rcond_ext": 0.999}


@dataclass
class Scenario:
    label: str
    theta0: np.ndarray      # the state ifpc_reset starts from
    dtheta0: np.ndarray
    ref: object             # ifpc.runtime.controller.Reference
    theta: np.ndarray       # the measured state of the tick
    dtheta: np.ndarray
    gains: dict             # overrides of the controller's default gains


def scenarios(ctl, n: int = 1, seed: int = 3, damped: bool = True):
    """Random states and references as tests/firmware/test_float_runtime.py draws them (ctl reset on theta0 to
    build each reference), n per support phase (double support too when the controller has a second foot),
    each with the default gains and, if `damped`, again with DAMPED."""
    from ifpc.runtime.controller import Phase

    rng = np.random.default_rng(seed)
    phases = [Phase.SINGLE] + ([Phase.DOUBLE] if ctl.second_foot is not None else [])
    for phase in phases:
        for k in range(n):
            theta0 = np.clip(ctl.posture + rng.uniform(-0.15, 0.15, ctl.nj), ctl.theta_min, ctl.theta_max)
            dtheta0 = rng.normal(0.0, 0.5, ctl.nj)
            ctl.reset(theta0, dtheta0)
            ref = ctl.hold_reference()
            ref.Q = rng.normal(0.0, 20.0, ctl.nt)
            ref.iQ = rng.normal(0.0, 5.0, ctl.nt)
            ref.ext_acc = rng.normal(0.0, 1.0, ref.ext_acc.shape)
            ref.phase = phase
            theta = np.clip(theta0 + rng.normal(0.0, 0.01, ctl.nj), ctl.theta_min, ctl.theta_max)
            dtheta = dtheta0 + rng.normal(0.0, 0.1, ctl.nj)
            label = f"{phase.name.lower()} support" + ("" if n == 1 else f" #{k}")
            yield Scenario(label, theta0, dtheta0, ref, theta, dtheta, {})
            if damped:
                yield Scenario(label + ", damped", theta0, dtheta0, ref, theta, dtheta, dict(DAMPED))


@dataclass
class TickRun:
    """One emulated tick and its host twin."""

    label: str                       # Scenario.label: support phase, damped
    status: int
    host_status: int
    instructions: int                # issued (IT-block instructions whose condition failed included)
    skipped: int                     # of which IT-block instructions whose condition failed
    cycles: int                      # ESTIMATE
    cycles_low: int
    cycles_high: int
    by_class: dict                   # estimated cycles per instruction class
    instr_by_class: dict
    functions: dict                  # name -> instructions, cycles
    stack: int                       # bytes of stack the tick used (high-water mark)
    diff: dict                       # output field -> max |emulated - host| (and relative to max |host|)
    seconds: float                   # emulation wall time
    validated: bool | None = None    # validate=True: the block counts equal UC_HOOK_CODE's, instruction by instruction

    def us(self, mhz: float) -> float:
        return self.cycles / mhz


@dataclass
class Result:
    robot: str
    real: str
    name: str          # the folder's prefix
    elf: str
    ticks: list[TickRun]

    @property
    def worst(self) -> TickRun:
        return max(self.ticks, key=lambda t: t.cycles)


REAL_OUTPUTS = ("theta_ref", "dtheta_ref", "ddtheta_ref", "tau", "uF", "wrench", "wrench_pred", "iQ", "iiQ",
                "iiiQ_err", "ext_err", "closure_vel", "base_err", "rcond_support", "rcond_ext")


# Outputs that are residuals, 0 up to rounding when the controller works (ifpc.h): their difference
# is taken relative to this floor (m/s, rad/s) rather than to their own rounding-sized values.
RESIDUAL_FLOOR = {"closure_vel": 1.0}


def compare(out: dict, host) -> dict:
    """max |emulated - host| of every real output of ifpc_out_t, absolute and relative to max |host| of
    the field (at least RESIDUAL_FLOOR for a residual)."""
    d = {}
    for name in REAL_OUTPUTS:
        a = np.atleast_1d(np.asarray(out[name], dtype=float))
        b = np.atleast_1d(np.asarray(getattr(host, name), dtype=float))
        diff = float(np.abs(a - b).max()) if a.size else 0.0
        scale = max(float(np.abs(b).max()) if b.size else 0.0, RESIDUAL_FLOOR.get(name, 0.0))
        d[name] = {"abs": diff, "rel": diff / scale if scale > 0 else diff}
    return d


def mismatches(prof: Profile, insns: dict[int, Insn]) -> list[tuple[int, int, int]]:
    """(address, counted, UC_HOOK_CODE's count) wherever a validated profile's count of executed instructions
    (issued, or for an IT-block instruction condition passed) differs from the per-instruction hook's."""
    out = []
    for a in sorted(set(prof.counts) | set(prof.check or ())):
        mine = prof.executed.get(a, 0) if insns[a].in_it else prof.counts.get(a, 0)
        if mine != (prof.check or {}).get(a, 0):
            out.append((a, mine, prof.check.get(a, 0)))
    return out


def emulate(robot: str, real: str, build_dir: Path, n: int = 1, jobs: int | None = None, validate: bool = False,
            damped: bool = True, folder_host=None) -> Result:
    """Link robot's image in `real`, and run the ticks of scenarios(n, damped) on the emulator and on the host (a
    Controller of folder_host, default the image's folder). validate: check the counting against UC_HOOK_CODE."""
    from ifpc.runtime.controller import Controller

    img = link_image(robot, real, build_dir, jobs)
    host = Controller(folder_host or img.folder)
    if host.real != real:
        raise BuildError(f"{host.folder}: real type {host.real}, expected {real}")
    tgt = Target(img, host)
    tgt.init(host.dt, host.second_foot)
    default = host.gains
    funcs = tgt.m.funcs
    ticks = []
    for sc in list(scenarios(host, n, damped=damped)):
        label = sc.label
        host.gains = replace(default, **sc.gains)
        tgt.set_gains(host.gains)
        tgt.reset(sc.theta0, sc.dtheta0)
        host.reset(sc.theta0, sc.dtheta0)
        prof = Profile()
        t0 = time.perf_counter()
        out = tgt.tick(sc.theta, sc.dtheta, sc.ref, prof, validate)
        secs = time.perf_counter() - t0
        res = host.tick(sc.theta, sc.dtheta, sc.ref)
        est = prof.cycles(tgt.m.insns, ESTIMATE)
        instr_by_class: Counter = Counter()
        for a, k in prof.counts.items():
            instr_by_class[tgt.m.insns[a].cls] += k
        bad = mismatches(prof, tgt.m.insns) if validate else None
        if bad:
            raise EmulationError(f"{robot} {real} {label}: block counts differ from UC_HOOK_CODE's at "
                                 + ", ".join(f"{a:#x} ({x} vs {y})" for a, x, y in bad[:10]))
        ticks.append(TickRun(label, int(out["status"]), int(res.status), prof.instructions, prof.skipped(tgt.m.insns),
                             est["total"], prof.cycles(tgt.m.insns, LOW)["total"], prof.cycles(tgt.m.insns, HIGH)["total"],
                             est["by_class"], dict(instr_by_class), prof.by_function(tgt.m.insns, funcs),
                             tgt.m.stack_used, compare(out, res), secs, None if bad is None else not bad))
    return Result(robot, real, img.name, str(img.elf), ticks)


# -- report -------------------------------------------------------------------------------------------------------
_SOFT_DOUBLE = re.compile(r"__aeabi_(c?d|[iu]l?2d|f2d|d2)\w*|__\w+df[23]|__\w+(si|di)df|__fix\w*df\w*|__\w+dfsf2")


def soft_double(fn: str) -> bool:
    """libgcc's software double helpers: __aeabi_dadd, __aeabi_cdcmple, __aeabi_i2d, __muldf3, __nedf2, ..."""
    return bool(_SOFT_DOUBLE.fullmatch(fn))


def is_terms(fn: str, name: str) -> bool:
    """1 for the generated model terms of folder `name`: <name>_terms, <name>_terms_angle and their parts
    (<name>_terms_part<k>, ...: derive/emit.py cuts a long function into parts)."""
    return re.fullmatch(rf"{re.escape(name)}_terms(_angle)?(_part\d+)?", fn) is not None


def helper_share(t: TickRun, name: str) -> dict:
    """Instructions and cycles of the tick in the generated terms, libm, software-double and other helpers."""
    groups = {"terms": 0, "libm": 0, "soft-double": 0, "other helpers": 0, "runtime": 0}
    cyc = dict.fromkeys(groups, 0)
    for fn, v in t.functions.items():
        if is_terms(fn, name):
            g = "terms"
        elif soft_double(fn):
            g = "soft-double"
        elif fn.startswith("__"):
            g = "other helpers" if not fn.startswith(("__kernel_", "__ieee754_", "__rem_pio2")) else "libm"
        elif fn.rstrip("f") in {"sin", "cos", "sqrt", "atan2", "atan", "fabs", "floor", "scalbn"} or fn in {"memcpy", "memset"}:
            g = "libm" if fn not in {"memcpy", "memset"} else "other helpers"
        else:
            g = "runtime"
        groups[g] += v["instructions"]
        cyc[g] += v["cycles"]
    return {g: {"instructions": groups[g], "cycles": cyc[g]} for g in groups}


def text_report(r: Result) -> str:
    lines = [f"{r.robot} ({r.real}): {Path(r.elf).name}"]
    for t in r.ticks:
        us = ", ".join(f"{t.us(f):.0f} us at {f} MHz" for f in CLOCKS_MHZ)
        lines.append(f"  {t.label} tick: status {t.status} (host {t.host_status}), {t.instructions} instructions "
                     f"({t.skipped} IT-skipped), "
                     f"~{t.cycles} cycles (low {t.cycles_low}, high {t.cycles_high}): {us}; "
                     f"{100 * t.cycles / (CLOCKS_MHZ[0] * 1e6 * PERIOD_S):.1f} % of {PERIOD_S * 1e3:g} ms at "
                     f"{CLOCKS_MHZ[0]} MHz; stack {t.stack} B; emulated in {t.seconds:.1f} s")
        parts = helper_share(t, r.name)
        lines.append("    where: " + ", ".join(f"{g} {v['cycles']} cycles ({100 * v['cycles'] / t.cycles:.0f} %)"
                                               for g, v in parts.items() if v["instructions"]))
        top = sorted(t.by_class.items(), key=lambda kv: -kv[1])
        lines.append("    cycles by class: " + ", ".join(f"{c} {v} ({t.instr_by_class.get(c, 0)} insns)" for c, v in top))
        worst = max(t.diff.items(), key=lambda kv: kv[1]["rel"])
        lines.append(f"    vs host {r.real} build: theta_ref max |diff| {t.diff['theta_ref']['abs']:.2e} rad; "
                     f"worst relative output difference {worst[1]['rel']:.2e} ({worst[0]})")
    return "\n".join(lines)


def markdown(results: list[Result]) -> str:
    rows = ["| robot | real | tick | instructions | estimated cycles (low - high) | of which `<prefix>_terms` "
            "| us at 168 MHz | us at 480 MHz | share of a 5 ms period at 168 MHz | stack |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        for t in r.ticks:
            terms = helper_share(t, r.name)["terms"]["cycles"]
            rows.append(f"| {r.robot} | {r.real} | {t.label} | {t.instructions:,} | {t.cycles:,} "
                        f"({t.cycles_low:,} - {t.cycles_high:,}) | {terms:,} ({100 * terms / t.cycles:.0f} %) "
                        f"| {t.us(168):,.0f} | {t.us(480):,.0f} | "
                        f"{100 * t.cycles / (168e6 * PERIOD_S):.2f} % | {t.stack} B |")
    return "\n".join(rows)


def main(argv=None) -> int:
    robots = image.robots()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robot", action="append", choices=robots, help="robot(s) (default: all bundled ones)")
    p.add_argument("--real", action="append", choices=image.REALS, help="real type(s) (default: float)")
    p.add_argument("--ticks", type=int, default=1, help="random states per support phase (default 1)")
    p.add_argument("--no-damped", action="store_true", help="skip the ticks with every solve damped")
    p.add_argument("--validate", action="store_true",
                   help="also count every instruction with UC_HOOK_CODE and check the block counts against it (slower)")
    p.add_argument("--build", type=Path, default=Path(__file__).resolve().parents[1] / "build" / "firmware",
                   help="build folder (default build/firmware)")
    p.add_argument("--json", type=Path, help="also write the results as JSON")
    p.add_argument("--markdown", action="store_true", help="also print the summary as a Markdown table")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = p.parse_args(argv)
    if not have_toolchain():
        print(f"emulate: {tool('gcc')} not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)", file=sys.stderr)
        return 2
    try:
        import unicorn  # noqa: F401
    except ImportError:
        print("emulate: the unicorn emulator is not installed (pip install 'unicorn>=2.1.4,<2.2')", file=sys.stderr)
        return 2
    results = []
    try:
        for robot in args.robot or robots:
            for real in args.real or ["float"]:
                r = emulate(robot, real, args.build, args.ticks, args.jobs, args.validate, not args.no_damped)
                print(text_report(r), flush=True)
                results.append(r)
    except (BuildError, EmulationError) as exc:
        print(f"emulate: {exc}", file=sys.stderr)
        return 1
    if args.markdown:
        print(markdown(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
