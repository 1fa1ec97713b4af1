"""The C controller built for a processor: the processor-in-the-loop program (``fmu/c/pil``) for the host, aarch64
Linux and the Cortex-M7, with its sizes. Standard library only, as :mod:`fmu.build`.

:func:`build_target` compiles ``fmu/c/pil/target.c`` with the MPC of ``fmu/c/mpc`` (its QP the committed one or
one generated for a scenario's structure) into a program that answers the master's frames on a byte stream
(``fmu/c/pil/pil.h``); :func:`target_command` is how to run it (natively, under qemu-aarch64, or under
qemu-system-arm); :func:`sizes` measures what it takes: flash (text and read-only data), RAM (data and bss) and
each function's stack frame (``-fstack-usage``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from sprayer_cosim.analysis.files import atomic_path
from sprayer_cosim.fmu import _cache_dir
from sprayer_cosim.fmu.build import generate_config_h, instantiation_token
from sprayer_cosim.fmu.spec import C_DIR, BuildError, controller_spec

PIL_DIR = C_DIR / "pil"
#: the MPC's own sources, compiled into every target
MPC_SOURCES = ("mpc/settings.c", "mpc/mpc.c", "mpc/linalg.c", "mpc/ipm.c", "mpc/qpas.c", "mpc/mpc_qp.c")
WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
#: the same rounding everywhere: no fused multiply-add (aarch64 and the M7 have one; x86-64's gcc does not use it)
SAME_ROUNDING = ["-ffp-contract=off"]


#: a bare Cortex-M: Thumb, the FPU's registers for arguments, unused sections dropped, no clock and no stdio
BARE = (
    "-O2",
    "-mthumb",
    "-mfloat-abi=hard",
    "-ffunction-sections",
    "-fdata-sections",
    "-DMPC_NO_CLOCK",
    "-DMPC_NO_STDIO",
)
#: the single-precision build (fmu/c/mpc/mpc_real.h)
SINGLE = ("-DMPC_FLOAT", "-fsingle-precision-constant")


@dataclasses.dataclass(frozen=True)
class Target:
    """One processor: its compiler, flags, port and the command that runs the program on it."""

    name: str
    description: str
    cc: str
    flags: tuple[str, ...]
    port: tuple[str, ...]  # C files under fmu/c/pil beyond target.c
    runner: tuple[str, ...]  # the program's command before its path (empty: run it directly)
    suffix: str = ""  # after the runner's program path (qemu-system-arm's options)
    counts_instructions: bool = False
    size_tool: str = "size"
    #: a board of this processor and its clock, for the budget (a step's worst case as a share of Ts)
    board: tuple[str, float] | None = None

    def missing(self) -> list[str]:
        """The tools this target needs that this machine lacks."""
        tools = [self.cc, *self.runner[:1]]
        return [t for t in tools if shutil.which(t) is None]


TARGETS = {
    "host": Target("host", "this machine (x86-64 Linux)", "gcc", ("-O2",), ("port_posix.c",), ()),
    "aarch64": Target(
        "aarch64",
        "aarch64 Linux (a Raspberry Pi class board), under qemu-aarch64",
        "aarch64-linux-gnu-gcc",
        ("-O2", "-static"),
        ("port_posix.c",),
        ("qemu-aarch64",),
        size_tool="aarch64-linux-gnu-size",
    ),
    "host-float": Target(
        "host-float",
        "this machine, the single-precision build",
        "gcc",
        ("-O2", *SINGLE),
        ("port_posix.c",),
        (),
    ),
    "cortex-m4f": Target(
        "cortex-m4f",
        "a Cortex-M4F with a single-precision FPU (mps2-an386), bare, the single-precision build, under "
        "qemu-system-arm",
        "arm-none-eabi-gcc",
        ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", *BARE, *SINGLE),
        ("port_cortexm.c",),
        ("qemu-system-arm",),
        counts_instructions=True,
        size_tool="arm-none-eabi-size",
        board=("an STM32F4 at 168 MHz", 168e6),
    ),
    "cortex-m7": Target(
        "cortex-m7",
        "a Cortex-M7 with a double-precision FPU (mps2-an500), bare, under qemu-system-arm",
        "arm-none-eabi-gcc",
        ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", *BARE),
        ("port_cortexm.c",),
        ("qemu-system-arm",),
        counts_instructions=True,
        size_tool="arm-none-eabi-size",
        board=("an STM32F7 at 216 MHz", 216e6),
    ),
}


def _key(target: Target, spec, qp_files: list[Path]) -> str:
    h = hashlib.sha256(repr((target, instantiation_token(spec))).encode())
    for path in [*sorted(PIL_DIR.iterdir()), *qp_files]:
        if path.is_file():
            h.update(path.name.encode())
            h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:24]


def build_target(name: str, qp_dir: str | Path | None = None) -> Path:
    """The PIL program for target ``name`` (cached by its sources' hash); a :class:`BuildError` names a missing
    cross compiler or a failed build."""
    target = TARGETS[name]
    missing = target.missing()
    if missing:
        raise BuildError(
            f"the {name} target needs {', '.join(missing)}: install Debian's "
            + {"aarch64": "gcc-aarch64-linux-gnu and qemu-user"}.get(
                name, "gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm" if "cortex" in name else "gcc"
            )
        )  # fmt: skip
    spec = controller_spec(qp_dir)
    sources = [C_DIR / s if s != "mpc/mpc_qp.c" or qp_dir is None else Path(qp_dir) / "mpc_qp.c" for s in MPC_SOURCES]
    header = C_DIR / "mpc" / "mpc_qp.h" if qp_dir is None else Path(qp_dir) / "mpc_qp.h"
    folder = _cache_dir() / "targets" / f"{name}-{_key(target, spec, [*sources, header])}"
    program = folder / "pil.elf"
    if program.exists():
        return program
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "config.h").write_text(generate_config_h(instantiation_token(spec), spec))
        # every source in one folder, as the FMU build does: a quoted include looks in its own file's folder
        # first, so mpc.h next to the committed mpc_qp.h would otherwise find that one before the generated one
        for source in [*sources, header, *(C_DIR / "mpc").glob("*.h"), *PIL_DIR.glob("*.[ch]")]:
            if not (work / source.name).exists():
                shutil.copy2(source, work / source.name)
        files = [work / s.name for s in [*sources, PIL_DIR / "target.c", *(PIL_DIR / p for p in target.port)]]
        cmd = [target.cc, *WARNINGS, *SAME_ROUNDING, *target.flags, f"-I{work}"]
        cmd += ["-fstack-usage", *map(str, files), "-o", str(work / "pil.elf")]
        if name.startswith("cortex-m"):
            cmd += [f"-T{PIL_DIR / 'cortexm.ld'}", "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs"]
            cmd += ["-Wl,--gc-sections"]
        cmd += ["-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=work)
        if proc.returncode != 0:
            said = (proc.stderr.strip().splitlines() or ["no message"])[0]
            raise BuildError(f"building the {name} controller failed: {said}\n{' '.join(cmd)}\n{proc.stderr}")
        with atomic_path(folder / "stack.txt") as out:
            out.write_text("".join(p.read_text() for p in sorted(work.glob("*.su"))))
        with atomic_path(program) as out:
            shutil.copy2(work / "pil.elf", out)
    return program


def target_command(name: str, program: Path) -> list[str]:
    """How to run ``program`` on target ``name``: its frames on the command's standard input and output."""
    if name.startswith("cortex-m"):  # the stream on the semihosting console: qemu's standard input and output
        board, cpu = ("mps2-an500", "cortex-m7") if name == "cortex-m7" else ("mps2-an386", "cortex-m4")
        return [
            *("qemu-system-arm", "-M", board, "-cpu", cpu, "-display", "none", "-monitor", "none"),
            *("-serial", "none", "-icount", "shift=0", "-semihosting", "-kernel", str(program)),
        ]
    return [*TARGETS[name].runner, str(program)]


def sizes(name: str, program: Path) -> dict[str, int]:
    """What the program takes: ``text`` (code and read-only data: flash), ``data`` and ``bss`` (RAM), and the
    largest stack frame of a function (``-fstack-usage``, bytes)."""
    tool = TARGETS[name].size_tool
    proc = subprocess.run([tool, str(program)], capture_output=True, text=True, check=True)
    text, data, bss = (int(v) for v in proc.stdout.splitlines()[1].split()[:3])
    frames = [int(m.group(1)) for m in re.finditer(r"\t(\d+)\t", (program.parent / "stack.txt").read_text())]
    return {"text": text, "data": data, "bss": bss, "largest_frame": max(frames, default=0)}
