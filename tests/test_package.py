import subprocess
import sys

import voxmocap


def test_core_imports_and_threads():
    assert voxmocap.__version__ == voxmocap._core.__version__
    n = voxmocap.get_num_threads()
    assert n >= 1
    voxmocap.set_num_threads(1)
    assert voxmocap.get_num_threads() == 1
    voxmocap.set_num_threads(0)
    assert voxmocap.get_num_threads() == n


def test_cli_help_and_version():
    out = subprocess.run(
        [sys.executable, "-m", "voxmocap", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0
    assert voxmocap.__version__ in out.stdout


def test_openmp_threads_sleep_unless_the_user_says_otherwise():
    import os
    import subprocess
    import sys

    code = "import os, voxmocap; print(os.environ['OMP_WAIT_POLICY'])"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "PASSIVE", out.stderr
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "ACTIVE", out.stderr
