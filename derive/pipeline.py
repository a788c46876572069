"""config file -> tree -> symbolic terms -> rendered files: the `ifpc derive` pipeline."""

from __future__ import annotations

from pathlib import Path

from .codegen import Generator
from .config import ConfigError, load_config
from .emit import DOUBLE, FLOAT
from .model import build_tree
from .specs import build_terms


def derive(config_path, *, out=None, backend: str = "casadi", real: str = "double", latex=None):
    """Derive and render a robot's folder in memory: returns (generator, {relative path: bytes}).

    With `latex` (a path, SymPy backend only) the closed-form model is rendered too, as
    `gen.latex = (path, markdown text)`; nothing is written here.
    """
    from .cli import default_out

    config = load_config(config_path)
    if backend == "sympy" and not config.planar:
        raise ConfigError(f"{config.path}: key 'planar': --backend sympy derives sagittal models only "
                          f"(planar = true); use the default CasADi backend for 3D models")
    if latex and backend != "sympy":
        raise ConfigError("--latex needs --backend sympy")
    tree = build_tree(config)
    if backend == "sympy":
        from .sympy_backend import build_terms_sympy

        derived = build_terms_sympy(tree, config)
    else:
        derived = build_terms(tree, config.planar)
    # The SymPy folder defaults to generated/<name>_sympy/, next to (not over) the CasADi one.
    dest = Path(out) if out is not None else default_out(config.name + ("_sympy" if backend == "sympy" else ""))
    gen = Generator(config, tree, derived, real=FLOAT if real == "float" else DOUBLE, backend=backend, dest=dest)
    files = gen.render()
    gen.latex = None
    if latex:
        from .sympy_backend import latex_markdown

        from .cli import REPO

        def shown(path: Path) -> str:
            path = Path(path).resolve()
            return path.relative_to(REPO).as_posix() if path.is_relative_to(REPO) else path.name

        command = f"ifpc derive {shown(config.path)} --backend sympy --latex {shown(latex)}"
        gen.latex = (Path(latex), latex_markdown(derived, tree, config, command))
    return gen, files
