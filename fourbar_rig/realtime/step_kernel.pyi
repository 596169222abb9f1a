"""Type stub of the C extension fourbar_rig/realtime/step_kernel.c."""

from typing import Any

def affine_steps(R: Any, r: Any, c: Any, idx: Any, X: Any) -> None: ...
