"""The narrowed floating-point path that ``./l2f test`` reruns the in-process fleet tier on.

numpy's dispatch is limited to the x86-64-v2 baseline and OpenBLAS to its Sandybridge
kernels (AVX, no FMA) on one thread: below what any current x86-64 CPU selects by default
(AVX2 + FMA, or AVX-512), so the rerun always takes another rounding path than the first
run. A fleet verdict that holds on both paths is a property of the method, not of one
CPU's last bits (``benchmarks/bench_arithmetic_paths.py`` measures how often single
seeds flip).
"""

NARROWED_ENV = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Sandybridge",
    "OPENBLAS_NUM_THREADS": "1",
}
