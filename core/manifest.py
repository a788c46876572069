"""MANIFEST.json of a generated folder, as one typed object.

`ifpc derive` builds a `Manifest` and writes `to_json()`; every reader (the runtime loader, the
controller binding, the simulator, the feasibility check, the firmware tools, verify) calls
`Manifest.load(folder)`. Joint limits, posture and sole live here, so nobody parses the C header.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .conventions import Sole

SCHEMA = 2
"""Version of the layout below; a reader refuses any other."""

REALS = ("double", "float")
SUPPORTS = ("first", "second")
SECOND_SUFFIX = "_second"
"""A config with second_foot gives two folders: `<folder>` rooted at its support foot and
`<folder>_second` rooted at the second foot (docs/conventions.md, "The two supports")."""


class ManifestError(ValueError):
    """A folder without a readable MANIFEST.json: one line naming the folder and what is wrong."""


@dataclass(frozen=True)
class Extremity:
    """A free extremity: its config name, its model frame, the theta indices of its chain B -> frame,
    and the extremity point's offset inside the frame (m)."""

    name: str
    frame: str
    joints: tuple[int, ...]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Robot:
    """The robot as the folder's C header describes it (theta order throughout)."""

    name: str
    nj: int
    nt: int
    planar: bool
    mass: float
    g0: float
    joint_names: tuple[str, ...]
    theta_min: tuple[float, ...]   # -inf where unbounded
    theta_max: tuple[float, ...]   # +inf where unbounded
    posture: tuple[float, ...]     # config [posture], 0 elsewhere
    sole: Sole | None              # the support sole around RF (config [sole] or collision geometry)
    extremities: tuple[Extremity, ...]
    second_foot: str | None = None  # the extremity that is the other foot
    second_sole: Sole | None = None
    support: str = "first"          # the support the tree is rooted at: "first" (config support_frame) or "second" (second_foot)
    other: str | None = None        # the prefix of the folder rooted at the other support (None without second_foot)

    @property
    def ne(self) -> int:
        return len(self.extremities)

    def extremity(self, name: str) -> Extremity:
        for e in self.extremities:
            if e.name == name:
                return e
        raise KeyError(f"no extremity '{name}' (have: {', '.join(e.name for e in self.extremities) or 'none'})")


