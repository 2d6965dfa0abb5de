"""Message definitions for rosbags, without ROS: the standard Jazzy types plus exact_msgs.

The .msg files of the ``exact_msgs`` package are the one source of truth. They are found in an installed
prefix (``share/exact_msgs/msg`` on ``AMENT_PREFIX_PATH``) or, in a source checkout, next to this package.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

EXACT_MSG_NAMES = ('ValveCommand', 'ActionChunk', 'BridgeStatus')


def find_msg_dir() -> Path:
    """Directory holding exact_msgs' .msg files (installed prefix first, then the source tree)."""
    candidates = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / 'exact_msgs' / 'msg')
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidates.append(parent / 'exact_msgs' / 'msg')
    for cand in candidates:
        if (cand / 'ValveCommand.msg').is_file():
            return cand
    raise FileNotFoundError(
        'exact_msgs message definitions not found: looked in '
        + ', '.join(str(c) for c in candidates[:6])
        + ' ... (build the workspace or set AMENT_PREFIX_PATH)'
    )


def msg_text(name: str) -> str:
    """Text of ``exact_msgs/msg/<name>.msg``."""
    return (find_msg_dir() / f'{name}.msg').read_text()


@functools.lru_cache(maxsize=1)
def typestore() -> Typestore:
    """A rosbags typestore with the ROS 2 Jazzy types and exact_msgs registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in EXACT_MSG_NAMES:
        types.update(get_types_from_msg(msg_text(name), f'exact_msgs/msg/{name}'))
    store.register(types)
    return store
