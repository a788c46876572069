"""Regenerating the committed folders gives byte-identical files (symforce-style), and --check reports a diff."""

from __future__ import annotations

import shutil

import pytest
from bundled import ROBOTS

from ifpc.cli import main
from ifpc.derive.codegen import diff_folder
from ifpc.derive.pipeline import derive


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_committed_folder_is_up_to_date(name, repo):
    files = derive(ROBOTS[name], out=repo / "generated" / name).files
    diff = diff_folder(files, repo / "generated" / name)
    assert not diff, "generated/ is stale; run `ifpc derive robots/...`:\n" + "\n".join(diff[:60])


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
