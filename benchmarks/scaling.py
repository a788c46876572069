"""How the generated code scales with the number of joints, Pinocchio beside it (issue 12).

    python benchmarks/scaling.py [--joints 6 12 ... 60] [--reps 2000] [--write]

Writes synthetic humanoid-like URDF trees and their configs to a temporary folder (nothing is
committed): the support chain is a right leg of 6 joints from the hip to the foot, the other
joints go round-robin to a left leg (up to 6), a torso (3), two arms (7 each) and a head (2),
then to five three-joint fingers on each hand (at most 61 joints). The support foot is the right
leg's last link, the base the pelvis, the extremities the left foot and the hands (those present).
Each robot is derived (ifpc.derive.pipeline.derive), written, and measured: operation count of
`<prefix>_terms` (MANIFEST.json), C size, derive time, compile time of `<prefix>_terms.c` alone
(gcc -O2, one core: the file the runtime and firmware link), and the per-call time and
instructions (callgrind) of `<prefix>_terms` and of Pinocchio's same terms (benchmarks/pinocchio_terms.cpp,
cross-checked to 1e-9 first). Prints a Markdown table; --write puts it between the
scaling-table markers of docs/benchmarks.md and saves docs/scaling.png.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
import pinbench  # noqa: E402

from ifpc.derive.codegen import write_folder  # noqa: E402
from ifpc.derive.pipeline import derive  # noqa: E402
from ifpc.manifest import Manifest  # noqa: E402

DOC = pinbench.ROOT / "docs" / "benchmarks.md"
PLOT = pinbench.ROOT / "docs" / "scaling.png"
BEGIN, END = "<!-- scaling-table:begin -->", "<!-- scaling-table:end -->"

# (chain, parent chain or None for the pelvis, cap, joint offset direction, axes cycle)
MAIN = [("l_leg", None, 6, (0, 0, -0.12), "zxyyyx"), ("torso", None, 3, (0, 0, 0.12), "zyx"),
        ("r_arm", "torso", 7, (0, -0.08, -0.04), "yxzyzyx"), ("l_arm", "torso", 7, (0, 0.08, -0.04), "yxzyzyx"),
        ("head", "torso", 2, (0, 0, 0.08), "zy")]
FINGERS = [(f"{s}_f{k}", f"{s}_arm", 3, (0.03, 0.01 * (k - 2), -0.02), "yyy") for k in range(5) for s in "rl"]
R_LEG = ("r_leg", None, 6, (0, 0, -0.12), "zxyyyx")
AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


def chain_lengths(nj: int) -> dict[str, int]:
    """Joints per chain for a robot of nj joints (6 <= nj <= 61): the right leg first, then round-robin."""
    if not 6 <= nj <= 6 + sum(c[2] for c in MAIN + FINGERS):
        raise ValueError(f"joints: 6 to {6 + sum(c[2] for c in MAIN + FINGERS)}, got {nj}")
    n = {"r_leg": 6}
    left = nj - 6
    for group in (MAIN, FINGERS):
        while left > 0 and any(n.get(c[0], 0) < c[2] for c in group):
            for c in group:
                if left > 0 and n.get(c[0], 0) < c[2]:
                    n[c[0]], left = n.get(c[0], 0) + 1, left - 1
    return n


def urdf(nj: int) -> tuple[str, dict[str, str], list[str]]:
    """(URDF text, {chain: its last link}, joint names) of the synthetic robot."""
    lengths = chain_lengths(nj)
    out = ['<?xml version="1.0"?>', f'<robot name="synthetic_{nj}">']
    names, tips = [], {}

    def link(name: str, k: int) -> None:  # a slightly irregular body, inertia with the triangle inequality
        m = 1.0 + 0.37 * (k % 5)
        ixx, iyy, izz = 0.010 + 0.002 * (k % 3), 0.012 + 0.001 * (k % 4), 0.008 + 0.003 * (k % 2)
        out.append(f'  <link name="{name}"><inertial><origin xyz="{0.01 * (k % 3 - 1)} {0.005 * (k % 2)} '
                   f'{-0.02 - 0.01 * (k % 4)}" rpy="0 0 0"/><mass value="{m}"/><inertia ixx="{ixx}" ixy="0.0001" '
                   f'ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>')

    link("pelvis", 0)
    k = 1
    for chain, parent, _, step, axes in [R_LEG, *MAIN, *FINGERS]:
        count = lengths.get(chain, 0)
        if count == 0:
            continue
        prev = "pelvis" if parent is None else tips[parent]
        for i in range(count):
            jname, lname = f"{chain}_{i + 1}_joint", f"{chain}_{i + 1}_link"
            xyz = " ".join(f"{s * (1.0 + 0.15 * (i % 3))}" for s in step)
            if i == 0 and chain.endswith("_leg"):
                xyz = f"0 {-0.09 if chain == 'r_leg' else 0.09} -0.05"
            out.append(f'  <joint name="{jname}" type="revolute"><parent link="{prev}"/><child link="{lname}"/>'
                       f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{AXES[axes[i % len(axes)]]}"/>'
                       f'<limit lower="-1.5" upper="1.5" effort="100" velocity="10"/></joint>')
            link(lname, k)
            names.append(jname)
            prev, k = lname, k + 1
        tips[chain] = prev
    out.append("</robot>")
    return "\n".join(out) + "\n", tips, names


def write_robot(nj: int, dest: Path) -> Path:
    """The URDF and its config in dest; returns the config path."""
    dest.mkdir(parents=True, exist_ok=True)
    text, tips, _ = urdf(nj)
    (dest / "robot.urdf").write_text(text)
    ext = [(name, tips[chain]) for name, chain in (("left_foot", "l_leg"), ("right_hand", "r_arm"), ("left_hand", "l_arm"))
           if chain in tips]
    cfg = [f'name = "synthetic_{nj}"', 'model = "robot.urdf"', f'support_frame = "{tips["r_leg"]}"',
           'base_frame = "pelvis"', "planar = false",
           "\n[sole]\nx_front = 0.1\nx_back = -0.08\ny_left = 0.05\ny_right = -0.05",
           "\n[posture]  # knees bent 0.5 rad, every other joint at 0"]
    cfg += [f"{leg}_4_joint = 0.5" for leg in ("r_leg", "l_leg") if chain_lengths(nj).get(leg, 0) >= 4]
    cfg += [f'\n[[extremity]]\nname = "{name}"\nframe = "{frame}"' for name, frame in ext]
    path = dest / "robot.toml"
    path.write_text("\n".join(cfg) + "\n")
    return path


def ancestor_pairs(nj: int) -> int:
    """Sum over joints of the joints between it and the support foot, itself included: the nonzero
    entries of the upper triangle of D11 in a tree rooted at the foot."""
    lengths = chain_lengths(nj)
    depth = {None: 6, "torso": 6 + lengths.get("torso", 0)}
    total = 6 * 7 // 2  # the support leg
    for chain, parent, _, _, _ in [*MAIN, *FINGERS]:
        n = lengths.get(chain, 0)
        base = depth[parent]
        total += n * base + n * (n + 1) // 2
        depth[chain] = base + n
    return total


@dataclass
class Point:
    nj: int
    ops: int
    c_kb: float
    text_kb: float
    derive_s: float
    derive_cpu: float
    compile_s: float
    ifpc_us: float
    pin_us: float
    ifpc_ir: float
    pin_ir: float
    pairs: int
    rel: float


def measure(nj: int, tmp: Path, reps: int, calls: int, rounds: int = 1) -> Point:
    cfg = write_robot(nj, tmp / f"robot_{nj}")
    folder = tmp / f"synthetic_{nj}"
    derive_s = derive_cpu = math.inf
    for _ in range(2):  # the faster of two: this machine is shared
        t0, c0 = time.perf_counter(), time.process_time()
        result = derive(cfg, out=folder)
        write_folder(result.files, result.dest)
        derive_s = min(derive_s, time.perf_counter() - t0)
        derive_cpu = min(derive_cpu, time.process_time() - c0)
    ops = Manifest.load(folder).ops()["terms"]
    c_kb = sum(p.stat().st_size for p in (folder / "src").glob("*.c")) / 1024
    exe = pinbench.executable(folder)
    inputs = pinbench.export(folder, tmp / f"inputs_{nj}")
    rel, _ = pinbench.check(exe, inputs)
    t = pinbench.time_kernels(exe, inputs, reps, rounds=rounds)
    args = [exe, *inputs.args(), "count"]
    ir_pin = pinbench.callgrind([*args, "full", calls], "bench_pinocchio_terms", calls)
    ir_ifpc = pinbench.callgrind([*args, "ifpc", calls], "bench_ifpc_terms", calls)
    text_kb = pinbench.terms_text_bytes(exe) / 1024
    return Point(nj, ops, c_kb, text_kb, derive_s, derive_cpu, pinbench.compile_seconds(exe),
                 t["ifpc_terms"], t["pinocchio_terms"],
                 ir_ifpc, ir_pin, ancestor_pairs(nj), rel)


def line(xs, ys) -> tuple[float, float]:
    """(slope b, worst |residual| / max y) of the least-squares line y = a + b x."""
    b, a = np.polyfit(xs, ys, 1)
    return float(b), float(np.max(np.abs(a + b * np.asarray(xs) - ys)) / np.max(ys))


def markdown(points: list[Point], reps: int, rounds: int = 1) -> str:
    lines = [
        f"Generated by `python benchmarks/scaling.py --reps {reps} --rounds {rounds} --write` (plot: docs/scaling.png). "
        "Derive + emit: the faster of two, wall clock and this process's CPU time. Compile: `<prefix>_terms.c` "
        "alone, gcc -O2, one core; `.text`: its machine code. Times: medians over {reps} calls (the lowest of {rounds} runs); "
        "instructions per call from callgrind.",
        "",
        "| joints | D11 pairs | ops `terms` | ops / joint | C size (all files) | `terms` .text | derive + emit (wall / CPU) "
        "| compile terms.c | `terms` ifpc | Pinocchio | ratio | instructions ifpc / Pinocchio |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in points:
        lines.append(f"| {p.nj} | {p.pairs} | {p.ops} | {p.ops / p.nj:.0f} | {p.c_kb:.0f} kB | {p.text_kb:.0f} kB | "
                     f"{p.derive_s:.2f} / {p.derive_cpu:.2f} s | {p.compile_s:.1f} s | {p.ifpc_us:.2f} us | {p.pin_us:.2f} us | "
                     f"{p.pin_us / p.ifpc_us:.1f}x | {p.ifpc_ir / 1000:.1f}k / {p.pin_ir / 1000:.1f}k |")
    if len(points) >= 3:
        nj = [p.nj for p in points]
        fits = {"ops": [p.ops for p in points], "ifpc instructions": [p.ifpc_ir for p in points],
                "Pinocchio instructions": [p.pin_ir for p in points], "ifpc time (us)": [p.ifpc_us for p in points],
                "Pinocchio time (us)": [p.pin_us for p in points], "derive CPU time (s)": [p.derive_cpu for p in points],
                "compile time (s)": [p.compile_s for p in points]}
        lines += ["", "Least-squares line cost = a + b n over the joint count n: slope b (cost per added joint) and "
                  "the line's worst miss relative to the largest value:", ""]
        lines += [f"* {k}: b = {line(nj, v)[0]:.4g} per joint, worst miss {100 * line(nj, v)[1]:.1f} %" for k, v in fits.items()]
        marginal = np.diff([p.ops for p in points]) / np.diff(nj)
        lines += ["", "Operations per added joint, between consecutive sizes: "
                  + ", ".join(f"{m:.0f}" for m in marginal) + "."]
        big = max(points, key=lambda p: p.nj)
        lines += ["", f"Largest robot: {big.nj} joints derived and emitted in {big.derive_s:.2f} s wall, "
                  f"{big.derive_cpu:.2f} s CPU (target: at most 10 s). Pinocchio cross-check: worst relative "
                  f"difference {max(p.rel for p in points):.1e} (bound 1e-9)."]
    return "\n".join(lines)


def plot(points: list[Point], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [p.nj for p in points]
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    a = ax[0, 0]
    a.plot(n, [p.ops for p in points], "o-", label="ops of <prefix>_terms")
    a.plot(n, [p.pairs * points[-1].ops / points[-1].pairs for p in points], "k--", lw=1, label="D11 pairs (scaled)")
    a.set_ylabel("operations")
    a.legend()
    a2 = a.twinx()
    a2.plot(n, [p.c_kb for p in points], "s:", color="tab:gray")
    a2.set_ylabel("C size, kB (dotted)")
    a = ax[0, 1]
    a.plot(n, [p.derive_s for p in points], "o-", label="derive + emit, wall")
    a.plot(n, [p.derive_cpu for p in points], "o--", label="derive + emit, CPU")
    a.plot(n, [p.compile_s for p in points], "s-", label="compile terms.c (gcc -O2)")
    a.axhline(10.0, color="r", lw=0.8, ls="--", label="derive target 10 s")
    a.set_ylabel("seconds")
    a.legend()
    a = ax[1, 0]
    a.plot(n, [p.ifpc_us for p in points], "o-", label="ifpc <prefix>_terms")
    a.plot(n, [p.pin_us for p in points], "s-", label="Pinocchio, same terms")
    a.set_ylabel("median time per call, us")
    a.legend()
    a = ax[1, 1]
    a.plot(n, [p.ifpc_ir / p.nj for p in points], "o-", label="ifpc")
    a.plot(n, [p.pin_ir / p.nj for p in points], "s-", label="Pinocchio")
    a.set_ylabel("instructions per call / joint")
    a.legend()
    for a in ax.flat:
        a.set_xlabel("joints")
        a.grid(alpha=0.3)
    fig.suptitle("Synthetic humanoid-like trees (benchmarks/scaling.py)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write(table: str, doc: Path = DOC) -> None:
    pinbench.write_section(doc, BEGIN, END, "Scaling with the number of joints (issue 12)", table)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--joints", type=int, nargs="+", default=list(range(6, 61, 6)))
    ap.add_argument("--reps", type=int, default=2000, help="timed calls of each kernel (default 2000)")
    ap.add_argument("--callgrind-calls", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3, help="runs of each timing; the lowest median is kept (default 3)")
    ap.add_argument("--write", action="store_true", help=f"update {DOC.name} and {PLOT.name}")
    args = ap.parse_args(argv)
    points = []
    with tempfile.TemporaryDirectory(prefix="scaling-") as tmp:
        for nj in args.joints:
            points.append(measure(nj, Path(tmp), args.reps, args.callgrind_calls, args.rounds))
            p = points[-1]
            print(f"# {nj} joints: ops {p.ops}, derive {p.derive_s:.2f} s, compile {p.compile_s:.1f} s, "
                  f"terms {p.ifpc_us:.2f} us, Pinocchio {p.pin_us:.2f} us", file=sys.stderr, flush=True)
    table = markdown(points, args.reps, args.rounds)
    print(table)
    if args.write:
        write(table)
        plot(points, PLOT)
    return 0 if all(math.isfinite(p.rel) and p.rel <= 1e-9 for p in points) else 1


if __name__ == "__main__":
    sys.exit(main())
