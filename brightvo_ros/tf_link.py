# Copyright 2026 The brightvo authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The node's TF: a broadcaster and a one-time extrinsics lookup, or a clear "off".

tf2_ros comes with a ROS 2 install, not with the Jazzy wheels on PyPI (rclpy and the message
packages only). Where it cannot be imported the node still runs: extrinsics come from its
parameters, odometry and path are published without TF, and diagnostics say why.
"""

from brightvo_core.geometry import make_transform, rotation_from_quat_xyzw

try:
    import tf2_ros
    TF2_MISSING = None
except ImportError as err:  # the PyPI wheels: no tf2_ros
    tf2_ros = None
    TF2_MISSING = f'tf2_ros not importable ({err})'


class TfLink:
    """TF for one node; every method is a no-op (or None) where tf2_ros is missing."""

    def __init__(self, node, publish, listen):
        self.available = tf2_ros is not None
        self.broadcaster = None
        self._listener = None
        if not self.available:
            return
        self.broadcaster = tf2_ros.TransformBroadcaster(node) if publish else None
        if listen:
            self._buffer = tf2_ros.Buffer()
            # its own thread: the one-time lookup at start must not starve the /tf_static
            # callback of the node's executor
            self._listener = tf2_ros.TransformListener(self._buffer, node, spin_thread=True)

    @property
    def publishing(self):
        return self.broadcaster is not None

    def status(self, requested):
        """One line for diagnostics: is TF published, and if not, why."""
        if self.publishing:
            return 'on'
        if not requested:
            return 'off (publish_tf false)'
        return f'off ({TF2_MISSING})'

    def send(self, transform_stamped):
        if self.broadcaster is not None:
            self.broadcaster.sendTransform(transform_stamped)

    def lookup(self, parent, child, timeout_s):
        """Return T_parent_child (4x4) from TF; raises LookupError when there is none."""
        if self._listener is None:
            raise LookupError(TF2_MISSING or 'TF listener off')
        from rclpy.duration import Duration
        from rclpy.time import Time

        try:
            tf = self._buffer.lookup_transform(parent, child, Time(),
                                               timeout=Duration(seconds=timeout_s))
        except Exception as err:  # tf2 raises several lookup exception types
            raise LookupError(str(err)) from err
        t, q = tf.transform.translation, tf.transform.rotation
        return make_transform(rotation_from_quat_xyzw([q.x, q.y, q.z, q.w]), [t.x, t.y, t.z])

    def close_listener(self):
        """
        Stop listening: the lookup is done once, at start.

        The listener's spin thread (not a daemon) must end before rclpy shuts down, or it
        raises there and holds the process open.
        """
        listener, self._listener = self._listener, None
        if listener is None:
            return
        executor = getattr(listener, 'executor', None)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        thread = getattr(listener, 'dedicated_listener_thread', None)
        if thread is not None:
            thread.join(1.0)
        listener.unregister()
