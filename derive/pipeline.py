"""config file -> tree -> symbolic terms -> rendered files: the `ifpc derive` pipeline."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..bundled import default_out
from ..manifest import SECOND_SUFFIX, SUPPORTS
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


def second_dest(dest) -> Path:
    """Where the folder rooted at the second foot goes, beside the first support's folder `dest`:
    `<dest>_second` (generated/talos_rf_second/ for generated/talos_rf/)."""
    dest = Path(dest)
    return dest.with_name(dest.name + SECOND_SUFFIX)


def _tree(config: RobotConfig, joint_order=None) -> Tree:
    tree = build_tree(config, joint_order)
    check_support_chain(tree, config)
    return tree


def second_support(config: RobotConfig, tree: Tree) -> tuple[RobotConfig, Tree]:
    """The config and tree of the model rooted at the second foot, from the first support's config
    and tree: its resolved soles and posture carried over, theta in the same order (by joint name)."""
    stance = tree.stance
    second = config.rooted_at_second_foot(sole=stance.sole, second_sole=stance.second_sole, posture=stance.posture)
    try:
        tree2 = _tree(second, joint_order=tree.joint_names)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (in the model rooted at second_foot '{config.second_foot}')") from None
    if tree2.joint_names != tree.joint_names:  # pragma: no cover - build_tree's joint_order guarantees it
        raise AssertionError("theta order differs between the two supports")
    return second, tree2


def _render(config, tree, dest, backend, real, latex) -> DeriveResult:
    if backend == "sympy":
        from .sympy_backend import build_terms_sympy

        derived = build_terms_sympy(tree, config)
    else:
        derived = build_terms(tree, config.planar)
    gen = Generator(config, tree, derived, real=FLOAT if real == "float" else DOUBLE, backend=backend, dest=dest)
    files = gen.render()
    doc = None
    if latex:
        from .sympy_backend import latex_markdown

        command = f"ifpc derive {_shown(config.path)} --backend sympy --latex {_shown(latex)}"
        doc = (Path(latex), latex_markdown(derived, tree, config, command))
    return DeriveResult(gen.dest, files, doc, config, tree, derived)


def _first(config_path, backend: str, latex) -> tuple[RobotConfig, Tree]:
    config = load_config(config_path)
    if backend == "sympy" and not config.planar:
        raise ConfigError(f"{config.path}: key 'planar': --backend sympy derives sagittal models only "
                          f"(planar = true); use the default CasADi backend for 3D models")
    if latex and backend != "sympy":
        raise ConfigError("--latex needs --backend sympy")
    return config, _tree(config)


def _default_dest(config: RobotConfig, backend: str) -> Path:
    # The SymPy folder defaults to generated/<name>_sympy/, next to (not over) the CasADi one.
    return default_out(config.name + ("_sympy" if backend == "sympy" else ""))


def derive(config_path, *, out=None, backend: str = "casadi", real: str = "double", latex=None,
           support: str = "first") -> DeriveResult:
    """Derive and render one folder of a robot in memory; nothing is written here.

    support="first" (default): the model rooted at the config's support foot, in `out` (default
    generated/<name>/, generated/<name>_sympy/ with the SymPy backend). support="second": the model
    rooted at its second foot (RobotConfig.rooted_at_second_foot), in `out` (default that folder
    + "_second": generated/<name>_second/). With `latex` (a path, SymPy backend, first support only)
    the closed-form model is rendered too.
    """
    if support not in SUPPORTS:
        raise ValueError(f"support must be one of {SUPPORTS}, got {support!r}")
    config, tree = _first(config_path, backend, latex)
    dest = _default_dest(config, backend)
    if support == "second":
        config, tree = second_support(config, tree)
        dest, latex = second_dest(dest), None
    return _render(config, tree, Path(out) if out is not None else dest, backend, real, latex)


def derive_all(config_path, *, out=None, backend: str = "casadi", real: str = "double", latex=None) -> list[DeriveResult]:
    """Every folder of a robot, what `ifpc derive` writes: the first support's folder in `out`
    (default as `derive`) and, with a second_foot, the folder rooted at the second foot in
    second_dest(out). Both are rendered before anything is written (a mistake in either: nothing)."""
    config, tree = _first(config_path, backend, latex)
    dest = Path(out) if out is not None else _default_dest(config, backend)
    results = [_render(config, tree, dest, backend, real, latex)]
    if config.second_foot is not None:
        config2, tree2 = second_support(config, tree)
        results.append(_render(config2, tree2, second_dest(results[0].dest), backend, real, None))
    return results
