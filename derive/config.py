"""The robot config: a small TOML file next to (or pointing at) a URDF or MJCF model.

Every problem is reported as one `ConfigError` line that names the file and the key.
"""

from __future__ import annotations

import hashlib
import keyword
import math
import re
import sysconfig
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..conventions import Sole
from ..manifest import SECOND_SUFFIX, Manifest, ManifestError

ERD_PREFIX = "example-robot-data:"
_C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)

_TOP_KEYS = {
    "name", "model", "support_frame", "support_offset", "base_frame", "planar", "locked",
    "extremity", "sole", "second_sole", "second_foot", "posture",
}
_REQUIRED = ("name", "model", "support_frame", "base_frame")
_EXTREMITY_KEYS = {"name", "frame", "offset"}
FIRST_FOOT = "first_foot"   # the extremity the config's support foot becomes in the model rooted at the second foot
NAME_MAX = 32    # robot and extremity names: they prefix C identifiers (C99 guarantees 31 significant external characters)
TEXT_MAX = 128   # model names printed in C comments and strings
_SOLE_KEYS = Sole.KEYS


class ConfigError(ValueError):
    """A bad robot config or model: the message is one line naming the file and the key or element."""


@dataclass(frozen=True)
class Extremity:
    """A free extremity (hand, swing foot): a name used in C identifiers, a frame of the model and
    the extremity point's offset inside that frame (m)."""

    name: str
    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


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
    sole: Sole | None                 # [sole]; None: from the support link's collision geometry (ifpc.derive.sole)
    posture: dict[str, float] = field(default_factory=dict)
    text: str = ""
    second_foot: str | None = None    # the extremity that is the other foot (double support, walking)
    second_sole: Sole | None = None   # [second_sole]; None: the support sole mirrored in y
    support: str = "first"            # "first": rooted at support_frame, as the file says; "second": rooted_at_second_foot()

    @property
    def model_sha256(self) -> str:
        """sha256 of the model file's bytes."""
        return hashlib.sha256(self.model_path.read_bytes()).hexdigest()

    @property
    def other(self) -> str | None:
        """The C prefix of the model rooted at the other support: `<name>_second` for the first
        support, `<name>` for the second one, None without second_foot."""
        if self.support == "second":
            return self.name[: -len(SECOND_SUFFIX)]
        return None if self.second_foot is None else self.name + SECOND_SUFFIX

    def rooted_at_second_foot(self, *, sole: Sole | None = None, second_sole: Sole | None = None,
                              posture: dict[str, float] | None = None) -> RobotConfig:
        """The same robot standing on its second foot: the config of the model rooted at the second
        foot (walking exchanges the supports), used by `ifpc derive` and by `ifpc verify`.

        * name `<name>_second`;
        * support frame: the second foot's frame, support offset: that extremity's offset;
        * extremities: the config's, in their order, the second foot's place taken by the config's
          support foot as extremity `first_foot` (frame support_frame, offset support_offset);
          second_foot = "first_foot";
        * sole and second sole exchanged: `sole`, `second_sole` are the FIRST support's resolved
          soles (its folder's sole and second sole; default the config's [sole], [second_sole], the
          latter else [sole] mirrored in y);
        * `posture`: the first support's posture by joint name (its folder's, solved or not; default
          the config's [posture]), kept as is: the same posture whichever foot is the support;
        * base frame, locked joints, planar, the config text: unchanged.

        Raises ConfigError if the config has no second_foot, is already rooted at it, has another
        extremity whose C name is first_foot's, or a name too long for the suffix.
        """
        where = str(self.path)
        if self.support != "first":
            raise ConfigError(f"{where}: '{self.name}' is already rooted at the second foot")
        if self.second_foot is None:
            raise ConfigError(f"{where}: key 'second_foot': missing (no second foot to root the model at)")
        name = self.name + SECOND_SUFFIX
        if len(name) > NAME_MAX:
            raise ConfigError(f"{where}: key 'name': '{self.name}' has {len(self.name)} characters, at most "
                              f"{NAME_MAX - len(SECOND_SUFFIX)} with a second_foot (the model rooted at it is "
                              f"named '{_cut(name)}')")
        for i, e in enumerate(self.extremities):
            if e.name != self.second_foot and e.name.upper() == FIRST_FOOT.upper():
                raise ConfigError(f"{where}: key 'extremity[{i}].name': '{e.name}' is taken by the model rooted at "
                                  f"the second foot (its extremity '{FIRST_FOOT}' is the support foot); rename it")
        foot = next(e for e in self.extremities if e.name == self.second_foot)
        first = Extremity(FIRST_FOOT, self.support_frame, self.support_offset)
        sole = self.sole if sole is None else sole
        if second_sole is None:
            second_sole = self.second_sole if self.second_sole is not None else None if sole is None else sole.mirrored()
        return replace(
            self, name=name, support_frame=foot.frame, support_offset=foot.offset,
            extremities=tuple(first if e.name == self.second_foot else e for e in self.extremities),
            second_foot=FIRST_FOOT, sole=second_sole, second_sole=sole,
            posture=dict(self.posture if posture is None else posture), support="second")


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
        shown = str(path) if str(path).isprintable() else repr(str(path))  # one line, whatever the value holds
        raise ConfigError(f"{where}: key 'model': file not found: {shown}")
    if path.suffix.lower() not in (".urdf", ".xml", ".mjcf"):
        raise ConfigError(f"{where}: key 'model': expected a .urdf or MJCF .xml file, got '{path.name}'")
    return path.resolve()


