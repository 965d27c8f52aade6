"""Package-relative paths, never the working directory (robot_descriptions style).

``models/`` and ``scenes/`` sit at the top of the repository; a wheel carries
them inside the package as ``_models`` and ``_scenes``.
"""

from pathlib import Path

PACKAGE_PATH = Path(__file__).resolve().parent
DATA_PATH = PACKAGE_PATH / "data"


def _shipped_or_repo(name: str) -> Path:
    shipped = PACKAGE_PATH / f"_{name}"
    return shipped if shipped.is_dir() else PACKAGE_PATH.parent / name


MODELS_PATH = _shipped_or_repo("models")
SCENES_PATH = _shipped_or_repo("scenes")
