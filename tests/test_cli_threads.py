"""The command runs numpy's BLAS on one thread unless the user says otherwise.

The variable only works if it is set before numpy loads OpenBLAS, so the test runs a fresh
interpreter: importing the command must not import numpy first.
"""
import os
import subprocess
import sys

PROBE = ("import sys, os, foldvision.cli; "
         "assert 'numpy' not in sys.modules, 'foldvision.cli imported numpy before setting BLAS threads'; "
         "import numpy; print(os.environ['OPENBLAS_NUM_THREADS'])")


def _run(env_value: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if env_value is not None:
        env["OPENBLAS_NUM_THREADS"] = env_value
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_command_sets_one_blas_thread_before_numpy_loads():
    assert _run(None) == "1"


def test_user_setting_wins():
    assert _run("3") == "3"
