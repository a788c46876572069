"""ifpc.runtime.build (the one compile cache) and ifpc.runtime.load (a generated folder through ctypes, read from its typed manifest)."""

from __future__ import annotations

import numpy as np
import pytest
from bundled import REPO

from ifpc.manifest import Manifest
from ifpc.runtime import build
from ifpc.runtime.load import BuildError, load


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("IFPC_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_cache_dir_follows_the_environment(cache, monkeypatch, tmp_path):
    assert build.cache_dir() == cache
    monkeypatch.delenv("IFPC_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert build.cache_dir() == tmp_path / "xdg" / "ifpc"


def test_content_key_covers_names_bytes_and_flags(tmp_path):
    a = tmp_path / "a.c"
    a.write_text("int f(void) { return 1; }\n")
    key = build.content_key([a], compiler=build.compiler(), flags=["-O2"])
    assert len(key) == 24 and key == build.content_key([a], compiler=build.compiler(), flags=["-O2"])
    assert key != build.content_key([a], compiler=build.compiler(), flags=["-O1"])
    b = tmp_path / "b.c"
    b.write_text(a.read_text())
    assert key != build.content_key([b], compiler=build.compiler(), flags=["-O2"])   # the name counts
    a.write_text("int f(void) { return 2; }\n")
    assert key != build.content_key([a], compiler=build.compiler(), flags=["-O2"])


def test_cached_builds_once_and_publishes_whole_entries(cache):
    calls = []

    def make(tmp):
        calls.append(tmp)
        (tmp / "out.txt").write_text("done")

    entry = build.cached("thing-123", make)
    assert entry == cache / "thing-123" and (entry / "out.txt").read_text() == "done"
    assert build.cached("thing-123", make) == entry and len(calls) == 1

    def broken(tmp):
        (tmp / "half").write_text("")
        raise BuildError("no")

    with pytest.raises(BuildError):
        build.cached("firmware/other-456", broken)
    assert not (cache / "firmware" / "other-456").exists()
    assert list((cache / "firmware").iterdir()) == []     # the temporary directory is gone too


def test_build_error_names_the_file_and_the_error(cache, tmp_path):
    src = tmp_path / "bad.c"
    src.write_text("int f(void) { return undeclared; }\n")
    with pytest.raises(BuildError) as exc:
        build.build_shared([src], [], "bad", "k1")
    first = str(exc.value).splitlines()[0]
    assert "bad.c" in first and "undeclared" in first, first
    assert not (cache / "bad-k1").exists()


def test_load_reads_the_typed_manifest():
    folder = REPO / "generated" / "hrp2_sagittal"
    m = load(folder)
    assert isinstance(m.manifest, Manifest) and m.manifest == Manifest.load(folder)
    r = m.manifest.robot
    assert (m.name, m.nj, m.nt, m.real) == (r.name, r.nj, r.nt, "double")
    assert m.extremity_names == [e.name for e in r.extremities]
    assert m.library_path.parent.name == f"{r.name}-{build.folder_hash(folder)}"
    theta = np.zeros(m.nj)
    terms = m.terms(theta, theta)
    assert [f.name for f in m.manifest.terms_fields] == list(terms)
    np.testing.assert_allclose(terms["com"], m.com(theta), rtol=0, atol=1e-12)
    with pytest.raises(TypeError, match="2 inputs"):
        m.call("vc2", theta)


def test_load_of_a_folder_without_manifest(tmp_path):
    with pytest.raises(FileNotFoundError, match="MANIFEST.json"):
        load(tmp_path)
