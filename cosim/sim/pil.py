"""Processor-in-the-loop co-simulation (``[pil] target``): the C controller runs on an emulated processor and the
master exchanges measurements and duties with it over a byte stream.

The target program (``fmu/c/pil/target.c``, built by :func:`fmu.targets.build_target`) runs under its emulator
(qemu-aarch64, qemu-system-arm) as a child process; each control step the master writes a step frame (t and
the ten measured outputs) to its standard input and reads the duties from its standard output. Frames are
marked, counted and carry a CRC-32 (``fmu/c/pil/pil.h``); an answer that does not come within ``pil.timeout``
seconds, a bad frame or a target that died ends the run with one line that says which.
"""

from __future__ import annotations

import os
import select
import struct
import subprocess
import time
import zlib
from pathlib import Path

import numpy as np

from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.protocol import ControllerBase, Plan
from sprayer_cosim.cosim.errors import CosimError
from sprayer_cosim.cosim.sim.mpc_c import controller_parameters, generated_qp, plan_of
from sprayer_cosim.fmu.mpc_variables import MEASURED
from sprayer_cosim.fmu.targets import TARGETS

MARK = b"PL"


class PILError(CosimError):
    """The target did not answer as the protocol says: it hung, died, or sent a bad frame."""


def frame(kind: bytes, values) -> bytes:
    """One frame: the mark, its type, the count of doubles, the doubles and the CRC-32 (fmu/c/pil/pil.h)."""
    body = kind + struct.pack("<H", len(values)) + struct.pack(f"<{len(values)}d", *values)
    return MARK + body + struct.pack("<I", zlib.crc32(body))


class Target:
    """A target program running under its emulator, and the stream to it."""

    def __init__(self, name: str, command: list[str], timeout: float):
        self.name, self.timeout = name, timeout
        self.proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.command = command

    def _read(self, n: int, deadline: float, what: str) -> bytes:
        out = b""
        fd = self.proc.stdout.fileno()
        while len(out) < n:
            left = deadline - time.monotonic()
            ready = select.select([fd], [], [], max(left, 0.0))[0] if left > 0 else []
            if not ready:
                self.close()
                raise PILError(
                    f"the {self.name} target did not answer {what} within pil.timeout = {self.timeout:g} s "
                    f"({self.command[0]}); it hangs or is too slow"
                )
            chunk = os.read(fd, n - len(out))
            if not chunk:
                said = self.proc.stderr.read().decode(errors="replace").strip().splitlines()
                self.close()
                raise PILError(f"the {self.name} target stopped during {what}: {said[-1] if said else 'no message'}")
            out += chunk
        return out

    def ask(self, kind: bytes, values, what: str) -> tuple[bytes, np.ndarray]:
        """Send one frame and read the answer: its type and its doubles."""
        try:
            self.proc.stdin.write(frame(kind, values))
            self.proc.stdin.flush()
        except BrokenPipeError:
            self.close()
            raise PILError(f"the {self.name} target stopped before {what}") from None
        deadline = time.monotonic() + self.timeout
        head = self._read(5, deadline, what)
        if head[:2] != MARK:
            self.close()
            raise PILError(f"the {self.name} target answered {what} with no frame mark: {head!r}")
        (n,) = struct.unpack("<H", head[3:5])
        body = self._read(8 * n + 4, deadline, what)
        values, (crc,) = body[:-4], struct.unpack("<I", body[-4:])
        if zlib.crc32(head[2:5] + values) != crc:
            self.close()
            raise PILError(f"the {self.name} target's answer to {what} fails its CRC")
        return head[2:3], np.frombuffer(values, "<f8")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def target_program(config: MPCConfig, target: str) -> Path:
    """The PIL program of ``target`` for ``config``'s QP: the committed one, or one generated for its structure."""
    from sprayer_cosim.fmu.targets import build_target

    with generated_qp(config) as qp_dir:
        return build_target(target, qp_dir)


def _refusal(values: np.ndarray) -> str:
    return "".join(chr(int(c)) for c in values[1:])


