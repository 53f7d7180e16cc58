"""Pin what follows the host CPU, so another x86 machine draws and scores the same.

Mesa's llvmpipe (the EGL renderer on CPU machines) compiles its shaders for the host's SIMD
level: on this project's AMD EPYC (AVX2) a textured object (the flashlight's, the shovel's
procedural textures) rasterises to other bytes with AVX than with SSE4.1, and the scores
follow the pixels. Depth and plain-coloured objects do not change. So before any GL context
exists (this module runs at ``import grasp_env``, and spawn workers inherit the variables)
the renderer is pinned to one level every x86-64 machine of the last 15 years has:

* ``GALLIUM_OVERRIDE_CPU_CAPS=sse4.1`` (Mesa only ever lowers the detected level: AVX, AVX2,
  FMA, F16C and AVX-512 are off; a host with SSSE3 renders the same bytes, measured);
* ``LP_NATIVE_VECTOR_WIDTH=128`` (llvmpipe's vector width, 256 or 512 on AVX hosts).

Torch's own kernels are capped as the level this machine runs, so an AVX-512 host runs
them too (each only lowers what the host has): ``ATEN_CPU_CAPABILITY=avx2`` and
``ONEDNN_MAX_CPU_ISA=AVX2``.

The pins overwrite values set outside (they would make the figures follow the shell), unless
``PYRAMID_GRASP_NATIVE_CPU=1`` asks for the host's own level (faster rendering, figures that
may differ on other machines). :func:`cpu_record` says which was in force; results.json keeps
it with the CPU model and flags. A pin only lowers: a host without AVX2 and FMA runs torch's
lower kernels (torch reports another capability), so its record says not pinned.
"""

import os
import platform
import sys

PINS = {
    "GALLIUM_OVERRIDE_CPU_CAPS": "sse4.1",
    "LP_NATIVE_VECTOR_WIDTH": "128",
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
}
NATIVE_SWITCH = "PYRAMID_GRASP_NATIVE_CPU"
# /proc/cpuinfo flags the pinned renderer and torch's pinned kernels need (ATen's AVX2
# level asks for FMA too): a host without them renders or computes at a lower level.
NEEDED_FLAGS = ("sse4_1", "ssse3", "avx2", "fma")
TORCH_PIN = PINS["ATEN_CPU_CAPABILITY"].upper()
"""What ``torch.backends.cpu.get_cpu_capability()`` reads when torch runs at the pin."""


def native() -> bool:
    """Whether the user asked for the host's own SIMD level (:data:`NATIVE_SWITCH`)."""
    return os.environ.get(NATIVE_SWITCH, "").strip().lower() in ("1", "true", "yes")


def pin() -> None:
    """Set :data:`PINS` in this process's environment (see the module docstring)."""
    if not native() and platform.machine().lower() in ("x86_64", "amd64", "i686", "x86"):
        os.environ.update(PINS)


def _cpuinfo() -> tuple[str, list[str]]:
    model, flags = platform.processor() or platform.machine(), []
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and model in ("", platform.machine()):
                    model = value.strip()
                elif key.strip() in ("flags", "Features") and not flags:
                    flags = sorted(value.split())
    except OSError:  # not Linux: the model from platform, no flags
        pass
    return model, flags


def torch_capability() -> str | None:
    """The SIMD level torch's kernels run at (``"AVX2"``, ``"NO AVX"``, ...), or None when
    torch is not imported yet: recording it never imports torch."""
    torch = sys.modules.get("torch")
    try:
        return str(torch.backends.cpu.get_cpu_capability()) if torch else None
    except AttributeError:  # torch still importing (or too old to say)
        return None


def cpu_record() -> dict:
    """The CPU and the pins in force: ``{"model", "flags", "pins", "torch_capability",
    "pinned"}``; ``pinned`` is False when :data:`NATIVE_SWITCH` is set or the host is not
    x86, when it lacks :data:`NEEDED_FLAGS` (its renderer or torch cannot reach the pinned
    level), or when torch (if imported) runs another level than :data:`TORCH_PIN`."""
    model, flags = _cpuinfo()
    pins = {name: os.environ.get(name) for name in PINS}
    capability = torch_capability()
    pinned = (pins == PINS and (not flags or all(f in flags for f in NEEDED_FLAGS))
              and capability in (None, TORCH_PIN))
    return {"model": model, "flags": flags, "pins": pins, "torch_capability": capability,
            "pinned": pinned}


pin()
