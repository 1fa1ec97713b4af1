"""Both FMUs, both FMI versions, under random call sequences in C with AddressSanitizer and UBSan.

    python benchmarks/fuzz.py [--sequences 100000] [--seed 1]

For SprayerRobot.fmu and SprayerMPC.fmu, FMI 2.0 and 3.0: the FMU's sources (as ``pip install`` writes
them) and tests/fmu/c/fuzz.c (its FMI 2.0 or 3.0 adapter, -DFUZZ_FMI) is compiled with ``-fsanitize=address,undefined
-fno-sanitize-recover=all`` and linked statically; the driver runs the sequences (tests/fmu/c/fuzz.h: calls
in any order and state, NaN, infinite, huge, zero and negative values and steps, wrong communication
points, unknown references, value arrays of the wrong length, truncated and corrupted serialized states)
and prints how many sequences and calls it made and how many the FMU refused. Any sanitizer report, a
status the standard does not have, or an accepted call that must be refused fails the run. The test
suite runs it with a few thousand sequences (tests/fmu/test_fmu_fuzz.py).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


def _specs():
    from sprayer_cosim.fmu.build import PLANT, controller_spec

    return {"SprayerRobot": PLANT, "SprayerMPC": controller_spec()}


def build(spec, version: int, folder: Path) -> tuple[Path, str]:
    """Compile the fuzz driver against ``spec``'s sources with the sanitizers; return it and the FMU's token."""
    from sprayer_cosim.fmu.build import C_DIR, write_sources

    src = folder / f"{spec.identifier}-{version}"
    token = write_sources(src, version, spec)
    params = [v.vr for v in spec.parameters][:12]
    interface = [
        f"-DFUZZ_INPUTS={','.join(str(v.vr) for v in spec.inputs)}",
        f"-DFUZZ_OUTPUTS={','.join(str(v.vr) for v in spec.outputs)}",
        f"-DFUZZ_PARAMS={','.join(map(str, params))}",
        "-DFUZZ_TS=0.1",
    ]
    prefix = [f"-DFMI2_FUNCTION_PREFIX={spec.identifier}_"] if version == 2 else [f"-DFUZZ_PREFIX={spec.identifier}_"]
    exe = folder / f"fuzz-{spec.identifier}-{version}"
    files = [str(src / f) for f in spec.source_files(version)]
    cmd = ["gcc", "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", *SANITIZE, *spec.cflags, *prefix]
    cmd += [f"-DFUZZ_FMI={version}"]
    cmd += [*interface, f"-I{src}", f"-I{C_DIR / f'fmi{version}'}", *files]
    cmd += [str(ROOT / "tests" / "fmu" / "c" / "fuzz.c"), "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe, token


def run(exe: Path, token: str, sequences: int, seed: int) -> dict:
    """Run ``sequences`` sequences; return the counts, or raise with what the driver or a sanitizer said."""
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    proc = subprocess.run([str(exe), token, str(sequences), str(seed)], capture_output=True, text=True, env=env)
    found = re.search(r"(\d+) sequences, (\d+) calls, (\d+) refused", proc.stdout)
    if proc.returncode != 0 or not found or "runtime error" in proc.stderr:
        raise RuntimeError(f"{exe.name} failed (exit {proc.returncode}):\n{proc.stdout[-2000:]}{proc.stderr[-4000:]}")
    return dict(zip(("sequences", "calls", "refused"), map(int, found.groups()), strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=100_000, help="per FMU and FMI version")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name, spec in _specs().items():
            for version in (2, 3):
                exe, token = build(spec, version, Path(tmp))
                t0 = time.perf_counter()
                counts = run(exe, token, args.sequences, args.seed)
                wall = time.perf_counter() - t0
                print(
                    f"{name} FMI {version}.0: {counts['sequences']} sequences, {counts['calls']} calls, "
                    f"{counts['refused']} refused; no sanitizer report ({wall:.1f} s)"
                )


if __name__ == "__main__":
    main()
