"""Test-wide settings: strict dtype promotion (a silent float64 upcast or a broadcast between
the branch and rotor axes fails loudly), JAX's persistent compilation cache and the design cache."""
import os

from det.xla_env import set_xla_flags

set_xla_flags()  # two host devices, as det run has (det.xla_env)

import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))
# vehicle designs (vehicles.disk_cache) shared by the workers, out of the user's own cache
os.environ.setdefault("UAM_DET_CACHE", os.path.join(os.path.dirname(__file__), "..", ".uam_cache"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def hover_sim():
    """The electric quadrotor on hover:60 (one compiled recording program shared by the tests)."""
    from det.runner import JaxSimulator

    return JaxSimulator("quad_electric", "hover:60", batch_size=16, devices=1)


@pytest.fixture(scope="session")
def octo_hover():
    """The variable-RPM octocopter on hover:60 (its recording program shared by the tests)."""
    from det.runner import JaxSimulator

    return JaxSimulator("octo_vrpm", "hover:60", batch_size=16, devices=1)


@pytest.fixture(scope="session")
def leg2():
    """Nominal flight of ndarc:leg2 as a time-series DataFrame."""
    from det.runner import JaxSimulator

    return JaxSimulator("quad_electric", "ndarc:leg2", batch_size=16, devices=1)


@pytest.fixture
def det_cli_env(monkeypatch):
    """uam_det.cli.main sets JAX variables with setdefault; keep them out of the test process."""
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", ""))
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", "")
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
