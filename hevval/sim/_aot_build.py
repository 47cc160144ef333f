"""``python -m hevval.sim._aot_build OUTDIR NAME``: compile the step loop with numba.pycc.

Run by :func:`hevval.sim.aot.build` in a subprocess, so that a missing
compiler or a numba without pycc costs the caller an error message, not its
process.  The signature is the one :func:`hevval.sim.simulate._run_compiled`
calls: the parameter vector, the tables of :class:`hevval.sim.simulate.SimSetup`
(C-contiguous float64; the 2-D ones are the maps), the three per-step cycle
arrays, the step count and decimation, the record and the accumulators.
"""

from __future__ import annotations

import contextlib
import sys
import warnings

from hevval.sim.spec import loop_signature


def signature() -> str:
    """The loop's compiled signature: the JIT's own (:func:`hevval.sim.spec.loop_signature`)."""
    return loop_signature()


def host_cpu() -> str:
    """The CPU the JIT would compile for (the module is built per machine, like numba's cache)."""
    from llvmlite import binding

    return binding.get_host_cpu_name()


@contextlib.contextmanager
def loop_flags():
    """Compile with the loop's own flags (``fastmath``, ``error_model="numpy"``), as the JIT does.

    pycc has no setting for them: ``ModuleCompiler._cull_exports`` compiles every export with a
    default ``Flags()``.  So, for the one ``cc.compile()`` of this build subprocess, the name it
    looks up is a subclass that starts from the loop's flags, and it is restored afterwards.
    (The reference counting is pycc's documented ``CC.use_nrt``.)  Compiling an entry that
    calls the JIT dispatcher instead needs no such hook, but the module it makes ran HWFET in
    33.5-35.1 ms of CPU against 27.1-27.7 ms for the loop compiled here (2026-12-23), so it is
    not used.  ``tests/test_sim_aot.py`` fails if the flags do not reach the module (its
    accumulators then differ from the JIT's)."""
    import numba.pycc.compiler as pycc_compiler
    from numba.core import cpu

    default = pycc_compiler.Flags

    class LoopFlags(default):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.fastmath = cpu.FastMathOptions(True)
            self.error_model = "numpy"

    pycc_compiler.Flags = LoopFlags
    try:
        yield
    finally:
        pycc_compiler.Flags = default


def main(outdir: str, name: str) -> int:
    warnings.simplefilter("ignore")  # pycc's pending-deprecation notice is not the caller's business
    from numba.pycc import CC

    from hevval.sim import loop

    cc = CC(name)
    cc.output_dir = outdir
    cc.verbose = False
    cc.target_cpu = host_cpu()
    cc.use_nrt = False  # the loop allocates nothing; pycc's documented switch, as the JIT's ``_nrt=False``
    cc.export("run_loop", signature())(loop.run_loop.py_func)
    with loop_flags():
        cc.compile()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
