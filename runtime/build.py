"""The compile cache: C built once per content, shared by the runtime loader and the firmware tool.

An entry is a directory `cache_dir() / <name>`, where the name carries a content key (sha256 over
the sources, the headers they include, the compiler's identity and the flags). It is filled in a
temporary directory beside it and published by renaming that directory into place, so a reader
sees a complete entry or none, and concurrent builders of one key do not clash (the first rename
wins, the other copy is dropped).

    key = content_key(sources + headers(include_dirs), compiler=compiler(), flags=flags)
    entry = cached(f"mylib-{key}", lambda tmp: run([compiler(), ..., "-o", str(tmp / "x.o")], "x.c"))

`build_shared` is the host shared library `ifpc.runtime.load` and `ifpc.runtime.controller` load
through ctypes; `firmware/` caches its cross-compiled objects under `cache_dir() / "firmware"`.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Iterable, Sequence, TypeVar

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Werror", "-pedantic")
"""Host flags of `build_shared`."""

T = TypeVar("T")
R = TypeVar("R")


class BuildError(RuntimeError):
    """A compiler or binary tool failed: the first line names the tool, the file and the first error."""


def cache_dir() -> Path:
    """Where compiled code lives: $IFPC_CACHE_DIR, else $XDG_CACHE_HOME/ifpc, else ~/.cache/ifpc."""
    env = os.environ.get("IFPC_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "ifpc"


def compiler() -> str:
    """The host C compiler: $CC, else cc."""
    return os.environ.get("CC", "cc")


@functools.cache
def compiler_id(cc: str) -> str:
    """The first line of `cc --version`, so that a compiler upgrade changes every key."""
    return run([cc, "--version"], "--version").splitlines()[0]


_ERROR = re.compile(r"(^|\s)(fatal )?error:|undefined reference")   # the line worth a one-line message


def run(cmd: Sequence[str], what: str, *, cwd: Path | None = None) -> str:
    """Run a tool and return its stdout; BuildError naming `what` (and the first error line) if it fails."""
    try:
        res = subprocess.run(list(cmd), capture_output=True, text=True, cwd=cwd)
    except FileNotFoundError:
        raise BuildError(f"{cmd[0]} not found (needed for {what})") from None
    if res.returncode != 0:
        err = res.stderr.strip()
        lines = err.splitlines() or ["(no output)"]
        first = next((ln for ln in lines if _ERROR.search(ln)), lines[0])
        raise BuildError(f"{cmd[0]} failed on {what}: {first}" + (f"\n{err[:4000]}" if len(lines) > 1 else ""))
    return res.stdout


# -- keys -------------------------------------------------------------------------------------------

def headers(include_dirs: Iterable[Path]) -> list[Path]:
    """The *.h of each include directory, sorted within each."""
    return [p for d in include_dirs for p in sorted(Path(d).glob("*.h"))]


def content_key(files: Iterable[Path], *, compiler: str, flags: Sequence[str] = (), root: Path | None = None) -> str:
    """24 hex digits of sha256 over the compiler's identity, the flags and the files (name and
    bytes, in the order given; the name is relative to root if given, else the bare file name)."""
    h = hashlib.sha256()
    h.update(compiler_id(compiler).encode())
    h.update(" ".join(flags).encode())
    for p in files:
        p = Path(p)
        h.update((p.relative_to(root).as_posix() if root is not None else p.name).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:24]


def folder_hash(folder: Path, extra: Sequence[str] = ()) -> str:
    """Content key of a generated folder (every .c and .h under it) for the host compiler, CFLAGS and extra."""
    folder = Path(folder)
    files = [p for p in sorted(folder.rglob("*")) if p.suffix in (".c", ".h") and p.is_file()]
    return content_key(files, compiler=compiler(), flags=(*CFLAGS, *extra), root=folder)


# -- entries ----------------------------------------------------------------------------------------

def cached(name: str, make: Callable[[Path], None]) -> Path:
    """The cache entry `cache_dir() / name` (a directory; name may contain "/"): if absent, make(tmp)
    fills a fresh temporary directory beside it, which is then renamed into place."""
    dest = cache_dir() / name
    if dest.is_dir():
        return dest
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}-", dir=dest.parent))
    try:
        make(tmp)
        try:
            tmp.rename(dest)
        except OSError:  # another process published the same key first
            pass
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return dest


def parallel(fn: Callable[[T], R], items: Iterable[T], jobs: int | None = None) -> list[R]:
    """fn over items on `jobs` threads (default: one per CPU), results in the order of items; the
    first exception is raised once every started call has finished."""
    items = list(items)
    with ThreadPoolExecutor(max_workers=max(1, min(jobs or os.cpu_count() or 1, len(items) or 1))) as pool:
        return list(pool.map(fn, items))


# -- host shared libraries --------------------------------------------------------------------------

def build_shared(sources: list[Path], include_dirs: list[Path], name: str, key: str, extra: Sequence[str] = (),
                 link: Sequence[str] = ()) -> Path:
    """Compile sources (in parallel, host compiler, CFLAGS + extra) and link `lib<name>.so` (with the flags
    link) in the cache entry `<name>-<key>`, once per key; returns the library's path."""
    lib = f"lib{name}.so"
    incs = [f"-I{d}" for d in include_dirs]
    cc = compiler()

    def make(tmp: Path) -> None:
        objs = [tmp / f"{i:03d}_{Path(src).stem}.o" for i, src in enumerate(sources)]
        parallel(lambda so: run([cc, *CFLAGS, *extra, *incs, "-c", str(so[0]), "-o", str(so[1])], Path(so[0]).name),
                 zip(sources, objs))
        run([cc, "-shared", *map(str, objs), "-o", str(tmp / lib), *link, "-lm"], name)
        for o in objs:
            o.unlink()

    return cached(f"{name}-{key}", make) / lib


# -- derived folders --------------------------------------------------------------------------------

def _derive_sources() -> list[Path]:
    """The code and templates a derived folder depends on (the derive package and the templates)."""
    import ifpc.derive
    import ifpc.templates

    roots = [Path(ifpc.derive.__file__).parent, Path(ifpc.templates.__file__).parent]
    return [p for r in roots for p in sorted(r.rglob("*")) if p.is_file() and p.suffix in (".py", ".jinja")]


def derived(config_path) -> Path:
    """The generated folder of a robot config, derived once per content: `cache_dir() / "derive" /
    <name>-<key> / <name>` (with `<name>_second` beside it for a config with second_foot), the key a sha256 over the config's path and text, the model file, the derive code
    and templates and the tool versions. Raises ifpc.derive.config.ConfigError on a bad config."""
    from importlib.metadata import version

    from ifpc.derive.config import load_config
    from ifpc.derive.pipeline import derive_all

    cfg = load_config(config_path)
    h = hashlib.sha256()
    for part in (str(cfg.path.resolve()), cfg.text, cfg.model_sha256,
                 *(f"{p}={version(p)}" for p in ("casadi", "sympy", "jinja2", "pin"))):
        h.update(part.encode())
    for p in _derive_sources():
        h.update(p.name.encode())
        h.update(p.read_bytes())
    entry = cache_dir() / "derive" / f"{cfg.name}-{h.hexdigest()[:24]}"

    def make(tmp: Path) -> None:
        # every folder of the config (the second support's beside the first), rendered for entry, written to tmp
        for res in derive_all(cfg.path, out=entry / cfg.name):
            for rel, data in res.files.items():
                path = tmp / res.dest.name / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)

    return cached(f"derive/{entry.name}", make) / cfg.name
