# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's managed-node transitions (a mixin of `controller_node.PrimaryController`).

configure: the model, the name claim, the publishers, the stream process (its planned state
and dynamics, never an effort command), the services, the warm-up. activate: the effort
commands start (`ControllerSession.activate`: with a measured topic from the first fresh
measured state, waited for up to measured_state_wait_s, else refused with the reason).
deactivate: a running motion is stopped (~/stop's deceleration, waited for), then the stream's
next sample sends the last command (effort_stop_command) and the effort commands cease; plans
are refused ("inactive") until the next activate, checks are answered. shutdown: the same
stop, then the stream ends and so does the process (exit 0). cleanup is refused: shut down and
start again. autostart (default): configure and activate at start, as `ros2 run` always did;
with a measured topic the activation waits (polled) for a measured state, WARN once after
MEASURED_WARN_S.
"""
import threading
import time

from rclpy.exceptions import InvalidHandle
from rclpy.lifecycle import TransitionCallbackReturn

from ..control.parameters import ConfigError
from ..core.errors import PlanRejected
from . import name_claim
from .node_main import try_shutdown

ACTIVATION_POLL_S = 0.05       # autostart with a measured topic: how often one is looked for
MEASURED_WARN_S = 5.0          # autostart: no measured state held this long: one WARN
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class StreamStartError(RuntimeError):
    """The stream process could not be started."""


class ControllerLifecycle:
    """The transitions of the controller node (see the module docstring)."""

    def _autostart(self):
        """Configure (a failure raised as at any start: one line, its exit code), activate."""
        self._autostarting = True
        if self.trigger_configure() != SUCCESS:
            # Gone at once (its rosout publisher, its name): main() may run again in-process.
            self.destroy_node()
            raise self._configure_failure
        self._autostarting = False
        if self.measured is None:
            self.trigger_activate()
            return
        self._inactive_since = time.monotonic()
        self._activation = self.create_timer(ACTIVATION_POLL_S, self._try_activate)

    def _try_activate(self):
        """Autostart with a measured topic: activate once a measured state came."""
        try:
            with self._state_machine:      # not freed under the transition (destroy_node)
                self._activate_if_measured()
        except InvalidHandle:
            return                         # the node is being destroyed

    def _activate_if_measured(self):
        """Activate when a measured state came (WARN once when none came for long)."""
        if self.session.active or self._lifecycle_label() != 'inactive':
            self._activation.cancel()
            return
        try:
            self.session.measured_q()          # fresh and well stamped, else not yet
            fresh = True
        except PlanRejected:
            fresh = False
        # The poll is the wait: on_activate must not block the node's callbacks for
        # measured_state_wait_s at every tick of this timer (plans went unanswered).
        self._polling = True
        try:
            done = fresh and self.trigger_activate() == SUCCESS
        finally:
            self._polling = False
        if done:
            self._activation.cancel()
        elif (self._inactive_since is not None
              and time.monotonic() - self._inactive_since > MEASURED_WARN_S):
            self._inactive_since = None   # said once
            self.get_logger().warning(f'{self.session.inactive_reason()}; still none after '
                                      f'{MEASURED_WARN_S:g} s')

    def destroy_node(self):
        """
        Destroy the node and its lifecycle state machine.

        rclpy's LifecycleNode (7.1) leaves the state machine, which holds the node's handle,
        and with it the context's DDS participant: the node stayed in the ROS graph after it
        was destroyed (a second controller of the name in the same process was refused).
        """
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def _lifecycle_label(self):
        """
        Return the label of the current lifecycle state ('unconfigured', 'active', ...).

        Held while read (a timer's callback can still run as the node is destroyed: reading a
        freed state machine crashed the process); 'finalized' once it is gone.
        """
        try:
            with self._state_machine:
                return self._state_machine.current_state[1]
        except InvalidHandle:
            return 'finalized'

    def on_configure(self, state):
        """Build everything but the effort commands; FAILURE with the reason logged."""
        if getattr(self, '_configure_failure', None) is not None:
            self.get_logger().error('configure refused: it failed before '
                                    f'({self._configure_failure}): start the node again')
            return FAILURE
        try:
            self._configure_now()
        except (ConfigError, StreamStartError) as exc:
            self._configure_failure = exc
            self._release()
            if not getattr(self, '_autostarting', False):
                self.get_logger().error(f'configure failed: {exc}')
            return FAILURE
        self._note_state('inactive')
        return SUCCESS

    def _note_state(self, state):
        """Write the lifecycle state into the name's lock file (a duplicate's refusal names it)."""
        if self._name_lock is not None:
            name_claim.note_state(self._name_lock, state)

    def on_activate(self, state):
        """Start the effort commands (from a fresh measured state, waited for)."""
        wait_s = (self.get_parameter('measured_state_wait_s').value
                  if self.measured and not getattr(self, '_polling', False) else 0.0)
        deadline = time.monotonic() + wait_s
        while True:
            busy, text = self.session.activate()
            if not busy:
                self.get_logger().info(text)
                self._note_state('active')
                return SUCCESS
            if time.monotonic() >= deadline or self.stopping.is_set():
                self.get_logger().error(f'activate refused: {busy}')
                return FAILURE
            time.sleep(0.02)

    def on_deactivate(self, state):
        """Stop a running motion, then the effort commands (the last command sent)."""
        self._stop_motion()
        busy, text = self.session.deactivate()
        if busy:
            self.get_logger().error(f'deactivate refused: {busy}')
            return FAILURE
        self.get_logger().info(text)
        self._note_state('inactive')
        return SUCCESS

    def on_cleanup(self, state):
        """Refused: a configured controller is not torn down in place."""
        self.get_logger().error('cleanup is not supported: shut the node down '
                                '(ros2 lifecycle set NODE shutdown) and start it again')
        return FAILURE

    def on_shutdown(self, state):
        """Stop a running motion, end the stream and the process (exit 0)."""
        self.stop()
        # After the answer to the transition went out: then spin ends, and the process.
        threading.Timer(0.2, try_shutdown, (self.context,)).start()
        return SUCCESS
