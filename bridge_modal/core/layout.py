"""Where things are on the deck: nodes, sections and wheel contacts (paper Sect. 2, Fig. 1,
Appendix A).

The deck is cut at every support and at every wheel on it; the pieces are the paper's sections.
Each cut is a node. The paper is silent on several layouts that real traffic produces; here is
what each becomes, all through the same assembly:

* a support between the two wheels of one vehicle (Appendix A): just another node between them;
* a wheel exactly over a support or an abutment: the wheel's node is the support's, whose
  deflection is zero, so the tyre acts on rigid ground;
* wheels of different vehicles at the same x (bumper to bumper): one node, several tyres on it;
* a wheel off the deck (on an approach): it rests on rigid ground, tyre spring to ground;
* a vehicle with no wheel on the deck: left out of the model and reported.

Positions closer than ``merge_tolerance_m`` (1e-9 of the shortest span) share one node, so no
section has zero length; a wheel merged into a node at distance e acts on ``w + e·θ`` there
(a rigid arm, exact to O(e²), i.e. to round-off at this tolerance). Sections that are short but
not zero — wheels a few millimetres apart, a wheel next to a support — are handled exactly by
the rigid-link unknowns of ``section.short_section_matrices``: measured against a smooth fit of
the frequencies over the gap, 2e-12 relative or better at every gap from 2 cm down to 1 µm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridge_modal.core.model import Bridge, Scenario, Vehicle

#: Relative (to the shortest span) distance below which two positions share a node.
MERGE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LeftOutVehicle:
    """A vehicle that is not part of the coupled model, and why."""

    id: str
    reason: str


@dataclass(frozen=True)
class Layout:
    """Nodes and sections of a loaded bridge at one instant.

    Attributes:
        bridge: the bridge.
        node_x_m: node positions in m, ascending; node 0 is the left abutment, the last one the
            right abutment.
        node_is_support: True where the deflection is held at zero.
        section_length_m, section_flexural_rigidity, section_mass_per_length, section_span:
            per section (section i joins nodes i and i+1): length (m), EI (N·m²), m (kg/m) and
            the index of the span it lies in.
        vehicles: the vehicles in the model (at least one wheel on the deck), in input order.
        wheel_node: shape (len(vehicles), 2); the node under wheel 1 and wheel 2, or −1 for a
            wheel on rigid ground off the deck.
        wheel_offset_m: shape (len(vehicles), 2); the wheel's x minus its node's x (m), at most
            the merge tolerance: the tyre acts on ``w + offset·θ`` of the node.
        left_out: vehicles not in the model.
    """

    bridge: Bridge
    node_x_m: np.ndarray
    node_is_support: np.ndarray
    section_length_m: np.ndarray
    section_flexural_rigidity: np.ndarray
    section_mass_per_length: np.ndarray
    section_span: np.ndarray
    vehicles: tuple[Vehicle, ...]
    wheel_node: np.ndarray
    wheel_offset_m: np.ndarray
    left_out: tuple[LeftOutVehicle, ...]

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(self.node_x_m.size)

    def wheel_on_ground(self) -> list[tuple[str, int]]:
        """(vehicle id, wheel number 1 or 2) of every wheel that rests on rigid ground, off the
        deck or over a support."""
        out = []
        for v, nodes in zip(self.vehicles, self.wheel_node):
            for k in (0, 1):
                if nodes[k] < 0 or self.node_is_support[nodes[k]]:
                    out.append((v.id, k + 1))
        return out


def build_layout(scenario: Scenario, merge_tolerance_m: float | None = None) -> Layout:
    """Cut the deck into sections at supports and wheels.

    Args:
        scenario: bridge and vehicles.
        merge_tolerance_m: positions closer than this (m) share a node; default
            ``MERGE_TOLERANCE`` × the shortest span.
    """
    bridge = scenario.bridge
    supports = np.array(bridge.support_positions_m)
    length = float(supports[-1])
    tol = (MERGE_TOLERANCE * min(bridge.spans) if merge_tolerance_m is None
           else float(merge_tolerance_m))
    edge = 1e-12 * length          # on the deck: within round-off of the abutments

    vehicles = scenario.vehicles
    x1 = np.array([v.x for v in vehicles], dtype=float)
    x2 = x1 + np.array([v.wheelbase for v in vehicles], dtype=float)
    on = np.stack([(x1 >= -edge) & (x1 <= length + edge),
                   (x2 >= -edge) & (x2 <= length + edge)], axis=-1).reshape(-1, 2)
    keep = np.asarray(on.any(axis=1), dtype=bool)
    included: list[Vehicle] = [v for v, k in zip(vehicles, keep) if k]
    left_out = [LeftOutVehicle(v.id, "no wheel on the deck")
                for v, k in zip(vehicles, keep) if not k]
    on = on[keep]
    wheel_x = np.clip(np.stack([x1, x2], axis=-1).reshape(-1, 2)[keep], 0.0, length)

    # Candidate node positions: supports first so that a merged group keeps the support's x;
    # then the wheels on the deck, vehicle by vehicle.
    cand_x = np.concatenate([supports, wheel_x[on]])
    cand_support = np.zeros(cand_x.size, dtype=bool)
    cand_support[:supports.size] = True
    order = np.lexsort((~cand_support, cand_x))
    node_of_candidate = np.empty(cand_x.size, dtype=np.int64)
    node_x: list[float] = []
    node_support: list[bool] = []
    head_x = -np.inf
    xs_sorted, sup_sorted = cand_x[order].tolist(), cand_support[order].tolist()
    for idx, x, sup in zip(order.tolist(), xs_sorted, sup_sorted):
        if node_x and x - head_x <= tol and not (sup and node_support[-1]):
            # Joins the previous node; a support arriving later becomes the node's position.
            if sup:
                node_x[-1] = head_x = x
                node_support[-1] = True
        else:
            head_x = x
            node_x.append(x)
            node_support.append(sup)
        node_of_candidate[idx] = len(node_x) - 1

    wheel_node = np.full((len(included), 2), -1, dtype=np.int64)
    wheel_offset = np.zeros((len(included), 2))
    wheel_node[on] = node_of_candidate[supports.size:]
    nx = np.array(node_x)
    wheel_offset[on] = wheel_x[on] - nx[wheel_node[on]]

    lengths = np.diff(nx)
    mids = 0.5 * (nx[:-1] + nx[1:])
    span = np.clip(np.searchsorted(supports, mids, side="right") - 1, 0, len(bridge.spans) - 1)
    return Layout(
        bridge=bridge,
        node_x_m=nx,
        node_is_support=np.array(node_support),
        section_length_m=lengths,
        section_flexural_rigidity=np.array(bridge.flexural_rigidity)[span],
        section_mass_per_length=np.array(bridge.mass_per_length)[span],
        section_span=span,
        vehicles=tuple(included),
        wheel_node=wheel_node,
        wheel_offset_m=wheel_offset,
        left_out=tuple(left_out),
    )
