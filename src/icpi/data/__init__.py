"""Policy-improvement datasets (paper Sec. 4.4): build, save, load."""

from icpi.data.dataset import (
    FORMAT_VERSION,
    DatasetError,
    ImprovementDataset,
    load,
    load_for,
    shipped_path,
)

__all__ = [
    "FORMAT_VERSION",
    "DatasetError",
    "ImprovementDataset",
    "load",
    "load_for",
    "shipped_path",
]
