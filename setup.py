"""The package list: the Python packages, plus every folder of the data trees (templates, the C
runtime, the simulator's C measurement, the bundled robots, their generated folders and the scenario files)
so that each ships as package data and a new bundled robot needs no edit here. Everything else is in
pyproject.toml."""

from pathlib import Path

from setuptools import setup

ROOT = Path(__file__).resolve().parent
CODE = ("ifpc", "ifpc.derive", "ifpc.derive.algorithms", "ifpc.derive.sympy_backend", "ifpc.runtime", "ifpc.sim", "ifpc.verify")
DATA = {"ifpc.templates": "templates", "ifpc.runtime.c": "runtime/c", "ifpc.sim.c": "sim/c", "ifpc.robots": "robots", "ifpc.generated": "generated",
        "ifpc.scenarios": "scenarios"}


def tree(package: str, folder: str) -> list[str]:
    """`package` and one package per sub-folder of `folder` (hidden and cache folders left out)."""
    base = ROOT / folder
    subs = [p.relative_to(base) for p in sorted(base.rglob("*")) if p.is_dir()]
    return [package] + [".".join((package, *s.parts)) for s in subs
                        if not any(part.startswith((".", "__")) for part in s.parts)]


data = [p for package, folder in DATA.items() for p in tree(package, folder)]
setup(packages=list(CODE) + data, package_data={p: ["*"] for p in data})
