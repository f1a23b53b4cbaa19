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

"""``brightvo_play --pace``: each image waits for the answer to the one before it."""

import threading
import time

from node_harness import image_stamps, new_domain, play, ROOT, stamp_ns
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy (ROS 2 Jazzy) is not installed here; '
                                            'this test runs where ROS 2 or its wheels are')

DAY = ROOT / 'bags' / 'sim_day.mcap'
ANSWER_AFTER_S = 0.25  # slower than the bag's 10 Hz camera
UNANSWERED = 5         # the image the slow node never answers


class SlowNode:
    """Answers each image on /answers ANSWER_AFTER_S after it came, except one."""

    def __init__(self, domain):
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import CompressedImage

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('slow_node', context=self.context)
        self.images, self.answered = [], {}  # (stamp, arrival); stamp -> answer time
        self.node.create_subscription(CompressedImage, '/camera/image_raw/compressed',
                                      self._on_image, 100)
        self.publisher = self.node.create_publisher(Odometry, '/answers', 100)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _on_image(self, msg):
        self.images.append((stamp_ns(msg.header.stamp), time.monotonic()))
        if len(self.images) != UNANSWERED:
            threading.Timer(ANSWER_AFTER_S, self._answer, (msg.header.stamp,)).start()

    def _answer(self, stamp):
        from nav_msgs.msg import Odometry

        msg = Odometry()
        msg.header.stamp = stamp
        self.answered[stamp_ns(stamp)] = time.monotonic()
        self.publisher.publish(msg)

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_paced_replay_holds_each_image_until_the_one_before_is_answered():
    domain = new_domain()
    slow = SlowNode(domain)
    try:
        started = time.monotonic()
        out = play(domain, DAY, '--duration', '2', '--exclude', '/camera/right', '/imu',
                   '--wait-for', '/camera/image_raw/compressed',
                   '--pace', '/answers', '--pace-timeout', '0.5')
        took_s = time.monotonic() - started
    finally:
        slow.close()
    stamps = [stamp for stamp, _ in slow.images]
    assert stamps == image_stamps(DAY, 2.0), out
    assert '1 images went on without an answer' in out, out
    # in real time the frames take 2 s; held for their answers, each but the first waits
    assert took_s > (len(stamps) - 1) * ANSWER_AFTER_S
    for (before, _), (_, arrived) in zip(slow.images[:-1], slow.images[1:], strict=True):
        if before in slow.answered:
            assert arrived >= slow.answered[before], 'an image went out before its answer'
