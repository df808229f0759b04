"""Where a package's data files (config/, scenarios/, models/) live, in the source tree or installed: the one rule."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def data_dir(package: str, kind: str) -> Path:
    """Folder ``kind`` (``config``, ``scenarios``, ``models``) of the ebrake package ``package``.

    The source tree's folder wins when the package runs from the source tree
    (plain checkout, pytest, or a colcon ``--symlink-install``), so an edited or
    added file is seen without a rebuild; an installed package reads its
    ament share directory.

    Raises
    ------
    FileNotFoundError
        If the package is not importable, or neither the source tree nor the ament index has the folder.
    """
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise FileNotFoundError(f"package {package} is not importable")
    source = Path(spec.origin).resolve().parents[1] / kind
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        raise FileNotFoundError(
            f"no {kind}/ folder next to {package} and ament_index_python is not importable"
        ) from None
    try:
        share = Path(get_package_share_directory(package)) / kind
    except PackageNotFoundError:
        raise FileNotFoundError(
            f"no {kind}/ folder next to {package} and {package} is not in the ament index"
        ) from None
    if not share.is_dir():
        raise FileNotFoundError(f"no {kind}/ folder in {share.parent}")
    return share
