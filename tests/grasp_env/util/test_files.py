"""grasp_env.util.files: atomic writes, output folder checks and locks."""

import os
import stat
import subprocess
import sys

import pytest

from grasp_env.util.files import DirectoryInUse, check_output_dir, exclusive_lock, write_atomically


def test_writes_bytes_text_and_through_a_function(tmp_path):
    write_atomically(tmp_path / "a" / "b.bin", b"\x00\x01")
    assert (tmp_path / "a" / "b.bin").read_bytes() == b"\x00\x01"
    write_atomically(tmp_path / "t.txt", "héllo")
    assert (tmp_path / "t.txt").read_text(encoding="utf-8") == "héllo"
    write_atomically(tmp_path / "f.bin", lambda f: f.write(b"xyz"))
    assert (tmp_path / "f.bin").read_bytes() == b"xyz"
    assert stat.S_IMODE(os.stat(tmp_path / "f.bin").st_mode) == 0o644


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("old")

    def fails(file):
        file.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomically(path, fails)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]


def test_check_output_dir_accepts_folders_to_be_and_refuses_files(tmp_path):
    check_output_dir(tmp_path)
    check_output_dir(tmp_path / "new" / "nested")  # made later, under a writable folder
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="--out .*file is a file"):
        check_output_dir(blocker)
    with pytest.raises(ValueError, match="--data .*file is not a directory"):
        check_output_dir(blocker / "a" / "b", option="--data")
    assert not (tmp_path / "new").exists()  # a check writes nothing


def test_a_held_lock_refuses_a_second_holder_until_released(tmp_path):
    path = tmp_path / "out" / ".lock"
    with exclusive_lock(path, "run one"):
        # flock locks belong to an open file, so a second open conflicts even in one process
        with pytest.raises(DirectoryInUse, match=rf"in use by run two \(pid {os.getpid()}"):
            with exclusive_lock(path, "run two"):
                pass
    with exclusive_lock(path):  # released on the way out; the file stays
        assert path.exists()


HOLDER = """
import sys
from grasp_env.util.files import exclusive_lock
with exclusive_lock(sys.argv[1]):
    print("held", flush=True)
    sys.stdin.read()
"""


@pytest.mark.slow
def test_a_killed_holder_leaves_a_lock_file_that_blocks_nothing(tmp_path):
    path = tmp_path / ".lock"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(DirectoryInUse, match=f"pid {holder.pid}"):
            with exclusive_lock(path):
                pass
    finally:
        holder.kill()
        holder.wait()
    assert path.exists()
    with exclusive_lock(path):
        pass
