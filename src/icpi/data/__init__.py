"""Policy-improvement datasets (paper Sec. 4.4): build, save, load.

Shipped datasets live in the package (`shipped_path`); ``icpi dataset build`` saves others in
the user's data directory (`data_dir`, ``$ICPI_DATA_DIR``) unless told where (``--out``); a
task without a given dataset uses `default_path` (shipped, else the user's).
"""

from icpi.data.build import build_dataset
from icpi.data.dataset import (
    DATA_DIR_ENV,
    FORMAT_VERSION,
    DatasetError,
    ImprovementDataset,
    data_dir,
    default_path,
    load,
    load_for,
    shipped_path,
    user_path,
)
from icpi.data.hindsight import HindsightSettings, build_hindsight

__all__ = [
    "DATA_DIR_ENV",
    "FORMAT_VERSION",
    "DatasetError",
    "HindsightSettings",
    "ImprovementDataset",
    "build_dataset",
    "build_hindsight",
    "data_dir",
    "default_path",
    "load",
    "load_for",
    "shipped_path",
    "user_path",
]
