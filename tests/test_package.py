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
