"""The stop rules of a run (§4), one home for a scenario's ``[task.stop]`` and a visual phase's ``stop``.

After each observation: ``||s - s_d||`` not finite, or ``>= diverge_above``, is a divergence (an overflow that
made the error NaN is one too, not a lost feature); ``||s - s_d||^2 < error_sq_below`` is convergence. A twist
that is not finite, or a camera pose that is not, ends the run diverged as well. A joint-space move has arrived
when every joint is strictly closer than its tolerance.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["error_stop", "arrived", "diverged_message", "nonfinite_message"]


def error_stop(en: float, error_sq_below: float | None, diverge_above: float) -> str | None:
    """``"diverged"`` when ``en = ||s - s_d||`` is not finite or ``en >= diverge_above``; ``"converged"`` when
    ``en**2 < error_sq_below`` (never when ``error_sq_below`` is None); else None."""
    if not en < diverge_above:  # NaN compares false: a non-finite error is a divergence
        return "diverged"
    if error_sq_below is not None and en * en < error_sq_below:
        return "converged"
    return None


def arrived(q: np.ndarray, target: np.ndarray, tolerance: float) -> bool:
    """Every joint of ``q`` strictly closer to ``target`` than ``tolerance`` (rad)."""
    return float(np.max(np.abs(target - q))) < tolerance


def diverged_message(en: float, diverge_above: float, iteration: int) -> str:
    """Why a run diverged on its error: the norm against the bound, or a norm that is not a number at all."""
    if not math.isfinite(en):
        return f"||s - s_d|| = {en} at iteration {iteration}: the run diverged (a value overflowed)"
    return f"||s - s_d|| = {en:.3g} >= {diverge_above:g} at iteration {iteration}: the run diverged"


def nonfinite_message(what: str, iteration: int) -> str:
    """Why a run diverged on a value that is not finite (the twist, the camera pose)."""
    return f"{what} is not finite at iteration {iteration}: the run diverged (a value overflowed)"
