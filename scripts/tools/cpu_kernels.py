"""Which CPU kernels torch, NumPy and OpenBLAS run here, and how to force other ones on the same machine.

A student's laptop and a fork's CI run other kernels than the machine the course was built on: AVX2 where
this one has AVX-512, and on aarch64 NEON. The same code then rounds differently in the last bits, so a test
or a stored notebook output that holds on one CPU can fail on another. The settings below make this machine
run the kernels another CPU would pick, so a developer sees what that CPU would show (``.ci/run`` runs the
numerics-sensitive tests and the live-training notebooks under each).

    python scripts/tools/cpu_kernels.py                 # what runs here now
    python scripts/tools/cpu_kernels.py --env avx2      # the shell exports that force a setting
    python scripts/tools/cpu_kernels.py --expect avx2   # exit 1 unless the forced kernels took effect

Each variable is read when its library loads, so the exports must come before Python starts:
  ATEN_CPU_CAPABILITY      torch's own vectorised kernels (``torch.backends.cpu.get_cpu_capability()``)
  MKL_ENABLE_INSTRUCTIONS  torch's BLAS (MKL inside the x86 CPU wheel)
  ONEDNN_MAX_CPU_ISA       torch's convolutions (oneDNN)
  NPY_DISABLE_CPU_FEATURES NumPy's dispatched loops (its build targets above the baseline)
  OPENBLAS_CORETYPE        NumPy's and SciPy's OpenBLAS (threadpoolctl names the kernel it picked)
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys

# name -> (environment, what torch and OpenBLAS must then report)
SETTINGS: dict[str, dict] = {
    "native": {"env": {}, "torch": None, "openblas": None},
    # What an AVX2 laptop without AVX-512 (most AMD Zen 1-3, Intel client CPUs) gets.
    "avx2": {"env": {"ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2",
                     "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Haswell"},
             "torch": "AVX2", "openblas": "Haswell"},
    # No vector extension past SSE4.2: the scalar end of what x86-64 runs (old CPUs, some emulators).
    "sse42": {"env": {"ATEN_CPU_CAPABILITY": "default", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2", "ONEDNN_MAX_CPU_ISA": "SSE41",
                      "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Nehalem"},
              "torch": "DEFAULT", "openblas": "Nehalem"},
}


def describe() -> dict:
    """The kernels this process runs: torch's capability, NumPy's enabled dispatch targets, each BLAS's kernel."""
    import numpy as np
    import scipy.linalg  # noqa: F401  (loads SciPy's own OpenBLAS, so threadpoolctl sees it)
    import threadpoolctl
    import torch
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    blas = sorted({f"{i['prefix']}:{i.get('architecture')}" for i in threadpoolctl.threadpool_info()
                   if i.get("user_api") == "blas"})
    return {"machine": __import__("platform").machine(), "torch": torch.backends.cpu.get_cpu_capability(),
            "numpy_targets": [t for t in __cpu_dispatch__ if __cpu_features__.get(t, False)],
            "blas": blas, "numpy": np.__version__, "torch_version": torch.__version__}


def check(name: str, found: dict) -> list[str]:
    """What did not take effect of setting ``name`` (empty: all of it did)."""
    want, problems = SETTINGS[name], []
    if want["torch"] and found["torch"] != want["torch"]:
        problems.append(f"torch runs {found['torch']}, not {want['torch']} (ATEN_CPU_CAPABILITY)")
    disabled = set(want["env"].get("NPY_DISABLE_CPU_FEATURES", "").split())
    if disabled & set(found["numpy_targets"]):
        problems.append(f"NumPy still dispatches {sorted(disabled & set(found['numpy_targets']))} (NPY_DISABLE_CPU_FEATURES)")
    if want["openblas"]:
        other = [b for b in found["blas"] if b.split(":")[0].endswith("openblas") and not b.endswith(":" + want["openblas"])]
        if other:
            problems.append(f"OpenBLAS kernels {other}, not {want['openblas']} (OPENBLAS_CORETYPE)")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--env", choices=sorted(SETTINGS), help="print the exports that force this setting")
    g.add_argument("--expect", choices=sorted(SETTINGS), help="exit 1 unless this setting is what runs")
    args = ap.parse_args(argv)
    if args.env:
        print("\n".join(f"export {k}={shlex.quote(v)}" for k, v in SETTINGS[args.env]["env"].items()))
        return 0
    found = describe()
    print(json.dumps(found))
    if args.expect:
        problems = check(args.expect, found)
        for p in problems:
            print(f"kernels {args.expect!r} did not take effect: {p}", file=sys.stderr)
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
