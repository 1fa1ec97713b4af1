"""The bare targets' refusal text (fmu/c/mpc/mpc.c, ``mpc_why_plain``, built with ``MPC_NO_STDIO``): newlib's
snprintf of a double wants a heap, so the Cortex-M builds format %d, %c, %s and %g themselves. The oracle is
C's own printf, through Python's ``%`` (the same conversions, correctly rounded)."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayer_cosim.fmu.spec import C_DIR

SHIM = r"""
#include "mpc.h"
void shim_g(char *out, int size, double x) { mpc_why_plain(out, size, "%g", x); }
void shim_d(char *out, int size, int d) { mpc_why_plain(out, size, "%d", d); }
void shim_mixed(char *out, int size, int d, double x) {
    mpc_why_plain(out, size, "axis %c has %d terms (%s), got %g; 100%", 'y', d, "cos", x);
}
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if not shutil.which("gcc"):
        pytest.skip("gcc not installed")
    tmp = tmp_path_factory.mktemp("why")
    (tmp / "shim.c").write_text(SHIM)
    mpc = C_DIR / "mpc"
    sources = [mpc / f for f in ("mpc.c", "linalg.c", "ipm.c", "qpas.c", "mpc_qp.c")]
    cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", "-DMPC_NO_STDIO"]
    cmd += ["-DMPC_NO_CLOCK", "-ffp-contract=off", f"-I{mpc}", str(tmp / "shim.c"), *map(str, sources)]
    subprocess.run([*cmd, "-o", str(tmp / "libwhy.so"), "-lm"], check=True)
    so = ctypes.CDLL(str(tmp / "libwhy.so"))
    so.shim_g.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_double]
    so.shim_d.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int]
    so.shim_mixed.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int, ctypes.c_double]
    return so


def _said(fn, *args, size: int = 200) -> str:
    out = ctypes.create_string_buffer(size)
    fn(out, size, *args)
    return out.value.decode()


EDGES = [0.0, -0.0, 1.0, 0.5, 1e-4, 9.99999e-5, 999999.0, 999999.5, 9999995.0, 1234565.0, 0.1, 1e4, 1e6,
         123456.5, 2.5e-7, 1e300, 5e-324, -3.25, math.inf, -math.inf]  # fmt: skip


@pytest.mark.c
@pytest.mark.parametrize("x", EDGES)
def test_g_formats_the_edges_as_printf(lib, x):
    assert _said(lib.shim_g, x) == "%g" % x  # noqa: UP031 (printf's own conversion is the oracle)


@pytest.mark.c
@settings(max_examples=400, deadline=None)
@given(x=st.floats(allow_nan=False) | st.floats(-1e7, 1e7) | st.integers(-(10**7), 10**7).map(lambda i: i / 8))
def test_g_formats_any_double_as_printf(lib, x):
    assert _said(lib.shim_g, x) == "%g" % x  # noqa: UP031 (printf's own conversion is the oracle)


@pytest.mark.c
@settings(max_examples=200, deadline=None)
@given(d=st.integers(-(2**31), 2**31 - 1))
def test_d_formats_any_int_as_printf(lib, d):
    assert _said(lib.shim_d, d) == "%d" % d  # noqa: UP031


@pytest.mark.c
def test_a_sentence_with_every_conversion_and_nan_and_a_short_buffer(lib):
    assert _said(lib.shim_mixed, 5, 0.25) == "axis y has 5 terms (cos), got 0.25; 100%"
    assert _said(lib.shim_g, math.nan) == "nan"
    assert _said(lib.shim_mixed, -7, 1e-9, size=12) == "axis y has "  # cut, never past the buffer
