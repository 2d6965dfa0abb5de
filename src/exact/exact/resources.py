"""Where ExACT's shipped files are: the ``params/`` folder (machine, plants, policy configs, node YAML, graphs, DBC).

One lookup for every reader (the machine and world loaders, the plants, the CAN codec and limits, the nodes, the
graph bring-up). The first folder that exists wins:

1. ``$EXACT_ROOT/params`` (``tools/env.sh`` sets ``EXACT_ROOT`` to the checkout);
2. the checkout this module lives in (``src/exact/exact/resources.py`` -> ``params/``; also what a
   ``colcon build --symlink-install`` runs from);
3. the installed copy: ``share/exact_ros/params`` of the ``exact_ros`` package found in the ament index
   (``AMENT_PREFIX_PATH``), which a plain ``colcon build`` or a system install provides.

Data only: finding the installed folder reads the ament index (``ament_index_python``, pure Python), never rclpy.
"""

from __future__ import annotations

import os
from pathlib import Path

#: The package whose share directory holds the installed params/ (src/exact_ros/setup.py installs it).
PARAMS_PACKAGE = 'exact_ros'
#: The checkout's params/ folder next to this source tree.
SOURCE_PARAMS = Path(__file__).resolve().parents[3] / 'params'


def installed_params_dir() -> Path | None:
    """``share/exact_ros/params`` of the ament index, or None when exact_ros is not installed there."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(PARAMS_PACKAGE)) / 'params'
    except (PackageNotFoundError, ValueError, LookupError):
        return None


def params_candidates() -> list[Path]:
    """The folders looked in, in order (see the module docstring)."""
    root = os.environ.get('EXACT_ROOT')
    out = [Path(root) / 'params'] if root else []
    out.append(SOURCE_PARAMS)
    installed = installed_params_dir()
    if installed is not None:
        out.append(installed)
    return out


def params_dir() -> Path:
    """The params/ folder in use; FileNotFoundError naming every place looked in when there is none."""
    candidates = params_candidates()
    for c in candidates:
        if c.is_dir():
            return c
    raise FileNotFoundError(f'no params/ folder found; looked in {[str(c) for c in candidates]} (set EXACT_ROOT to '
                            f'the checkout, or install {PARAMS_PACKAGE} and source its setup)')


def params_path(relative: str | Path) -> Path:
    """A file of the params/ folder, e.g. ``params_path('can/exact_excavator.dbc')`` (need not exist)."""
    return params_dir() / relative
