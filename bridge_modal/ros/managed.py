"""The managed (lifecycle) variant of the monitor, executable ``managed_monitor``: the same
node, topics and parameters as ``modal_monitor``, brought up by a lifecycle manager.

Production stacks start nodes unconfigured and drive them through the standard lifecycle
services (``~/change_state``, ``~/get_state``, ...; ``ros2 lifecycle set``):

* **configure** validates the parameters and loads the vehicle classes and the baseline; an
  invalid parameter fails the transition with its reason in the log, and the node stays
  unconfigured (fix it with ``ros2 param set`` and configure again);
* **activate** starts the work: subscriptions, services, publishers, the heartbeat, the
  recording and the solver thread. A node activated again after a deactivation records beside
  its first file (``NAME.2.mcap``, ...), never over it;
* **deactivate** stops and releases all of that; the recording is closed with its footer (a
  readable file); traffic, predictions and the health state are kept;
* **cleanup** drops the state; **shutdown** does whatever of the above is still to do.

While inactive the node publishes nothing, not even /diagnostics: a lifecycle manager, not the
status aggregator, reports an inactive node.
"""

from __future__ import annotations

from typing import Sequence

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from bridge_modal.errors import BridgeModalError
from bridge_modal.ros.node import NODE_NAME, PARAMETERS, MonitorWork


class ManagedModalMonitor(MonitorWork, LifecycleNode):
    """``bridge_modal_monitor`` as a lifecycle node (see the module's text). Only the
    parameters exist until it is configured."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare()
        # The pinned rclpy handles a transition requested *by id* that the current state does
        # not offer by raising RCLError out of the service callback, which ends the node (and
        # leaves an active recording without its footer); by label it answers false. Answer
        # false by id too (lifecycle managers send ids).
        service = getattr(self, "_service_change_state", None)
        if service is not None:
            service.callback = self._guarded_change_state(service.callback)

    def _guarded_change_state(self, handler):
        def guarded(request, response):
            if not request.transition.label:
                offered = {t[0] for t in self._state_machine.available_transitions}
                if request.transition.id not in offered:
                    _, label = self._state_machine.current_state
                    self.get_logger().warning(
                        f"change_state: transition id {request.transition.id} is not "
                        f"available from state {label!r} (available: {sorted(offered)}); "
                        "refused")
                    response.success = False
                    return response
            return handler(request, response)
        return guarded

    def _transition(self, name: str, step) -> TransitionCallbackReturn:
        """Run one phase; a BridgeModalError fails the transition with one log line."""
        try:
            step()
        except BridgeModalError as exc:
            self.get_logger().error(f"{name} failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("configure", self._configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("activate", self._activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("deactivate", self._deactivate)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("cleanup", self._release)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition("shutdown", self._stop_all)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        # A callback raised something unforeseen: release everything and go back to
        # unconfigured, from where a manager can configure again.
        self._stop_all()
        return TransitionCallbackReturn.SUCCESS

    def _stop_all(self) -> None:
        self._deactivate()
        self._release()

    def destroy_node(self) -> None:
        self._deactivate()
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``managed_monitor``: starts unconfigured; exit 0 on
    SIGINT/SIGTERM/SIGHUP (an active node's recording is closed first)."""
    from bridge_modal.ros.runner import run_node, usage
    return run_node("managed_monitor", ManagedModalMonitor, argv,
                    usage("managed_monitor", __doc__, PARAMETERS))


if __name__ == "__main__":
    raise SystemExit(main())
