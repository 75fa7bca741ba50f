"""det.xla_env: uam-det's XLA flags join the user's, whose own settings win."""
import os

from det.xla_env import FLAGS, set_xla_flags


def test_flags_join_the_users_and_keep_their_settings(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=4 --xla_dump_to=/tmp/x")
    set_xla_flags()
    flags = os.environ["XLA_FLAGS"].split()
    assert flags[:2] == ["--xla_force_host_platform_device_count=4", "--xla_dump_to=/tmp/x"]
    assert "--xla_cpu_experimental_ynn_fusion_type=" in flags and len(flags) == 1 + len(FLAGS)
    set_xla_flags()  # idempotent
    assert os.environ["XLA_FLAGS"].split() == flags


def test_flags_alone_without_the_users(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    set_xla_flags()
    assert os.environ["XLA_FLAGS"] == " ".join(f"--{k}={v}" for k, v in FLAGS.items())
