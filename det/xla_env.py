"""XLA settings of every uam-det process (the CLI, the tests, the benchmarks), made before JAX
starts: XLA reads its flags once."""
from __future__ import annotations

import os

FLAGS = {
    # two host devices use both cores of the 2-core machine (DESIGN.md 10)
    "xla_force_host_platform_device_count": "2",
    # no YNNPACK library fusions: XLA handed it the step's two longest multiply-and-sum
    # reductions (the controller's gains times the state, the drivetrain groups' inertias) and
    # its calls cost more than XLA's own loops: the kernel ran 11-14 % faster without them
    # (256 slots x 2 devices, alternating processes, 2026-12-17), with the same bits
    "xla_cpu_experimental_ynn_fusion_type": "",
}


def set_xla_flags() -> None:
    """Add FLAGS to the environment's XLA_FLAGS; a flag the user set already is kept as set."""
    flags = os.environ.get("XLA_FLAGS", "")
    extra = [f"--{name}={value}" for name, value in FLAGS.items() if name not in flags]
    os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()