class PILController(ControllerBase):
    """The C MPC on target ``target`` (``[pil] target``), in the master's zero-delay order.

    Each :meth:`solve` is one step frame and its answer; run.json gets the target, its workspace size and each
    step's cost in instructions where the target counts them (:attr:`instructions`).
    """

    def __init__(self, config: MPCConfig, params, mode: str, reference, target: str, timeout: float = 10.0):
        from sprayer_cosim.fmu.build import controller_spec
        from sprayer_cosim.fmu.targets import target_command

        self.name = f"LTVMPC-C@{target}"
        self.config, self.t, self.k = config, 0.0, 0
        self.instructions: list[float] = []
        self.iterations: list[int] = []
        self.handovers = 0  # QP solves the active set handed to the interior point (fmu/c/mpc/qpas.c)
        self.seconds: list[float] = []  # each step's time by the target's own clock, where it has one
        self.qp_seconds: list[float] = []  # its last QP's solve alone, timed again (where the target has a clock)
        self.stack: float = -1.0
        self.program = target_program(config, target)
        spec = controller_spec()  # the value array's layout is the same for every QP
        values = {v.name: v.start for v in spec.variables}
        values |= controller_parameters(config, params, mode, reference)
        self.target = Target(target, target_command(target, self.program), timeout)
        kind, answer = self.target.ask(b"I", [values[v.name] for v in spec.variables], "the settings")
        if kind != b"A":
            self.target.close()
            raise PILError(f"the {target} target refused the settings: {_refusal(answer)}")
        self.workspace_bytes = int(answer[0])

    def calibrate(self, n: int) -> float:
        """What the target's counter counts over a loop of exactly 2 n instructions (-1: it counts none)."""
        kind, out = self.target.ask(b"C", [float(n)], "the calibration")
        return float(out[0])

    def solve(self, meas, ref=None) -> Plan:
        t0 = time.perf_counter()
        kind, out = self.target.ask(b"S", [self.k * self.config.Ts, *(meas[n] for n in MEASURED)], f"step {self.k}")
        if kind != b"U":
            raise PILError(f"the {self.target.name} target refused step {self.k}: {_refusal(out)}")
        self.k += 1
        self.iterations.append(int(out[3]))
        self.handovers += int(out[7])
        if out[5] >= 0:
            self.instructions.append(float(out[5]))
        if out[8] >= 0:
            self.seconds.append(float(out[8]))
        if out[9] >= 0:
            self.qp_seconds.append(float(out[9]))
        self.stack = max(self.stack, float(out[6]))
        return plan_of(out, self.config.P, t0)

    def report(self) -> dict:
        """What run.json says of the target: its name, program, workspace, stack and the steps' instructions."""
        keys = ("median", "p95", "max", "per_iteration_median")
        counted: dict = {f"instructions_{k}": None for k in keys} | {"iterations_max": None}
        if self.instructions:
            ins, its = np.array(self.instructions), np.array(self.iterations)
            iterated = its > 0  # a step whose QP its starting set answered has no cost per iteration
            per = np.median(ins[iterated] / its[iterated]) if iterated.any() else None
            figures = (np.median(ins), np.percentile(ins, 95), ins.max(), per)
            counted = {f"instructions_{k}": None if v is None else float(v) for k, v in zip(keys, figures, strict=True)}
            counted["iterations_max"] = int(its.max())
        board = TARGETS[self.target.name].board
        if board and counted["instructions_max"] is not None:  # the worst step on a board, one instruction a cycle
            counted["budget"] = {
                "board": board[0],
                "clock_hz": board[1],
                "worst_share_of_Ts": counted["instructions_max"] / board[1] / self.config.Ts,
            }
        timed = {"step_seconds_median": None, "step_seconds_p95": None, "qp_seconds_median": None}
        if self.qp_seconds:
            timed["qp_seconds_median"] = float(np.median(self.qp_seconds))
        if self.seconds:
            secs = np.array(self.seconds)
            timed |= {"step_seconds_median": float(np.median(secs)), "step_seconds_p95": float(np.percentile(secs, 95))}
        return {
            "target": self.target.name,
            "program": str(self.program),
            "workspace_bytes": self.workspace_bytes,
            "stack_high_water_bytes": self.stack if self.stack >= 0 else None,
            **counted,
            "interior_point_handovers": self.handovers,
            **timed,
        }

    def close(self) -> None:
        self.target.close()
