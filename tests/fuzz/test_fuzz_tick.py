"""The C runtime under libFuzzer: tests/fuzz/fuzz_tick.c (ASan + UBSan) on each bundled folder, for a bounded time.

IFPC_FUZZ_SECONDS (default 20) is the fuzzing time per folder; CI sets 60. The fuzzer runs
over a copy of the committed corpus (tests/fuzz/corpus/<folder>, written by make_seeds.py), so the committed files
are never modified; a crash fails the test with the path of the crash input and the tail of the sanitizer output.
Skipped only if clang cannot build and run a libFuzzer target here.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import make_seeds  # tests/fuzz, on sys.path as this file's folder
import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
RUNTIME = ROOT / "runtime" / "c"
HARNESS = HERE / "fuzz_tick.c"
MODELS = make_seeds.FOLDERS
SECONDS = int(float(os.environ.get("IFPC_FUZZ_SECONDS", "20")))
# keep in sync with scripts/fuzz.sh
SAN = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
CFLAGS = ["-std=c99", "-g", "-O1", *SAN]
WARN = ["-Wall", "-Wextra", "-Werror", "-pedantic"]
FUZZ_ARGS = ["-timeout=10", "-rss_limit_mb=2048", "-max_len=8192", "-print_final_stats=1"]
ENV = dict(os.environ, UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1", ASAN_OPTIONS="detect_leaks=1")
ENV.pop("IFPC_FUZZ_TRACE", None)
CLANG = shutil.which("clang") or shutil.which("clang-14")


def run(cmd, env=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, errors="replace", env=env or ENV, **kw)


def model_flags(model: str) -> list[str]:
    return [f"-DIFPC_PREFIX={model}", f"-DIFPC_PREFIX_UC={model.upper()}",
            f"-I{ROOT / 'generated' / model / 'include'}", f"-I{RUNTIME}"]


@pytest.fixture(scope="module")
def libfuzzer(tmp_path_factory) -> Path:
    """A build folder, once clang is known to build and run a libFuzzer target with ASan and UBSan."""
    if not CLANG:
        pytest.skip("no clang: libFuzzer needs clang (-fsanitize=fuzzer)")
    d = tmp_path_factory.mktemp("fuzz_build")
    src = d / "probe.c"
    src.write_text("#include <stddef.h>\n#include <stdint.h>\n"
                   "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\n"
                   "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
    res = run([CLANG, *CFLAGS, "-fsanitize=fuzzer", src, "-o", d / "probe"])
    if res.returncode != 0:
        pytest.skip(f"{CLANG} cannot build a libFuzzer target (-fsanitize=fuzzer,address,undefined): "
                    f"{(res.stderr.strip().splitlines() or [''])[-1]}")
    res = run([d / "probe", "-runs=1"], timeout=120)
    if res.returncode != 0:
        pytest.skip(f"a libFuzzer target built by {CLANG} does not run here: {res.stderr.strip()[-300:]}")
    return d


_objects: dict[str, list[Path]] = {}


def build(d: Path, model: str, *defines: str) -> Path:
    """fuzz_tick.c against one generated folder, with extra -D defines; the runtime and terms objects are shared."""
    if model not in _objects:
        objs = []
        terms = ROOT / "generated" / model / "src" / f"{model}_terms.c"
        for src in (RUNTIME / "ifpc.c", RUNTIME / "ifpc_linalg.c", terms):
            obj = d / f"{model}.{src.stem}.o"
            res = run([CLANG, *CFLAGS, "-fsanitize=fuzzer-no-link", *model_flags(model), "-c", src, "-o", obj])
            assert res.returncode == 0, res.stderr
            objs.append(obj)
        _objects[model] = objs
    exe = d / ("fuzz_" + model + "".join("_" + re.sub(r"\W", "", x) for x in defines))
    if not exe.exists():
        res = run([CLANG, *WARN, *CFLAGS, "-fsanitize=fuzzer", *model_flags(model), *[f"-D{x}" for x in defines],
                   HARNESS, *_objects[model], "-lm", "-o", exe])
        assert res.returncode == 0, res.stderr
    return exe


def tail(text: str, n: int = 60) -> str:
    """The last n lines of a libFuzzer log without its progress lines."""
    lines = [ln for ln in text.splitlines() if not re.match(r"#\d+\s+(NEW|REDUCE|pulse|RELOAD)\b", ln)]
    return "\n".join(lines[-n:])


def fuzz(exe: Path, work: Path, corpus: Path, seconds: int, *extra: str
         ) -> tuple[subprocess.CompletedProcess, list[Path]]:
    """libFuzzer for `seconds` over a copy of `corpus`; returns the run and the crash artifacts it wrote."""
    copy, art = work / "corpus", work / "artifacts"
    shutil.copytree(corpus, copy)
    art.mkdir()
    res = run([exe, f"-max_total_time={seconds}", *FUZZ_ARGS, f"-artifact_prefix={art}/", *extra, copy],
              timeout=seconds + 300)
    return res, sorted(art.iterdir())


def stats(log: str) -> str:
    done = re.findall(r"#(\d+)\s+DONE\s+cov: (\d+) ft: (\d+) corp: (\S+).*?exec/s: (\d+)", log)
    if not done:
        return "no DONE line"
    runs, cov, ft, corp, eps = done[-1]
    return f"{runs} runs, {eps} exec/s, cov {cov}, ft {ft}, corpus {corp}"


def test_seed_corpus_is_reproducible():
    """The committed seeds are exactly what make_seeds.py writes (run it after changing the input format)."""
    assert make_seeds.main(["--check"]) == 0, "run .venv/bin/python tests/fuzz/make_seeds.py"
    size = sum(p.stat().st_size for p in make_seeds.CORPUS.rglob("*") if p.is_file())
    assert size < 16384, f"the committed corpus is {size} bytes: keep it small"


TRACE = re.compile(r"^tick (\d+) phase (-?\d+) base_pose \d status (-?\d+) flags \d+(?: null \d)?$", re.M)


@pytest.mark.parametrize("model", MODELS)
def test_seeds_reach_their_statuses(model, libfuzzer):
    """Each seed reaches the statuses make_seeds.py says, tick by tick: valid ones >= 0 (single and double support),
    bad ones their error code. (Whether an input breaks an invariant is test_fuzz_tick's business.)"""
    exe = build(libfuzzer, model)
    double_ok = False
    for name, (data, expected) in make_seeds.SEEDS[model].items():
        path = make_seeds.CORPUS / model / name
        assert path.read_bytes() == data
        res = run([exe, path], env=dict(ENV, IFPC_FUZZ_TRACE="1"), timeout=120)
        runs = res.stderr.split("\ninit ")  # one trace per execution (libFuzzer may run a lone input twice)
        assert len(runs) > 1, f"{name}: no trace\n{tail(res.stderr)}"
        ticks = [(int(p), int(s)) for _, p, s in TRACE.findall(runs[1])]
        got = [s for _, s in ticks]
        assert len(got) == len(expected), f"{name}: {got} ticks, expected {expected}\n{tail(res.stderr)}"
        for status, want in zip(got, expected):
            code = make_seeds.STATUS[want]
            assert (status >= 0) if code is None else (status == code), f"{name}: statuses {got}, expected {expected}"
        double_ok |= any(p == 1 and s >= 0 for p, s in ticks)
    assert double_ok or make_seeds.load_model(model).foot < 0, "no seed reaches double support"


@pytest.mark.parametrize("model", MODELS)
def test_fuzz_tick(model, libfuzzer, tmp_path):
    """IFPC_FUZZ_SECONDS of libFuzzer without an invariant violation or a sanitizer report."""
    exe = build(libfuzzer, model)
    res, crashes = fuzz(exe, tmp_path, make_seeds.CORPUS / model, SECONDS)
    print(f"{model}: {stats(res.stderr)}")
    if res.returncode != 0 or crashes:
        inputs = "\n".join(f"  {p}" for p in crashes) or "  (none written)"
        pytest.fail(f"libFuzzer failed on {model} (exit {res.returncode}); crash input:\n{inputs}\n"
                    f"reproduce: {exe} <input>   minimise: {exe} -minimize_crash=1 -runs=100000 <input>\n"
                    f"then copy the minimised input to tests/fuzz/corpus/{model}/ (README.md)\n"
                    f"--- libFuzzer / sanitizer output (tail) ---\n{tail(res.stderr)}", pytrace=False)


# Each FUZZ_SELFTEST variant breaks one check; the seed it runs on and the line the report must contain.
SELFTESTS = {
    1: ("ok_hold", "invariant violated: ifpc_tick returned an undocumented status"),
    2: ("ok_hold", "invariant violated: status >= 0 with out.tau[0] not finite"),
    3: ("bad_nan_theta", "invariant violated: status < 0 but ifpc_state_t changed (first byte",
        "in the memory before terms)"),
    4: ("ok_hold", "runtime error: signed integer overflow"),
    5: ("ok_hold", "AddressSanitizer: stack-buffer-overflow"),
}


@pytest.mark.parametrize("variant", sorted(SELFTESTS))
def test_invariants_can_fail(variant, libfuzzer, tmp_path):
    """With one check broken on purpose (-DFUZZ_SELFTEST), libFuzzer reports a crash from a seed that passes the
    real checks: the invariants (I1 status, I2 finite outputs, I3 state unchanged) and the sanitizers are live."""
    model = MODELS[0]
    seed, *markers = SELFTESTS[variant]
    corpus = tmp_path / "seed"
    corpus.mkdir()
    shutil.copy(make_seeds.CORPUS / model / seed, corpus / seed)
    res, crashes = fuzz(build(libfuzzer, model, f"FUZZ_SELFTEST={variant}"), tmp_path, corpus, 60)
    assert res.returncode != 0 and crashes, f"FUZZ_SELFTEST={variant} was not reported\n{tail(res.stderr)}"
    assert all(m in res.stderr for m in markers), tail(res.stderr)
    # and the unbroken harness passes the same seed
    ok = run([build(libfuzzer, model), corpus / seed], timeout=120)
    assert ok.returncode == 0, tail(ok.stderr)
