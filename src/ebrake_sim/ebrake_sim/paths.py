"""Where the package's data files (config/, scenarios/) live, in the source tree or installed."""

from __future__ import annotations

from pathlib import Path

PACKAGE = "ebrake_sim"


def data_dir(kind: str) -> Path:
    """Folder ``kind`` (``config`` or ``scenarios``) of this package.

    The source tree's folder wins when the module runs from the source tree
    (plain checkout, pytest, or a colcon ``--symlink-install``), so an edited or
    added file is seen without a rebuild; an installed package reads its
    ament share directory.

    Raises
    ------
    FileNotFoundError
        If neither the source tree nor the ament index has the folder.
    """
    source = Path(__file__).resolve().parents[1] / kind
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        raise FileNotFoundError(
            f"no {kind}/ folder next to {PACKAGE} and ament_index_python is not importable"
        ) from None
    try:
        share = Path(get_package_share_directory(PACKAGE)) / kind
    except PackageNotFoundError:
        raise FileNotFoundError(
            f"no {kind}/ folder next to {PACKAGE} and {PACKAGE} is not in the ament index"
        ) from None
    if not share.is_dir():
        raise FileNotFoundError(f"no {kind}/ folder in {share.parent}")
    return share
