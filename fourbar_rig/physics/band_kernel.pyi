"""Type stub of the C extension fourbar_rig/physics/band_kernel.c."""

from typing import Any

def band_dot(D: Any, x: Any, y: Any, accumulate: bool) -> None: ...
