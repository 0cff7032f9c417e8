"""No call inside the compiled kernels passes more than 30 arguments (issue 20.2).

CPython compiles a call with more positional arguments than its stack guarantee (30) as
``f(*args)``: numba then builds a tuple of every argument (arrays are several words each) and
cannot inline the callee. KP + PI's step was called that way with 32 arguments, and the call
alone cost some 140 ns a step (smaexp/compiled/_loop_kppi.py, ``kppi_step``). Calls from
Python into a kernel (once a block) are not concerned."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
KERNELS = sorted([*(ROOT / "smaexp" / "compiled").glob("_loop_*.py"),
                  ROOT / "smaexp" / "plants" / "_wire_kernel.py",
                  ROOT / "smaexp" / "models" / "_kernels.py"])
#: CPython's STACK_USE_GUARANTEE (Python/compile.c): more and the call becomes f(*args)
MAX_ARGS = 30


def _jitted(fn: ast.FunctionDef) -> bool:
    for d in fn.decorator_list:
        call = d.func if isinstance(d, ast.Call) else d
        if isinstance(call, ast.Name) and call.id == "njit":
            return True
    return False


@pytest.mark.parametrize("path", KERNELS, ids=lambda p: p.name)
def test_no_call_in_a_kernel_takes_more_than_30_arguments(path):
    tree = ast.parse(path.read_text())
    kernels = [f for f in ast.walk(tree) if isinstance(f, ast.FunctionDef) and _jitted(f)]
    assert kernels, path
    too_many = []
    for fn in kernels:
        for node in ast.walk(fn):
            if isinstance(node, ast.Call):
                n = len(node.args) + 2 * len(node.keywords)
                if n > MAX_ARGS or any(isinstance(a, ast.Starred) for a in node.args):
                    too_many.append(f"{path.name}:{node.lineno} {ast.unparse(node.func)} ({n})")
    assert not too_many, too_many


def test_the_check_sees_a_call_of_32_arguments():
    src = "from numba import njit\n@njit\ndef f(a):\n    return g(" + ", ".join(["a"] * 32) + ")\n"
    tree = ast.parse(src)
    (fn,) = [f for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)]
    assert _jitted(fn)
    calls = [n for n in ast.walk(fn) if isinstance(n, ast.Call)]
    assert len(calls[0].args) == 32 > MAX_ARGS