@dataclass(frozen=True)
class Output:
    """An output array of a generated function: rows x cols (column vector when cols = 1), `blocks`
    stacked copies for the per-extremity fields of `<prefix>_terms_t`."""

    name: str
    rows: int
    cols: int
    blocks: int = 0

    @property
    def size(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class Function:
    """A generated C function `<prefix>_<name>(inputs..., outputs...)` and its operation count."""

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[Output, ...]
    ops: int


@dataclass(frozen=True)
class Manifest:
    """Everything `ifpc derive` records about a generated folder."""

    ifpc: str
    spec_hash: str
    backend: str
    real: str
    tools: dict[str, str]
    model_spec: str
    model_file: str
    model_sha256: str
    config_file: str               # relative to the folder
    config_sha256: str
    config_text: str
    robot: Robot
    functions: tuple[Function, ...]
    terms_ops: int
    terms_fields: tuple[Output, ...]
    files: dict[str, str] = field(default_factory=dict)   # relative path -> sha256
    folder: Path | None = None     # where it was loaded from

    # -- reading -------------------------------------------------------------------
    @classmethod
    def load(cls, folder) -> Manifest:
        """The manifest of a folder written by `ifpc derive`; ManifestError if there is none or it is unreadable."""
        folder = Path(folder).resolve()
        path = folder / "MANIFEST.json"
        if not path.is_file():
            raise ManifestError(f"{folder}: no MANIFEST.json (not a folder written by `ifpc derive`)")
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ManifestError(f"{path}: unreadable ({exc})") from None
        return cls.from_dict(doc, folder=folder, where=str(path))

    @classmethod
    def from_dict(cls, doc: dict, *, folder: Path | None = None, where: str = "MANIFEST.json") -> Manifest:
        if doc.get("schema") != SCHEMA:
            raise ManifestError(f"{where}: schema {doc.get('schema')!r}, this ifpc reads schema {SCHEMA}; "
                                f"regenerate the folder with `ifpc derive`")
        try:
            r = doc["robot"]
            robot = Robot(
                name=r["name"], nj=r["nj"], nt=r["nt"], planar=r["planar"], mass=r["mass"], g0=r["g0"],
                joint_names=tuple(r["joint_names"]),
                theta_min=tuple(-math.inf if v is None else v for v in r["theta_min"]),
                theta_max=tuple(math.inf if v is None else v for v in r["theta_max"]),
                posture=tuple(r["posture"]),
                sole=None if r["sole"] is None else Sole(**r["sole"]),
                extremities=tuple(Extremity(e["name"], e["frame"], tuple(e["joints"]), tuple(e["offset"]))
                                  for e in r["extremities"]),
                second_foot=r["second_foot"],
                second_sole=None if r["second_sole"] is None else Sole(**r["second_sole"]),
                support=r.get("support", "first"),   # absent in folders written before the second support
                other=r.get("other"),
            )
            if robot.support not in SUPPORTS:
                raise ManifestError(f"{where}: robot.support {robot.support!r}, expected one of {', '.join(SUPPORTS)}")
            functions, terms = [], None
            for f in doc["functions"]:
                if f["name"] == "terms":
                    terms = f
                    continue
                functions.append(Function(f["name"], tuple(f["inputs"]),
                                          tuple(Output(o["name"], o["rows"], o["cols"]) for o in f["outputs"]), f["ops"]))
            if terms is None:
                raise KeyError("terms")
            m = cls(
                ifpc=doc["ifpc"], spec_hash=doc["spec_hash"], backend=doc["backend"], real=doc["real"],
                tools=dict(doc["tools"]),
                model_spec=doc["model"]["spec"], model_file=doc["model"]["file"], model_sha256=doc["model"]["sha256"],
                config_file=doc["config"]["file"], config_sha256=doc["config"]["sha256"], config_text=doc["config"]["text"],
                robot=robot, functions=tuple(functions), terms_ops=terms["ops"],
                terms_fields=tuple(Output(o["name"], o["rows"], o["cols"], o["blocks"]) for o in terms["fields"]),
                files=dict(doc.get("files", {})), folder=folder)
        except (KeyError, TypeError) as exc:
            raise ManifestError(f"{where}: missing or malformed entry {exc}") from None
        if m.real not in REALS:
            raise ManifestError(f"{where}: unknown real type {m.real!r} (expected double or float)")
        return m

    # -- writing -------------------------------------------------------------------
    def to_dict(self) -> dict:
        r = self.robot
        return {
            "schema": SCHEMA,
            "ifpc": self.ifpc,
            "spec_hash": self.spec_hash,
            "backend": self.backend,
            "real": self.real,
            "tools": self.tools,
            "model": {"spec": self.model_spec, "file": self.model_file, "sha256": self.model_sha256},
            "config": {"file": self.config_file, "sha256": self.config_sha256, "text": self.config_text},
            "robot": {
                "name": r.name, "nj": r.nj, "nt": r.nt, "ne": r.ne, "planar": r.planar, "mass": r.mass, "g0": r.g0,
                "joint_names": list(r.joint_names),
                "theta_min": [None if math.isinf(v) else v for v in r.theta_min],
                "theta_max": [None if math.isinf(v) else v for v in r.theta_max],
                "posture": list(r.posture),
                "sole": None if r.sole is None else r.sole.as_dict(),
                "second_foot": r.second_foot,
                "second_sole": None if r.second_sole is None else r.second_sole.as_dict(),
                "support": r.support,
                "other": r.other,
                "extremities": [{"name": e.name, "frame": e.frame, "joints": list(e.joints), "offset": list(e.offset)}
                                for e in r.extremities],
            },
            "functions": [
                {"name": f.name, "inputs": list(f.inputs),
                 "outputs": [{"name": o.name, "rows": o.rows, "cols": o.cols} for o in f.outputs], "ops": f.ops}
                for f in self.functions
            ] + [{"name": "terms", "inputs": ["theta", "dtheta"], "ops": self.terms_ops,
                  "fields": [{"name": o.name, "rows": o.rows, "cols": o.cols, "blocks": o.blocks} for o in self.terms_fields]}],
            "files": dict(sorted(self.files.items())),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"

    # -- lookups -------------------------------------------------------------------
    @property
    def config_path(self) -> Path:
        """The robot config this folder was derived from (resolved from the folder)."""
        if self.folder is None:
            raise ManifestError("manifest not loaded from a folder: no config path")
        return (self.folder / self.config_file).resolve()

    @property
    def other_folder(self) -> Path | None:
        """The folder rooted at the other support, beside this one (`<folder>_second` for the first
        support, the folder without `_second` for the second); None without a second foot (or for a
        second-support folder written elsewhere than beside its first)."""
        if self.robot.other is None:
            return None
        if self.folder is None:
            raise ManifestError("manifest not loaded from a folder: no other folder")
        name = self.folder.name
        if self.robot.support == "first":
            return self.folder.with_name(name + SECOND_SUFFIX)
        return self.folder.with_name(name[: -len(SECOND_SUFFIX)]) if name.endswith(SECOND_SUFFIX) else None

    def function(self, name: str) -> Function:
        for f in self.functions:
            if f.name == name:
                return f
        raise KeyError(f"{self.robot.name}: no generated function '{name}'")

    def ops(self) -> dict[str, int]:
        """Operation count of every function, `terms` included."""
        return {**{f.name: f.ops for f in self.functions}, "terms": self.terms_ops}
