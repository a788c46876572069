"""The robot config: a small TOML file next to (or pointing at) a URDF or MJCF model.

Every problem is reported as one `ConfigError` line that names the file and the key.
"""

from __future__ import annotations

import hashlib
import keyword
import re
import sysconfig
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..conventions import Sole

ERD_PREFIX = "example-robot-data:"
_C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)

_TOP_KEYS = {
    "name", "model", "support_frame", "support_offset", "base_frame", "planar", "locked",
    "extremity", "sole", "posture",
}
_REQUIRED = ("name", "model", "support_frame", "base_frame")
_EXTREMITY_KEYS = {"name", "frame"}
_SOLE_KEYS = Sole.KEYS


class ConfigError(ValueError):
    """A bad robot config or model: the message is one line naming the file and the key or element."""


@dataclass(frozen=True)
class Extremity:
    """A free extremity (hand, swing foot): a name used in C identifiers and a frame of the model."""

    name: str
    frame: str


@dataclass(frozen=True)
class RobotConfig:
    """A parsed, validated robot config (model-independent checks only)."""

    path: Path
    name: str
    model: str
    model_path: Path
    support_frame: str
    support_offset: tuple[float, float, float]
    base_frame: str
    planar: bool
    locked: dict[str, float]
    extremities: tuple[Extremity, ...]
    sole: Sole | None
    posture: dict[str, float] = field(default_factory=dict)
    text: str = ""

    @property
    def model_sha256(self) -> str:
        """sha256 of the model file's bytes."""
        return hashlib.sha256(self.model_path.read_bytes()).hexdigest()


def erd_share_dir() -> Path:
    """The folder that holds example-robot-data's robots, as installed by pip (cmeel prefix)."""
    for key in ("purelib", "platlib"):
        cand = Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if cand.is_dir():
            return cand
    raise ConfigError("example-robot-data is not installed (pip install example-robot-data)")


def resolve_model_path(spec: str, base_dir: Path, where: str) -> Path:
    """Resolve a `model` value: relative to the config, absolute, or example-robot-data:<path>."""
    if spec.startswith(ERD_PREFIX):
        path = erd_share_dir() / spec[len(ERD_PREFIX):]
    else:
        path = Path(spec)
        if not path.is_absolute():
            path = base_dir / path
    if not path.is_file():
        raise ConfigError(f"{where}: key 'model': file not found: {path}")
    if path.suffix.lower() not in (".urdf", ".xml", ".mjcf"):
        raise ConfigError(f"{where}: key 'model': expected a .urdf or MJCF .xml file, got '{path.name}'")
    return path.resolve()


def _number(value, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: key '{key}': expected a number, got {value!r}")
    return float(value)


def _string(value, where: str, key: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: key '{key}': expected a non-empty string, got {value!r}")
    return value


def _c_identifier(value: str, where: str, key: str) -> str:
    if not _C_IDENT.match(value) or value in _C_KEYWORDS or keyword.iskeyword(value):
        raise ConfigError(f"{where}: key '{key}': '{value}' is not a valid C identifier")
    return value


def _name_map(table, where: str, key: str) -> dict[str, float]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: key '{key}': expected a table of joint = value")
    return {str(k): _number(v, where, f"{key}.{k}") for k, v in table.items()}


def load_config(path: str | Path) -> RobotConfig:
    """Read and validate a robot config TOML file."""
    path = Path(path)
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{where}: config file not found") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read config: {exc.strerror}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: invalid TOML: {exc}") from None

    unknown = sorted(set(raw) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' (allowed: {', '.join(sorted(_TOP_KEYS))})")
    for key in _REQUIRED:
        if key not in raw:
            raise ConfigError(f"{where}: missing key '{key}'")

    name = _c_identifier(_string(raw["name"], where, "name"), where, "name")
    model = _string(raw["model"], where, "model")
    model_path = resolve_model_path(model, path.parent, where)

    offset = raw.get("support_offset", [0.0, 0.0, 0.0])
    if not isinstance(offset, list) or len(offset) != 3:
        raise ConfigError(f"{where}: key 'support_offset': expected 3 numbers [x, y, z]")
    offset = tuple(_number(v, where, "support_offset") for v in offset)

    planar = raw.get("planar", False)
    if not isinstance(planar, bool):
        raise ConfigError(f"{where}: key 'planar': expected true or false, got {planar!r}")

    extremities = []
    ext_raw = raw.get("extremity", [])
    if not isinstance(ext_raw, list):
        raise ConfigError(f"{where}: key 'extremity': expected [[extremity]] tables")
    for i, ext in enumerate(ext_raw):
        key = f"extremity[{i}]"
        if not isinstance(ext, dict):
            raise ConfigError(f"{where}: key '{key}': expected a table with name and frame")
        bad = sorted(set(ext) - _EXTREMITY_KEYS)
        if bad:
            raise ConfigError(f"{where}: key '{key}.{bad[0]}': unknown key (allowed: frame, name)")
        for sub in ("name", "frame"):
            if sub not in ext:
                raise ConfigError(f"{where}: key '{key}': missing '{sub}'")
        ename = _c_identifier(_string(ext["name"], where, f"{key}.name"), where, f"{key}.name")
        if any(e.name == ename for e in extremities):
            raise ConfigError(f"{where}: key '{key}.name': duplicate extremity name '{ename}'")
        extremities.append(Extremity(ename, _string(ext["frame"], where, f"{key}.frame")))

    sole = None
    if "sole" in raw:
        table = raw["sole"]
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: key 'sole': expected a table {', '.join(_SOLE_KEYS)}")
        bad = sorted(set(table) - set(_SOLE_KEYS))
        if bad:
            raise ConfigError(f"{where}: key 'sole.{bad[0]}': unknown key (allowed: {', '.join(_SOLE_KEYS)})")
        missing = [k for k in _SOLE_KEYS if k not in table]
        if missing:
            raise ConfigError(f"{where}: key 'sole': missing '{missing[0]}'")
        sole = Sole(*(_number(table[k], where, f"sole.{k}") for k in _SOLE_KEYS))
        if not (sole.x_back < 0.0 < sole.x_front and sole.y_right < 0.0 < sole.y_left):
            raise ConfigError(f"{where}: key 'sole': RF must lie strictly inside the sole (x_back < 0 < x_front, y_right < 0 < y_left)")

    return RobotConfig(
        path=path.resolve(),
        name=name,
        model=model,
        model_path=model_path,
        support_frame=_string(raw["support_frame"], where, "support_frame"),
        support_offset=offset,
        base_frame=_string(raw["base_frame"], where, "base_frame"),
        planar=planar,
        locked=_name_map(raw.get("locked", {}), where, "locked"),
        extremities=tuple(extremities),
        sole=sole,
        posture=_name_map(raw.get("posture", {}), where, "posture"),
        text=text,
    )
