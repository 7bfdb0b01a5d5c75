"""Services and lifecycle transitions from the command line without ros2cli (which is not on
PyPI): ``bridge-modal call SERVICE`` for a std_srvs/Trigger service, ``bridge-modal lifecycle
NODE TRANSITION`` for a managed node. Each call is one short-lived rclpy node."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from bridge_modal.errors import BridgeModalError

if TYPE_CHECKING:
    from rclpy.client import Client

#: Transition names as ros2cli spells them → lifecycle_msgs/Transition ids.
TRANSITIONS = {"configure": "TRANSITION_CONFIGURE", "cleanup": "TRANSITION_CLEANUP",
               "activate": "TRANSITION_ACTIVATE", "deactivate": "TRANSITION_DEACTIVATE",
               "shutdown": None}
#: A transition request unanswered for this long (s) is looked into (and asked again if it
#: changed nothing).
SLICE_S = 10.0
#: The state each transition leads to.
TARGETS = {"configure": "inactive", "cleanup": "unconfigured", "activate": "active",
           "deactivate": "inactive", "shutdown": "finalized"}


class _Session:
    """One short-lived rclpy node for a whole command: its clients, once matched with a
    server, stay matched, so a request asked again is not lost to discovery again (a new
    participant per call would meet the same gap each time)."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.ctx = rclpy.Context()
        rclpy.init(args=None, context=self.ctx)
        self.node = rclpy.create_node("bridge_modal_call", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._clients: dict[str, Client] = {}
        self._settled: set[str] = set()

    def close(self) -> None:
        """The node and its context released."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()

    def call(self, srv_type, name: str, request, timeout_s: float, idempotent: bool = False):
        """One call of service ``name``: the response (BridgeModalError when no server
        answers within ``timeout_s`` seconds). A server seen is not yet one that sees this
        client's response reader (DDS discovers endpoint by endpoint), and a request sent in
        that gap is carried out but never answered, or lost: an ``idempotent`` request is
        simply sent again; any other waits a second for discovery to settle (the first time)
        and is sent once."""
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(srv_type, name)
        start = time.monotonic()
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise BridgeModalError(f"service {name!r}: no server answered within "
                                   f"{timeout_s:g} s (is the node running, on this "
                                   "ROS_DOMAIN_ID?)")
        if not idempotent and name not in self._settled:
            self._settled.add(name)
            settle = time.monotonic() + 1.0
            while time.monotonic() < settle:
                self.executor.spin_once(timeout_sec=0.1)
        while True:
            left = timeout_s - (time.monotonic() - start)
            future = client.call_async(request)
            self.executor.spin_until_future_complete(
                future, timeout_sec=min(2.0, max(left, 0.1)) if idempotent else max(left, 0.1))
            if future.done() and future.result() is not None:
                return future.result()
            client.remove_pending_request(future)
            if not idempotent or time.monotonic() - start >= timeout_s:
                raise BridgeModalError(f"service {name!r}: no answer within {timeout_s:g} s")


def call_trigger(name: str, timeout_s: float = 10.0) -> tuple[bool, str]:
    """Call a std_srvs/Trigger service: (success, message)."""
    from std_srvs.srv import Trigger
    s = _Session()
    try:
        r = s.call(Trigger, name, Trigger.Request(), timeout_s)
    finally:
        s.close()
    return bool(r.success), str(r.message)


def lifecycle(node: str, transition: str, timeout_s: float = 10.0) -> tuple[bool, str]:
    """Ask managed node ``node`` (its full name, e.g. /bridge_modal_monitor) for
    ``transition`` (configure, activate, deactivate, cleanup, shutdown) or its state
    ("get"): (success, the state after)."""
    node = node if node.startswith("/") else "/" + node
    if transition != "get" and transition not in TRANSITIONS:
        raise BridgeModalError(f"transition: expected get or one of {', '.join(TRANSITIONS)}, "
                               f"got {transition!r}")
    s = _Session()
    try:
        return _lifecycle(s, node, transition, timeout_s)
    finally:
        s.close()


def _lifecycle(s: _Session, node: str, transition: str, timeout_s: float
               ) -> tuple[bool, str]:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    def get() -> str:
        r = s.call(GetState, f"{node}/get_state", GetState.Request(), timeout_s,
                   idempotent=True)
        return str(r.current_state.label)

    state = get()
    if transition == "get":
        return True, state
    key = TRANSITIONS[transition] or {"unconfigured": "TRANSITION_UNCONFIGURED_SHUTDOWN",
                                      "inactive": "TRANSITION_INACTIVE_SHUTDOWN",
                                      "active": "TRANSITION_ACTIVE_SHUTDOWN"}.get(state)
    if key is None:
        return False, state
    req = ChangeState.Request()
    req.transition.id = getattr(Transition, key)
    deadline = time.monotonic() + timeout_s
    while True:
        # In slices: a request lost whole is asked again (below) well before the deadline.
        attempt_s = max(1.0, min(SLICE_S, deadline - time.monotonic()))
        try:
            ok = bool(s.call(ChangeState, f"{node}/change_state", req, attempt_s).success)
        except BridgeModalError:
            # Unanswered. A request sent in the discovery gap is either carried out with its
            # answer lost, or lost whole (seen on a loaded machine): the state says which,
            # once a transition under way (configuring, activating, …) has ended; a request
            # that changed nothing is asked again while time is left.
            after = get()
            while after.endswith("ing") and time.monotonic() < deadline:
                time.sleep(0.5)
                after = get()
            if after == state and time.monotonic() < deadline:
                continue
            return after == TARGETS[transition] and after != state, after
        return ok, get()
