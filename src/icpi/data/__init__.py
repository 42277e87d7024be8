"""Policy-improvement datasets (paper Sec. 4.4): build, save, load."""

from icpi.data.build import build_dataset
from icpi.data.dataset import (
    FORMAT_VERSION,
    DatasetError,
    ImprovementDataset,
    load,
    load_for,
    shipped_path,
)
from icpi.data.hindsight import HindsightSettings, build_hindsight

__all__ = [
    "FORMAT_VERSION",
    "DatasetError",
    "HindsightSettings",
    "ImprovementDataset",
    "build_dataset",
    "build_hindsight",
    "load",
    "load_for",
    "shipped_path",
]
