"""The bundled robots: their configs under robots/ and their committed folders under generated/.

They ship inside the package (ifpc/robots/, ifpc/generated/ in an installed wheel) and sit at the
top of a checkout; `data_root()` is whichever holds them. A bundled robot is addressable by the
name of its folder under robots/ ("talos") or by its config `name` ("talos_rf"), wherever a
config or a generated folder is expected; anything else is taken as a path.
"""

from __future__ import annotations

import functools
import re
import tomllib
from pathlib import Path

from .manifest import SECOND_SUFFIX

_HERE = Path(__file__).resolve().parent


def data_root() -> Path:
    """The folder holding robots/ and generated/: the installed package, else the checkout."""
    return _HERE if (_HERE / "robots").is_dir() else _HERE.parent


def is_checkout() -> bool:
    """True when running from a source checkout (robots/ beside the package, not inside it)."""
    return data_root() != _HERE


@functools.cache
def _robots() -> dict[str, tuple[str, Path]]:
    """robots/<dir> -> (config name, config path), for every bundled config."""
    out = {}
    for cfg in sorted((data_root() / "robots").glob("*/robot.toml")):
        try:
            name = tomllib.loads(cfg.read_text(encoding="utf-8")).get("name", cfg.parent.name)
        except (OSError, tomllib.TOMLDecodeError):
            continue
        out[cfg.parent.name] = (str(name), cfg)
    return out


def names() -> list[str]:
    """Bundled robot names as robots/ spells them."""
    return list(_robots())


def _lookup(name: str) -> tuple[str, Path] | None:
    robots = _robots()
    if name in robots:
        return robots[name]
    for prefix, cfg in robots.values():
        if prefix == name:
            return prefix, cfg
    return None


_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


def config_path(spec) -> Path:
    """A robot config: the bundled one named `spec` if `spec` is a bare name that is not a file, else the path."""
    path = Path(spec)
    if not path.exists() and _NAME.match(str(spec)) and (hit := _lookup(str(spec))) is not None:
        return hit[1]
    return path


def generated_folder(spec) -> Path:
    """A generated folder: the bundled one of robot `spec` (robots/ name or config name; with the suffix
    "_second": its folder rooted at the second foot) if `spec` is a bare name that is not a folder here,
    else the path."""
    path = Path(spec)
    if not path.exists() and _NAME.match(str(spec)):
        if (hit := _lookup(str(spec))) is not None:
            return data_root() / "generated" / hit[0]
        first, second = str(spec).removesuffix(SECOND_SUFFIX), str(spec).endswith(SECOND_SUFFIX)
        if second and (hit := _lookup(first)) is not None:  # the folder rooted at the robot's second foot
            return data_root() / "generated" / (hit[0] + SECOND_SUFFIX)
    return path


def default_out(name: str) -> Path:
    """Where `ifpc derive` writes by default: generated/<name>/ of the checkout, else of the current folder."""
    return (data_root() if is_checkout() else Path.cwd()) / "generated" / name
