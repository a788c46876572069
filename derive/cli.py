"""The `ifpc` command: derive, verify, and the runtime's and simulator's commands.

Every user error is one line on stderr, `ifpc: <what is wrong and where>`, with exit code 2;
a failed check exits 1.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import importlib.util
import json
import sys
import time
from pathlib import Path

from .config import ConfigError

REPO = Path(__file__).resolve().parents[1]


def default_out(name: str) -> Path:
    """generated/<name>/ of the checkout (or of the current folder when installed elsewhere)."""
    base = REPO if (REPO / "generated").is_dir() else Path.cwd()
    return base / "generated" / name


def _derive_command(args) -> str:
    """The `ifpc derive` command line that regenerates what `args` checks."""
    parts = ["ifpc derive", str(args.config)]
    if args.out is not None:
        parts += ["--out", str(args.out)]
    if args.backend != "casadi":
        parts += ["--backend", args.backend]
    if args.real != "double":
        parts += ["--real", args.real]
    if args.latex is not None:
        parts += ["--latex", str(args.latex)]
    return " ".join(parts)


def cmd_derive(args) -> int:
    from .codegen import diff_folder, write_folder
    from .pipeline import derive

    t0 = time.perf_counter()
    gen, files = derive(args.config, out=args.out, backend=args.backend, real=args.real, latex=args.latex)
    dest = gen.dest
    if args.check:
        diff = diff_folder(files, dest)
        if gen.latex is not None:
            path, text = gen.latex
            if not path.is_file():
                diff.append(f"missing file: {path}")
            elif path.read_text(encoding="utf-8") != text:
                diff.extend(difflib.unified_diff(path.read_text(encoding="utf-8").splitlines(), text.splitlines(),
                                                 fromfile=f"{path} (on disk)", tofile=f"{path} (regenerated)", lineterm="", n=2))
        if diff:
            print("\n".join(diff))
            print(f"ifpc: {dest} is out of date ({len(diff)} diff lines); regenerate with `{_derive_command(args)}`",
                  file=sys.stderr)
            return 1
        print(f"{dest}: up to date ({len(files)} files, {time.perf_counter() - t0:.1f} s)")
        return 0
    write_folder(files, dest)
    if gen.latex is not None:
        path, text = gen.latex
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path} (closed-form D21, vC2, g2)")
    ops = {f["name"]: f["ops"] for f in json.loads(files["MANIFEST.json"])["functions"]}
    print(f"wrote {dest} ({len(files)} files) in {time.perf_counter() - t0:.1f} s; "
          f"ops: d21 {ops['d21']}, mass_matrix {ops['mass_matrix']}, terms {ops['terms']}")
    return 0


def cmd_verify(args) -> int:
    from .verify import verify_folder

    return verify_folder(args.folder, states=args.states, seed=args.seed, tol=args.tol, mujoco=not args.no_mujoco)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ifpc", description="Inertial Forces Posture Controller: model derivation, verification, runtime and simulation.")
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("derive", help="derive the model terms of a robot config and emit C99")
    d.add_argument("config", type=Path, help="robot config (TOML)")
    d.add_argument("--out", type=Path, default=None, help="output folder (default: generated/<name>/, generated/<name>_sympy/ with --backend sympy)")
    d.add_argument("--check", action="store_true", help="do not write: fail with a diff if the folder is not what would be generated")
    d.add_argument("--backend", choices=("casadi", "sympy"), default="casadi", help="derivation: CasADi spatial recursions (default) or SymPy Euler-Lagrange (planar only)")
    d.add_argument("--real", choices=("double", "float"), default="double", help="C floating-point type")
    d.add_argument("--latex", type=Path, default=None, metavar="PATH",
                   help="with --backend sympy: also write the closed-form D21, vC2, g2 as Markdown with LaTeX to PATH")
    d.set_defaults(func=cmd_derive)

    v = sub.add_parser("verify", help="check a generated folder against Pinocchio and MuJoCo")
    v.add_argument("folder", type=Path, help="a folder written by `ifpc derive`")
    v.add_argument("--states", type=int, default=200, help="random states (default 200)")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--tol", type=float, default=1e-10, help="max relative error of a double folder (default 1e-10); float folders use the per-term budget of docs/float.md")
    v.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo comparison")
    v.set_defaults(func=cmd_verify)

    for register in _extra_commands():
        register(sub)
    return p


def _extra_commands():
    """Sub-commands that live with the runtime and the simulator (each module's `register`)."""
    out = []
    for mod in ("ifpc.runtime.cli", "ifpc.sim.cli"):
        if importlib.util.find_spec(mod) is not None:
            out.append(importlib.import_module(mod).register)
    return out


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"ifpc: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ifpc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
