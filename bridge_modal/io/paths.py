"""Where a file named in a parameter or a config file is.

A value is taken as

* ``package://bridge_modal/REL`` — ``REL`` in the package's share folder: the installed
  ``share/bridge_modal`` (colcon workspace, ``pip install``) or the source tree;
* an absolute path — as it is;
* a relative path — from the working directory (as a shell user expects), then from the
  folder of each config or params file that named it and that folder's parent (so a shipped
  config's ``config/vehicle_classes.yaml`` is found from anywhere), then from the package's
  share folder.

A file found nowhere is a BridgeModalError naming the parameter, the value and every path
tried.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Iterable, Sequence

from bridge_modal.errors import BridgeModalError

PACKAGE = "bridge_modal"
SCHEME = f"package://{PACKAGE}/"


def share_folders() -> list[Path]:
    """The package's share folders that exist, most specific first: the colcon install's
    ``<prefix>/share/bridge_modal`` beside this module, the source tree (``package.xml``
    beside the package), ``sys.prefix/share/bridge_modal`` (pip), then each
    ``AMENT_PREFIX_PATH`` entry's."""
    here = Path(__file__).resolve().parents[1]           # …/bridge_modal
    candidates = [here.parents[2] / "share" / PACKAGE if len(here.parents) > 2 else None,
                  here.parent, Path(sys.prefix) / "share" / PACKAGE]
    candidates += [Path(p) / "share" / PACKAGE
                   for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out: list[Path] = []
    for c in candidates:
        if c is not None and (c / "package.xml").is_file() and c not in out:
            out.append(c)
    return out


def params_file_dirs(argv: Sequence[str]) -> list[Path]:
    """The folders of the ``--params-file`` arguments in a ROS command line (``argv``)."""
    out = []
    for i, a in enumerate(argv):
        if a == "--params-file" and i + 1 < len(argv):
            out.append(Path(argv[i + 1]).resolve().parent)
        elif a.startswith("--params-file="):
            out.append(Path(a.split("=", 1)[1]).resolve().parent)
    return out


def resolve_file(value: str, parameter: str, bases: Iterable[Path] = ()) -> str:
    """The path of the file ``value`` names (see the module doc); BridgeModalError naming
    ``parameter``, the value and the paths tried when it is found nowhere."""
    tried: list[Path] = []
    if value.startswith("package://"):
        if not value.startswith(SCHEME):
            raise BridgeModalError(f"{parameter}: {value!r}: only package://{PACKAGE}/… "
                                   "is known")
        rel = value[len(SCHEME):]
        for share in share_folders():
            tried.append(share / rel)
            if tried[-1].is_file():
                return str(tried[-1])
        raise BridgeModalError(f"{parameter}: {value!r}: no such file (tried "
                               f"{', '.join(map(str, tried)) or 'no share folder found'})")
    p = Path(value)
    if p.is_absolute():
        if p.exists():
            return value
        raise BridgeModalError(f"{parameter}: {value!r}: no such file")
    candidates = [Path.cwd() / p]
    for b in bases:
        candidates += [Path(b) / p, Path(b).parent / p]
    candidates += [s / p for s in share_folders()]
    for c in candidates:
        if c in tried:
            continue
        tried.append(c)
        if c.exists():
            return str(c) if c != Path.cwd() / p else value
    raise BridgeModalError(f"{parameter}: {value!r}: no such file (tried "
                           f"{', '.join(map(str, tried))})")
