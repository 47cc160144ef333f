"""``python -m hevval.sim._aot_build OUTDIR NAME``: compile the step loop with numba.pycc.

Run by :func:`hevval.sim.aot.build` in a subprocess, so that a missing
compiler or a numba without pycc costs the caller an error message, not its
process.  The signature is the one :func:`hevval.sim.simulate._run_compiled`
calls: the parameter vector, the tables of :class:`hevval.sim.simulate.SimSetup`
(C-contiguous float64; the 2-D ones are the maps), the three per-step cycle
arrays, the step count and decimation, the record and the accumulators.
"""

from __future__ import annotations

import sys
import warnings

from hevval.sim.layout import TABLE_NDIM  # the tables' dimensions, in the loop's argument order


def signature() -> str:
    arr = {1: "f8[::1]", 2: "f8[:, ::1]"}
    args = ["f8[::1]"] + [arr[n] for n in TABLE_NDIM] + ["f8[::1]"] * 3 + ["i8", "i8", "f8[:, ::1]", "f8[::1]"]
    return "i8(" + ", ".join(args) + ")"


def host_cpu() -> str:
    """The CPU the JIT would compile for (the module is built per machine, like numba's cache)."""
    from llvmlite import binding

    return binding.get_host_cpu_name()


def _compile_like_the_jit() -> None:
    """pycc compiles with default flags; give it the loop's own (``fastmath``,
    ``error_model="numpy"``, no NRT), so that both compilations make the same code."""
    import numba.pycc.compiler as pycc_compiler
    from numba.core import cpu
    from numba.core.compiler import Flags

    class LoopFlags(Flags):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.fastmath = cpu.FastMathOptions(True)
            self.error_model = "numpy"

        def __setattr__(self, name, value):
            # the loop allocates nothing, so like the JIT (``_nrt=False``) it needs no
            # reference counting of the arrays it is given (pycc would switch it on)
            super().__setattr__(name, False if name == "nrt" else value)

    pycc_compiler.Flags = LoopFlags


def main(outdir: str, name: str) -> int:
    warnings.simplefilter("ignore")  # pycc's pending-deprecation notice is not the caller's business
    from numba.pycc import CC

    from hevval.sim import loop

    _compile_like_the_jit()
    cc = CC(name)
    cc.output_dir = outdir
    cc.verbose = False
    cc.target_cpu = host_cpu()
    cc.export("run_loop", signature())(loop.run_loop.py_func)
    cc.compile()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
