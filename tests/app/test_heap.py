"""The server's heap settings are taken by glibc (checked in a fresh interpreter, as the server starts)."""

import platform
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_glibc_takes_the_arena_count_and_the_fixed_mmap_threshold():
    script = textwrap.dedent(
        """
        import sys
        sys.path.insert(0, sys.argv[1])
        from telemanip_app.heap import configure_heap, release_free_heap

        first, second = configure_heap(), configure_heap()
        release_free_heap()
        print(first, second)
        """
    )
    out = subprocess.run([sys.executable, "-c", script, str(ROOT)], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "True"]  # mallopt accepted both; a second call changes nothing
