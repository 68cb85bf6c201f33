"""Reading robot parameters stored in an MJCF's ``<custom><numeric name=".." data=".."/>`` elements."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["custom_numeric"]


def custom_numeric(mjcf: Path, accept: Callable[[str], bool], size: int) -> np.ndarray | None:
    """The data of the first ``<numeric>`` whose name ``accept`` takes and that holds ``size`` values, or None."""
    for numeric in ET.parse(mjcf).getroot().iter("numeric"):
        if accept(numeric.get("name", "")):
            values = np.array([float(v) for v in numeric.get("data", "").split()])
            if values.shape == (size,):
                return values
    return None