def _number(value, where: str, key: str, bound: float = 1e3) -> float:
    """A finite number of magnitude at most `bound` (m or rad: larger is a typo, and would overflow
    the generated constants)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: key '{key}': expected a number, got {_shown(value)}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: key '{key}': expected a finite number, got {value!r}")
    if abs(value) > bound:
        raise ConfigError(f"{where}: key '{key}': {_shown(value)} is out of range (at most {bound:g} in magnitude)")
    return float(value)


def _shown(value, limit: int = 60) -> str:
    """repr of a value, cut to `limit` characters, for one-line messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _cut(text: str, limit: int = 40) -> str:
    """A user-given key or name for a one-line message: control characters escaped, cut to `limit`."""
    text = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in str(text))
    return text if len(text) <= limit else text[: limit - 3] + "..."


shown_key = _cut


def _string(value, where: str, key: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: key '{key}': expected a non-empty string, got {_shown(value)}")
    return value


def _c_identifier(value: str, where: str, key: str) -> str:
    """A name printed into C identifiers and macros: a C identifier of at most NAME_MAX characters,
    no C or Python keyword."""
    if len(value) > NAME_MAX:
        raise ConfigError(f"{where}: key '{key}': {len(value)} characters, at most {NAME_MAX} (it prefixes C identifiers)")
    if not _C_IDENT.match(value) or value in _C_KEYWORDS or keyword.iskeyword(value):
        raise ConfigError(f"{where}: key '{key}': {_shown(value)} is not a valid C identifier")
    return value


def check_c_text(value: str, where: str, what: str) -> str:
    """A model name that the generated C prints in comments and string literals (joint and frame
    names, the model file name): printable ASCII, at most TEXT_MAX characters, no quote,
    backslash or comment delimiter."""
    bad = (len(value) > TEXT_MAX or not value or any(not (" " <= ch <= "~") for ch in value)
           or any(tok in value for tok in ('"', "\\", "/*", "*/")))
    if bad:
        raise ConfigError(f"{where}: {what} {_shown(value)}: the generated C prints it; use at most {TEXT_MAX} "
                          f"printable ASCII characters without quotes, backslashes or comment delimiters")
    return value


def _offset(value, where: str, key: str) -> tuple[float, float, float]:
    """A translation [x, y, z] in metres (support_offset, an extremity's offset)."""
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: key '{key}': expected 3 numbers [x, y, z]")
    return tuple(_number(v, where, key, bound=10.0) for v in value)


def _sole(table, where: str, key: str) -> Sole:
    """A sole rectangle table around its foot's point (RF for [sole]), metres in the sole frame."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: key '{key}': expected a table {', '.join(_SOLE_KEYS)}")
    bad = sorted(set(table) - set(_SOLE_KEYS))
    if bad:
        raise ConfigError(f"{where}: key '{key}.{_cut(bad[0])}': unknown key (allowed: {', '.join(_SOLE_KEYS)})")
    missing = [k for k in _SOLE_KEYS if k not in table]
    if missing:
        raise ConfigError(f"{where}: key '{key}': missing '{missing[0]}'")
    sole = Sole(*(_number(table[k], where, f"{key}.{k}", bound=10.0) for k in _SOLE_KEYS))
    check_sole(sole, where, key)
    return sole


def check_sole(sole: Sole, where: str, key: str) -> None:
    """A sole is a proper rectangle with its foot's point strictly inside (eqs. 7-8 need both)."""
    if sole.x_front <= sole.x_back:
        raise ConfigError(f"{where}: key '{key}.x_front': the front edge ({sole.x_front!r}) lies behind the back edge x_back ({sole.x_back!r})")
    if sole.y_left <= sole.y_right:
        raise ConfigError(f"{where}: key '{key}.y_left': the left edge ({sole.y_left!r}) lies right of the right edge y_right ({sole.y_right!r})")
    if not (sole.x_back < 0.0 < sole.x_front and sole.y_right < 0.0 < sole.y_left):
        raise ConfigError(f"{where}: key '{key}': the foot's point must lie strictly inside the sole "
                          f"(x_back < 0 < x_front, y_right < 0 < y_left)")


def _name_map(table, where: str, key: str) -> dict[str, float]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: key '{key}': expected a table of joint = value")
    return {str(k): _number(v, where, f"{key}.{_cut(str(k))}") for k, v in table.items()}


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
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{where}: not a UTF-8 text file (byte {exc.start})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: invalid TOML: {exc}") from None

    unknown = sorted(set(raw) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{where}: unknown key '{_cut(unknown[0])}' (allowed: {', '.join(sorted(_TOP_KEYS))})")
    for key in _REQUIRED:
        if key not in raw:
            raise ConfigError(f"{where}: missing key '{key}'")

    name = _c_identifier(_string(raw["name"], where, "name"), where, "name")
    model = _string(raw["model"], where, "model")
    model_path = resolve_model_path(model, path.parent, where)

    offset = _offset(raw.get("support_offset", [0.0, 0.0, 0.0]), where, "support_offset")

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
            raise ConfigError(f"{where}: key '{key}.{_cut(bad[0])}': unknown key (allowed: {', '.join(sorted(_EXTREMITY_KEYS))})")
        for sub in ("name", "frame"):
            if sub not in ext:
                raise ConfigError(f"{where}: key '{key}': missing '{sub}'")
        ename = _c_identifier(_string(ext["name"], where, f"{key}.name"), where, f"{key}.name")
        same = next((e.name for e in extremities if e.name.upper() == ename.upper()), None)
        if same is not None:
            what = "duplicate extremity name" if same == ename else f"extremity name '{ename}' gives the same C macros as"
            raise ConfigError(f"{where}: key '{key}.name': {what} '{same}'")
        frame = check_c_text(_string(ext["frame"], where, f"{key}.frame"), where, f"key '{key}.frame':")
        extremities.append(Extremity(ename, frame, _offset(ext.get("offset", [0.0, 0.0, 0.0]), where, f"{key}.offset")))

    second_foot = None
    if "second_foot" in raw:
        second_foot = _string(raw["second_foot"], where, "second_foot")
        if second_foot not in [e.name for e in extremities]:
            have = ", ".join(e.name for e in extremities) or "none"
            raise ConfigError(f"{where}: key 'second_foot': no extremity '{_cut(second_foot)}' (have: {have})")
    sole = _sole(raw["sole"], where, "sole") if "sole" in raw else None
    second_sole = _sole(raw["second_sole"], where, "second_sole") if "second_sole" in raw else None
    if second_sole is not None and second_foot is None:
        raise ConfigError(f"{where}: key 'second_sole': needs 'second_foot' (the extremity that is the other foot)")

    return RobotConfig(
        path=path.resolve(),
        name=name,
        model=model,
        model_path=model_path,
        support_frame=check_c_text(_string(raw["support_frame"], where, "support_frame"), where, "key 'support_frame':"),
        support_offset=offset,
        base_frame=check_c_text(_string(raw["base_frame"], where, "base_frame"), where, "key 'base_frame':"),
        planar=planar,
        locked=_name_map(raw.get("locked", {}), where, "locked"),
        extremities=tuple(extremities),
        sole=sole,
        posture=_name_map(raw.get("posture", {}), where, "posture"),
        text=text,
        second_foot=second_foot,
        second_sole=second_sole,
    )


def folder_config(folder) -> tuple[Manifest, RobotConfig]:
    """The manifest of a generated folder and the robot config it was derived from (unchanged since).

    A folder rooted at the second foot (manifest robot.support "second") gets its config rebuilt by
    RobotConfig.rooted_at_second_foot, with the first support's soles and posture from its manifest
    (its second sole and sole, exchanged back, and its posture)."""
    try:
        manifest = Manifest.load(Path(folder))
    except ManifestError as exc:
        raise ConfigError(str(exc)) from None
    cfg_path = manifest.config_path
    if not cfg_path.is_file():
        raise ConfigError(f"{manifest.folder / 'MANIFEST.json'}: config '{manifest.config_file}' not found next to the folder")
    config = load_config(cfg_path)
    if hashlib.sha256(config.text.encode()).hexdigest() != manifest.config_sha256:
        raise ConfigError(f"{cfg_path}: changed since {folder} was generated; run `ifpc derive {cfg_path}` first")
    if config.model_sha256 != manifest.model_sha256:
        raise ConfigError(f"{config.model_path}: model file changed since {folder} was generated; run `ifpc derive` first")
    r = manifest.robot
    if r.support == "second":
        config = config.rooted_at_second_foot(sole=r.second_sole, second_sole=r.sole,
                                              posture=dict(zip(r.joint_names, r.posture)))
    if config.name != r.name:
        raise ConfigError(f"{manifest.folder / 'MANIFEST.json'}: robot '{r.name}' (rooted at the {r.support} support), "
                          f"but its config gives '{config.name}'")
    return manifest, config
