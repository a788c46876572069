"""Regenerating the committed folders gives byte-identical files (symforce-style), and --check reports a diff."""

from __future__ import annotations

import shutil

import pytest
from bundled import FOLDERS, ROBOTS, SECOND

from ifpc.cli import main
from ifpc.derive.codegen import diff_folder
from ifpc.derive.pipeline import derive, derive_all


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_committed_folder_is_up_to_date(name, repo):
    """Every committed folder, those rooted at the second foot (generated/<name>_second/) included."""
    files = derive(FOLDERS[name], out=repo / "generated" / name, support="second" if name in SECOND else "first").files
    diff = diff_folder(files, repo / "generated" / name)
    assert not diff, "generated/ is stale; run `ifpc derive robots/...`:\n" + "\n".join(diff[:60])


def test_every_committed_folder_is_a_derived_one(repo):
    """The bundled folder lists (tests/bundled.py FOLDERS) are what `ifpc derive` writes for the bundled
    configs: each config's folder and, with a second_foot, its _second folder, all committed."""
    dests = sorted(r.dest for cfg in ROBOTS.values() for r in derive_all(cfg))
    assert dests == sorted(repo / "generated" / name for name in FOLDERS)
    assert all((d / "MANIFEST.json").is_file() for d in dests)


def test_check_covers_both_folders(tmp_path, capsys):
    """`ifpc derive --check` of a config with second_foot compares both folders: a change in the second
    one alone fails."""
    cfg, dest = str(ROBOTS["alexander_rf"]), tmp_path / "alex"
    assert main(["derive", cfg, "--out", str(dest)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["alex", "alex_second"]
    assert main(["derive", cfg, "--out", str(dest), "--check"]) == 0
    out = capsys.readouterr().out
    assert f"{dest}: up to date" in out and f"{dest}_second: up to date" in out
    src = dest.with_name("alex_second") / "src" / "alexander_rf_second_d21.c"
    src.write_text(src.read_text().replace("return 0;", "return 1;"))
    assert main(["derive", cfg, "--out", str(dest), "--check"]) == 1
    captured = capsys.readouterr()
    assert "-    return 1;" in captured.out and f"{dest}_second is out of date" in captured.err
    assert f"{dest} is out of date" not in captured.err


def test_check_reports_diff_and_stale_files(tmp_path, repo, capsys):
    dest = tmp_path / "hrp2"
    shutil.copytree(repo / "generated" / "hrp2_sagittal", dest)
    cfg = str(ROBOTS["hrp2_sagittal"])
    # Copying moves the folder, so the manifest's relative config path differs: regenerate there first.
    assert main(["derive", cfg, "--out", str(dest)]) == 0
    assert main(["derive", cfg, "--out", str(dest), "--check"]) == 0
    src = dest / "src" / "hrp2_sagittal_d21.c"
    src.write_text(src.read_text().replace("return 0;", "return 1;"))
    (dest / "src" / "stale.c").write_text("int x;\n")
    capsys.readouterr()
    assert main(["derive", cfg, "--out", str(dest), "--check"]) == 1
    out = capsys.readouterr().out
    assert "-    return 1;" in out and "+    return 0;" in out
    assert "stale file" in out and "stale.c" in out


def test_derive_replaces_folder_atomically(tmp_path, repo):
    dest = tmp_path / "out"
    cfg = str(ROBOTS["hrp2_sagittal"])
    assert main(["derive", cfg, "--out", str(dest)]) == 0
    (dest / "src" / "leftover.c").write_text("int y;\n")
    assert main(["derive", cfg, "--out", str(dest)]) == 0
    assert not (dest / "src" / "leftover.c").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"], "no temporary folders left behind"


def test_failed_derive_keeps_previous_output(tmp_path, repo, capsys):
    dest = tmp_path / "out"
    cfg = tmp_path / "bad.toml"
    good = ROBOTS["hrp2_sagittal"].read_text().replace('model = "hrp2_sagittal.xml"', f'model = "{ROBOTS["hrp2_sagittal"].parent / "hrp2_sagittal.xml"}"')
    cfg.write_text(good)
    assert main(["derive", str(cfg), "--out", str(dest)]) == 0
    before = {p: p.read_bytes() for p in dest.rglob("*") if p.is_file()}
    cfg.write_text(good.replace('base_frame = "waist"', 'base_frame = "nope"'))
    assert main(["derive", str(cfg), "--out", str(dest)]) == 2
    after = {p: p.read_bytes() for p in dest.rglob("*") if p.is_file()}
    assert before == after
