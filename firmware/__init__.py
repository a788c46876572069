"""Cross-compilation of generated folders and the IFPC runtime for a Cortex-M4F, and the firmware rules.

Modules, bottom up: `toolchain` (arm-none-eabi-gcc, the flags, compiling into the shared compile
cache `ifpc.runtime.build`), `elf` (section sizes and symbols), `violations` (the rules and a
finding's type), `stack` (-fstack-usage, -fcallgraph-info, the disassembly: frames, cycles, the
worst call chain), `loops` (loop bounds from clang's AST), `rules` (every rule over a set of
objects), `image` (one robot in one real type: compile, link, measure, check), `report` (text,
Markdown, JSON). `cross_compile.py` is the command line.
"""
