"""Node configuration files (``--params-file`` YAML) read without ROS, for offline replays.

The format is the one ``ros2 run … --ros-args --params-file`` takes::

    bridge_modal_monitor:            # or /**
      ros__parameters:
        bridge: {spans: [...], flexural_rigidity: [...], mass_per_length: [...]}
        modes: 5
        ...

Nested keys are flattened with dots (``bridge.spans``), as ROS does. A relative
``vehicle_classes_file`` is looked up as the node looks it up (``io/paths.py``): from the
working directory, then from the config file's folder and its parent, then from the package's
share folder; ``package://bridge_modal/…`` names a file in that share.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from bridge_modal.errors import BridgeModalError
from bridge_modal.io.paths import resolve_file
from bridge_modal.io.scenario import read_structured
from bridge_modal.monitoring import DEFAULTS, MonitorSettings
from bridge_modal.monitoring.identifier import PARAMETERS as IDENTIFIER_PARAMETERS
from bridge_modal.monitoring.identifier import IdentifierSettings

NODE_NAME = "bridge_modal_monitor"
IDENTIFIER_NODE = "bridge_modal_identifier"


def _flatten(data: Mapping, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _section(path: Path, node: str) -> tuple[dict[str, Any], bool]:
    """The flattened ``ros__parameters`` of ``node`` (or of ``/**``) and whether they were the
    shared ``/**`` section."""
    data = read_structured(path)
    if not isinstance(data, Mapping):
        raise BridgeModalError(f"{path}: expected a mapping of node names")
    for name in (node, f"/{node}", "/**"):
        if isinstance(data.get(name), Mapping) and "ros__parameters" in data[name]:
            section = data[name]["ros__parameters"]
            if isinstance(section, Mapping):
                return _flatten(section), name == "/**"
    raise BridgeModalError(f"{path}: no '{node}: ros__parameters:' section")


def _own(path: Path, node: str, own: Mapping, other: Mapping, what: str) -> dict[str, Any]:
    """``node``'s parameters (names in ``own``) of a config file; in a shared ``/**`` section
    the other node's (names only in ``other``) are left out. BridgeModalError names an
    unknown one."""
    params, shared = _section(path, node)
    if shared:
        params = {k: v for k, v in params.items() if k in own or k not in other}
    unknown = sorted(set(params) - set(own))
    if unknown:
        raise BridgeModalError(f"{path}: unknown {what} {unknown[0]!r}")
    return params


def has_identifier_parameters(path: str | Path) -> bool:
    """Whether a config file sets the identifier's sensors (in a ``bridge_modal_identifier``
    or shared ``/**`` section)."""
    try:
        return "sensors" in _section(Path(path), IDENTIFIER_NODE)[0]
    except BridgeModalError:
        return False


def has_monitor_parameters(path: str | Path) -> bool:
    """Whether a config file is for the monitor: it has a ``bridge_modal_monitor`` section, or
    a shared ``/**`` section with a parameter only the monitor has (an identifier's config
    names the bridge too, for its guidance, and is not the monitor's)."""
    try:
        params, shared = _section(Path(path), NODE_NAME)
    except BridgeModalError:
        return False
    if not shared:
        return True
    return any(k in DEFAULTS and k not in IDENTIFIER_PARAMETERS for k in params)


def load_node_parameters(path: str | Path) -> dict[str, Any]:
    """The monitor's parameters in a ``--params-file`` YAML, flattened (raises
    BridgeModalError naming the file and the key). A shared ``/**`` section may also hold
    the identifier's parameters (one file for both nodes, as ROS allows); they are left out."""
    path = Path(path)
    params = _own(path, NODE_NAME, DEFAULTS, IDENTIFIER_PARAMETERS, "parameter")
    classes = params.get("vehicle_classes_file")
    if classes:
        # Resolved here as the node resolves it (io/paths.py): the working directory, this
        # file's folder and its parent, the package's share; package:// too.
        params["vehicle_classes_file"] = resolve_file(str(classes), "vehicle_classes_file",
                                                      [path.resolve().parent])
    return params


def load_identifier_settings(path: str | Path) -> IdentifierSettings:
    """Validated identifier settings of a ``--params-file`` YAML (section
    ``bridge_modal_identifier`` or ``/**``; in a shared ``/**`` section the monitor's own
    parameters are left out). BridgeModalError names the file and the key."""
    path = Path(path)
    params = _own(path, IDENTIFIER_NODE, IDENTIFIER_PARAMETERS, DEFAULTS,
                  "identifier parameter")
    try:
        return IdentifierSettings(params)
    except BridgeModalError as exc:
        raise BridgeModalError(f"{path}: {exc}") from None


def load_monitor_settings(path: str | Path) -> MonitorSettings:
    """Validated :class:`~bridge_modal.monitoring.MonitorSettings` of a node config file."""
    params = load_node_parameters(path)
    try:
        return MonitorSettings(params)
    except BridgeModalError as exc:
        raise BridgeModalError(f"{path}: {exc}") from None
