"""The NEON kernels, cross-compiled for aarch64 and run under qemu-user (tests/native/isa_check.sh).

Skipped unless the cross compiler and qemu are installed (Debian: ``apt-get install g++-aarch64-linux-gnu
qemu-user``); on an arm64 machine the script builds natively. The x86 sets this CPU runs are covered in
process by test_isa_agreement.py.
"""

import platform
import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).with_name("isa_check.sh")


@pytest.mark.skipif(platform.machine() != "aarch64" and not (shutil.which("aarch64-linux-gnu-g++")
                                                              and shutil.which("qemu-aarch64")),
                    reason="needs aarch64-linux-gnu-g++ and qemu-aarch64 (apt-get install g++-aarch64-linux-gnu "
                           "qemu-user)")
def test_neon_kernels_agree_with_the_scalar_set_under_qemu():
    p = subprocess.run(["bash", str(SCRIPT), "aarch64"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "neon    nodes mixed" in p.stdout and "0 failure(s)" in p.stdout
