"""config file -> tree -> symbolic terms -> rendered files: the `ifpc derive` pipeline."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..bundled import default_out
from .codegen import Generator
from .config import ConfigError, RobotConfig, load_config
from .emit import DOUBLE, FLOAT
from .model import Tree, build_tree, check_support_chain
from .specs import Derived, build_terms


@dataclass(frozen=True)
class DeriveResult:
    """What `derive` produced, in memory: the folder's files, on request the closed-form document,
    and the config, tree and symbolic terms they came from."""

    dest: Path                          # where the folder belongs
    files: dict[str, bytes]             # relative path -> bytes
    latex: tuple[Path, str] | None      # (path, Markdown text) with `latex`, else None
    config: RobotConfig
    tree: Tree
    derived: Derived


def _shown(path: Path) -> str:
    """A path as the regeneration command in a document prints it: relative to the current folder
    (the checkout, when regenerating the bundled docs), else its bare name (no absolute path)."""
    path, here = Path(path).resolve(), Path.cwd().resolve()
    return path.relative_to(here).as_posix() if path.is_relative_to(here) else path.name


def derive(config_path, *, out=None, backend: str = "casadi", real: str = "double", latex=None) -> DeriveResult:
    """Derive and render a robot's folder in memory; nothing is written here.

    With `latex` (a path, SymPy backend only) the closed-form model is rendered too.
    """
    config = load_config(config_path)
    if backend == "sympy" and not config.planar:
        raise ConfigError(f"{config.path}: key 'planar': --backend sympy derives sagittal models only "
                          f"(planar = true); use the default CasADi backend for 3D models")
    if latex and backend != "sympy":
        raise ConfigError("--latex needs --backend sympy")
    tree = build_tree(config)
    check_support_chain(tree, config)
    if backend == "sympy":
        from .sympy_backend import build_terms_sympy

        derived = build_terms_sympy(tree, config)
    else:
        derived = build_terms(tree, config.planar)
    # The SymPy folder defaults to generated/<name>_sympy/, next to (not over) the CasADi one.
    dest = Path(out) if out is not None else default_out(config.name + ("_sympy" if backend == "sympy" else ""))
    gen = Generator(config, tree, derived, real=FLOAT if real == "float" else DOUBLE, backend=backend, dest=dest)
    files = gen.render()
    doc = None
    if latex:
        from .sympy_backend import latex_markdown

        command = f"ifpc derive {_shown(config.path)} --backend sympy --latex {_shown(latex)}"
        doc = (Path(latex), latex_markdown(derived, tree, config, command))
    return DeriveResult(gen.dest, files, doc, config, tree, derived)
