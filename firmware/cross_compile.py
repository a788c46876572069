#!/usr/bin/env python3
"""Cross-compile the generated model code and the IFPC runtime for an ARM Cortex-M4F, measure them
and check the firmware rules.

    python firmware/cross_compile.py                        # both bundled robots, double and float
    python firmware/cross_compile.py --robot talos_rf --real float --json build/firmware/report.json
    python firmware/cross_compile.py --pair talos_rf talos_rf_second --real double   # both feet, one image

For each robot (generated/<name>/, and a float folder derived on the fly with `ifpc derive
--real float` into the build folder) and each real type, with Debian's arm-none-eabi-gcc and

    -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2
    -std=c99 -Wall -Wextra -Werror -pedantic -Wdouble-promotion -Wconversion -Wfloat-conversion
    -Werror=vla -ffunction-sections -fdata-sections -fstack-usage -fcallgraph-info=su

it compiles every src/*.c of the folder and runtime/c/*.c (with -DIFPC_REAL=float for a float
folder: the runtime builds in either real type), links a minimal image (firmware/image_main.c:
the application's buffers plus a loop calling ifpc_tick; --gc-sections, newlib-nano's libm) and
reports .text,
.data and .bss of the objects and of the image, the caller-owned struct sizes and the worst
stack use. The firmware rules it checks (any violation: exit code 1):

  alloc      no object references malloc, calloc, realloc or free, nor does the linked image
             contain them;
  vla        no variable-length arrays (-Werror=vla) and no dynamic stack frames (every
             -fstack-usage entry is "static": no VLA, no alloca);
  recursion  the call graph of the objects (-fcallgraph-info) and, for the runtime, of its
             source (clang AST, before inlining) has no cycle and no call through a pointer;
  loops      generated code has no loop at all (straight-line code); every runtime loop is a
             counted `for` whose counter (alone, or plus or minus a constant) is compared
             with a bound that is a compile-time constant or a size argument not written in
             the loop, stepping towards it, the counter not written in the body (clang AST);
  globals    no writable data in the objects (.data, .bss and COMMON are empty): no mutable
             globals, no static locals;
  reentrant  the objects call only each other, <math.h> functions, the compiler's run-time
             helpers (__aeabi_*) and memcpy/memset/memmove: together with "globals", every
             function is reentrant (all state is in caller-owned arguments);
  float      a float build does no double arithmetic: its objects (generated code and runtime)
             call no double helper (__aeabi_d*, software double on the single-precision FPU)
             and no double <math.h> function (sin, cos, sqrt, ...), so nothing was promoted to
             double.

--pair FIRST SECOND builds two instances into one image (firmware/image.py build_pair: e.g. the
controllers of both feet, generated/<robot> and generated/<robot>_second): each folder and the
runtime compiled with the folder's prefix (runtime/c/ifpc.h, "Names and instances"), every rule
above checked on each instance, no external symbol defined by two objects (globals), and
image_main.c's two-instance form linked with both: both ticks and the support exchange
(<first>_ifpc_export, <second>_ifpc_import); the stack is reported from every entry of both.

Objects are cached by content (source, headers, compiler, flags) in the compile cache the runtime
loader uses (ifpc.runtime.build), under $IFPC_CACHE_DIR/firmware (default ~/.cache/ifpc/firmware),
so a second run takes seconds. The work is done by the modules of this folder (firmware/__init__.py
lists them); this file is the command line.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

if not __package__:
    # run as a script (or loaded from its path): import this folder as the package `firmware` of the
    # checkout, rather than its modules as top-level ones
    _HERE = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
    sys.path.insert(0, str(_HERE.parent))

from ifpc.runtime.build import BuildError  # noqa: E402

from firmware import image, report  # noqa: E402
from firmware.toolchain import have_toolchain, tool  # noqa: E402


def main(argv=None) -> int:
    robots = image.robots()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robot", action="append", choices=robots, help="robot(s) (default: all bundled ones, unless --pair)")
    p.add_argument("--pair", nargs=2, action="append", metavar=("FIRST", "SECOND"),
                   help="two generated folders (names under generated/, or paths) linked into one image")
    p.add_argument("--real", action="append", choices=image.REALS, help="real type(s) (default: double and float)")
    p.add_argument("--build", type=Path, default=Path(__file__).resolve().parents[1] / "build" / "firmware",
                   help="build folder (default build/firmware)")
    p.add_argument("--json", type=Path, help="also write the full report as JSON")
    p.add_argument("--markdown", action="store_true", help="also print the summary as a Markdown table")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = p.parse_args(argv)
    if not have_toolchain():
        print(f"cross_compile: {tool('gcc')} not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi, "
              "or run scripts/setup.sh as root)", file=sys.stderr)
        return 2
    builds = []
    try:
        for robot in args.robot or ([] if args.pair else robots):
            for real in args.real or image.REALS:
                b = image.build(robot, real, args.build, args.jobs)
                print(report.text_report(b), flush=True)
                builds.append(b)
        for pair in args.pair or []:
            for real in args.real or image.REALS:
                b = image.build_pair(tuple(pair), real, args.build, args.jobs)
                print(report.text_report(b), flush=True)
                builds.append(b)
    except BuildError as exc:
        print(f"cross_compile: {exc}", file=sys.stderr)
        return 1
    if args.markdown:
        print(report.markdown(builds))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(report.json_report(builds))
    ok = all(b.ok for b in builds)
    print(f"cross_compile: {'PASS' if ok else 'FAIL'} ({len(builds)} builds)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
