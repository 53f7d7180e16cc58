"""grasp_env._cpu: the renderer is pinned to one SIMD level before any GL context, so a
textured object renders the same bytes whichever level the host reports."""

import os
import subprocess
import sys

import pytest

from grasp_env import _cpu

# A fresh process, as a host of another level starts one: the flashlight's procedural
# texture is what followed the level (plain colours and depth did not, or barely).
_RENDER = """
import hashlib
from grasp_env.env import PyramidGraspEnv
env = PyramidGraspEnv(object="flashlight", depth_noise="none")
obs, _ = env.reset(seed=0)
print(hashlib.sha256(obs["rgb"].tobytes()).hexdigest())
"""


def render_as_host(level: str, native: bool = False) -> str:
    env = {k: v for k, v in os.environ.items() if k != _cpu.NATIVE_SWITCH}
    env |= {"GALLIUM_OVERRIDE_CPU_CAPS": level, "LP_NATIVE_VECTOR_WIDTH": "256",
            "MUJOCO_GL": "egl"}
    if native:
        env[_cpu.NATIVE_SWITCH] = "1"
    done = subprocess.run([sys.executable, "-c", _RENDER], capture_output=True, text=True,
                          env=env, timeout=600, check=True)
    return done.stdout.split()[-1]


@pytest.mark.slow
def test_a_textured_object_renders_the_same_bytes_at_every_host_level():
    assert render_as_host("avx") == render_as_host("sse4.1")
    # What the pin removes: the host's own level draws other bytes (the old behaviour).
    assert render_as_host("avx", native=True) != render_as_host("sse4.1", native=True)


def test_the_pins_and_the_cpu_are_recorded():
    record = _cpu.cpu_record()
    assert record["model"] and isinstance(record["flags"], list)
    assert record["pins"] == _cpu.PINS and record["pinned"]  # grasp_env's import pinned them
    assert os.environ["GALLIUM_OVERRIDE_CPU_CAPS"] == "sse4.1"
    assert "sse4_1" in record["flags"]  # this project's machines: x86-64 Linux


def test_a_host_below_the_torch_pin_is_not_pinned(monkeypatch):
    import torch

    assert _cpu.cpu_record()["torch_capability"] == torch.backends.cpu.get_cpu_capability()
    flags = _cpu._cpuinfo()

    # An SSE4.1 host without AVX2: torch's pin cannot lift it, it runs its lower kernels.
    no_avx2 = [f for f in flags[1] if f not in ("avx2", "fma")] or ["sse4_1", "ssse3"]
    monkeypatch.setattr(_cpu, "_cpuinfo", lambda: (flags[0], no_avx2))
    assert not _cpu.cpu_record()["pinned"]
    monkeypatch.setattr(_cpu, "_cpuinfo", lambda: flags)
    # torch's own word, where it says a lower level than the pin.
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "NO AVX")
    record = _cpu.cpu_record()
    assert record["torch_capability"] == "NO AVX" and not record["pinned"]


def test_recording_the_cpu_does_not_import_torch():
    code = ("import sys, grasp_env; from grasp_env._cpu import cpu_record; "
            "r = cpu_record(); print('torch' in sys.modules, r['torch_capability'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True)
    assert done.stdout.split() == ["False", "None"]
