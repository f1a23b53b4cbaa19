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
``brightvo_play BAG``: replay a ROS 2 bag into the ROS graph in real time, with rclpy only.

``ros2 bag play`` (rosbag2) is not among the Jazzy wheels on PyPI; this is what a venv with
those wheels replays the sample bags with, and what the node tests and the latency benchmark
drive the node with. Each message goes out as recorded (its CDR bytes), at its recording time
divided by ``--rate``; ``--clock`` publishes /clock (for ``use_sim_time``), ``--raw`` turns
CompressedImage topics into sensor_msgs/Image on the topic without ``/compressed``. Topics of a
type this Python cannot import (tf2_msgs without a ROS install) are left out, with a warning.

``--pace TOPIC`` closes the loop on the node: each image with a new stamp is held until a
message on TOPIC with the stamp of the image before it has come (vo_node's ``~/frames``), or a
timeout passed, so a machine slower than the camera replays every frame through the node
instead of the node dropping them. Everything between two images (IMU, camera_info) still goes
out at its recorded time.
"""

import argparse
import collections
import dataclasses
import sys
import time

from brightvo_core.datasets.messages import compressed_image_from_msg, stamp_to_ns
from brightvo_core.datasets.rosbag import BagReader
from brightvo_core.errors import BrightVOError
from brightvo_ros.conversions import message_class, rclpy_encoder
import numpy as np

_COMPRESSED = 'sensor_msgs/msg/CompressedImage'
_IMAGE_TYPES = (_COMPRESSED, 'sensor_msgs/msg/Image')
# a paced image waits for its predecessor's answer this many times the median answer delay,
# once that is longer than --pace-timeout (a keyframe or an alignment try is several frames'
# work)
_PACE_TIMEOUT_MEDIANS = 4.0


@dataclasses.dataclass(frozen=True)
class PlayOptions:
    """How to replay; the defaults replay everything once, in real time, reliable."""

    rate: float = 1.0
    clock: bool = False
    reliability: str = 'reliable'
    raw_images: bool = False
    exclude: tuple = ()       # topic prefixes to leave out
    loops: int = 1            # > 1: the bag again from its start (time jumps back)
    duration_s: float = 0.0   # > 0: only this much of the bag (from its start)
    wait_for: tuple = ()      # topics that must have a subscriber before playing
    wait_timeout_s: float = 30.0
    pace: str = ''            # topic whose stamped answers pace the images (Pacer)
    pace_timeout_s: float = 0.5  # least wait for an answer (frames the node answers not)


class Player:
    """Publishes one bag's messages on a node; ``on_publish(topic, t_ns)`` sees each one."""

    def __init__(self, node, options, on_publish=None, log=print):
        self.node = node
        self.options = options
        self.on_publish = on_publish
        self.log = log
        self.encoder = rclpy_encoder()
        self.published = 0
        self._publishers = {}
        self._clock = None
        if options.clock:
            self._clock = node.create_publisher(message_class('rosgraph_msgs/msg/Clock'),
                                                '/clock', 10)
        self.pacer = None  # made by play(), once the answers' topic has a publisher

    def _qos(self):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        reliability = {'reliable': ReliabilityPolicy.RELIABLE,
                       'best_effort': ReliabilityPolicy.BEST_EFFORT}[self.options.reliability]
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=reliability)

    def _out_topic(self, topic, msgtype):
        """Return (published topic, published type) of a bag topic, or None to leave it out."""
        if any(topic.startswith(prefix) for prefix in self.options.exclude):
            return None
        if self.options.raw_images and msgtype == _COMPRESSED and topic.endswith('/compressed'):
            return topic[:-len('/compressed')], 'sensor_msgs/msg/Image'
        return topic, msgtype

    def prepare(self, topics):
        """Create a publisher per bag topic; returns the topics left out and why."""
        left_out = {}
        for topic, (msgtype, _) in sorted(topics.items()):
            out = self._out_topic(topic, msgtype)
            if out is None:
                left_out[topic] = 'excluded'
                continue
            try:
                cls = message_class(out[1])
            except ValueError as err:
                left_out[topic] = str(err)
                continue
            self._publishers[topic] = (self.node.create_publisher(cls, out[0], self._qos()),
                                       out[1] != msgtype)
        return left_out

    def wait_for_subscribers(self):
        """Block until every topic in ``wait_for`` has a matched subscriber (or time is up)."""
        deadline = time.monotonic() + self.options.wait_timeout_s
        waiting = list(self.options.wait_for)
        while waiting and time.monotonic() < deadline:
            waiting = [t for t in waiting if self._matched(t) == 0]
            time.sleep(0.05)
        if waiting:
            raise BrightVOError(f'no subscriber on {", ".join(waiting)} after '
                                f'{self.options.wait_timeout_s:.0f} s')

    def _matched(self, topic):
        for bag_topic, (publisher, _) in self._publishers.items():
            if publisher.topic_name == topic or bag_topic == topic:
                return publisher.get_subscription_count()
        return self.node.count_subscribers(topic)

    def play(self, bag):
        """Publish every message of an open BagReader, paced; returns the count."""
        topics = list(self._publishers)
        if self.options.pace and self.pacer is None:
            self.pacer = Pacer(self.node, self.options.pace, self.options.pace_timeout_s,
                               self.options.wait_timeout_s)
        for loop in range(self.options.loops):
            self._play_once(bag, topics, loop)
        if self.pacer is not None:
            self.pacer.wait_for_answer()  # the last image's: the node is done on return
        return self.published

    def _play_once(self, bag, topics, loop):
        if self.pacer is not None:
            self.pacer.new_loop()
        start_wall = time.monotonic()
        start_bag = bag.start_time_ns
        end_ns = (start_bag + int(self.options.duration_s * 1e9) if self.options.duration_s > 0
                  else None)
        last_report = start_wall
        for topic, msgtype, log_t_ns, raw in bag.raw_messages(topics):
            if end_ns is not None and log_t_ns > end_ns:
                break
            due = start_wall + (log_t_ns - start_bag) * 1e-9 / self.options.rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            msg = None  # deserialised only where needed, and then once
            if self.pacer is not None and msgtype in _IMAGE_TYPES:
                msg = bag.deserialize(raw, msgtype)
                # held past its time: what follows is late by as much
                start_wall += self.pacer.hold(stamp_to_ns(msg.header.stamp))
            self._publish(bag, topic, msgtype, log_t_ns, raw, msg)
            if time.monotonic() - last_report > 5.0:
                last_report = time.monotonic()
                self.log(f'brightvo_play: loop {loop + 1}/{self.options.loops}, '
                         f'{(log_t_ns - start_bag) * 1e-9:.1f} s of '
                         f'{bag.duration_ns * 1e-9:.1f} s, {self.published} messages')

    def _publish(self, bag, topic, msgtype, log_t_ns, raw, msg=None):
        if self._clock is not None:
            self._publish_clock(log_t_ns)
        publisher, convert = self._publishers[topic]
        if convert:  # CompressedImage -> Image: decoded here, so the node gets raw pixels
            msg = bag.deserialize(raw, msgtype) if msg is None else msg
            frame = compressed_image_from_msg(msg)
            publisher.publish(self.encoder.image(frame))
        else:
            publisher.publish(raw)
        self.published += 1
        if self.on_publish is not None:
            self.on_publish(topic, log_t_ns)

    def _publish_clock(self, t_ns):
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        clock = message_class('rosgraph_msgs/msg/Clock')()
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        self._clock.publish(clock)


class Pacer:
    """
    Holds each image with a new stamp until the node answered the image before it.

    An answer is a message on ``topic`` with the image's stamp: any stamped type (or a
    std_msgs/Header: vo_node's ``~/frames`` answers every image, estimated or not; its
    ``odom`` only those with an estimate). It spins ``node`` itself (a node no executor
    spins yet). An image left unanswered costs a timeout: ``timeout_s``, or more once the
    answers take long (any answer's delay counts: a node working through a backlog answers
    late, and the timeout grows to fit).
    """

    def __init__(self, node, topic, timeout_s, wait_s=30.0):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.timeout_s = timeout_s
        self.timeouts = 0
        self._sent = collections.OrderedDict()  # stamp -> monotonic time it went out
        self._answered_ns = None  # the newest stamp answered since the loop began
        self._delays_s = collections.deque(maxlen=50)  # image out -> its answer
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(self._answer_type(node, topic, wait_s), topic,
                                 self._on_answer, qos)
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)

    @staticmethod
    def _answer_type(node, topic, wait_s):
        """Wait for a publisher on ``topic``; returns its message class."""
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            types = dict(node.get_topic_names_and_types()).get(topic)
            if types and node.count_publishers(topic):
                return message_class(types[0])
            time.sleep(0.05)
        raise BrightVOError(f'--pace: no publisher on {topic} after {wait_s:.0f} s')

    def _on_answer(self, msg):
        stamp = stamp_to_ns(getattr(msg, 'header', msg).stamp)  # stamped, or a Header
        sent = self._sent.pop(stamp, None)
        if sent is None:
            return  # an answer from before a loop's start, or one we did not send
        self._delays_s.append(time.monotonic() - sent)
        self._answered_ns = max(stamp, self._answered_ns or stamp)

    def new_loop(self):
        """Start the bag again: the last image is answered, the first waits for nothing."""
        self.wait_for_answer()
        self._sent.clear()
        self._answered_ns = None

    def hold(self, stamp_ns):
        """Wait until the previous image is answered (or timed out); returns the seconds held."""
        if stamp_ns in self._sent:  # stereo: the pair's other image
            return 0.0
        waited = self.wait_for_answer()
        self._sent[stamp_ns] = time.monotonic()
        while len(self._sent) > 1000:  # never answered: forgotten
            self._sent.popitem(last=False)
        return waited

    def wait_for_answer(self):
        """Spin until the last image out is answered or the timeout passes; returns seconds."""
        started = time.monotonic()
        if not self._sent:
            return 0.0
        last = next(reversed(self._sent))
        deadline = started + self._timeout()
        self._executor.spin_once(timeout_sec=0.0)
        while self._answered_ns is None or self._answered_ns < last:
            if time.monotonic() >= deadline:
                self.timeouts += 1
                break
            self._executor.spin_once(timeout_sec=0.005)
        return time.monotonic() - started

    def _timeout(self):
        if not self._delays_s:
            return self.timeout_s
        return max(self.timeout_s, _PACE_TIMEOUT_MEDIANS * float(np.median(self._delays_s)))


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='brightvo_play', description='Replay a ROS 2 bag (.mcap, .db3 or folder) in real '
                                          'time with rclpy (no rosbag2 needed).')
    parser.add_argument('bag')
    parser.add_argument('--rate', type=float, default=1.0, help='playback rate (default 1)')
    parser.add_argument('--clock', action='store_true', help='publish /clock (use_sim_time)')
    parser.add_argument('--qos', choices=('reliable', 'best_effort'), default='reliable',
                        help='reliability of the publishers (default reliable)')
    parser.add_argument('--raw', action='store_true',
                        help='publish CompressedImage topics as sensor_msgs/Image')
    parser.add_argument('--exclude', nargs='*', default=[], metavar='PREFIX',
                        help='leave out topics starting with these')
    parser.add_argument('--loop', type=int, default=1, help='play the bag this many times')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='play only the first DURATION s of the bag')
    parser.add_argument('--wait-for', nargs='*', default=[], metavar='TOPIC',
                        help='wait until these topics have a subscriber before playing')
    parser.add_argument('--pace', default='', metavar='TOPIC',
                        help='hold each image until the node answered the one before it on '
                             'this topic (a message with its stamp: /vo_node/frames of '
                             'vo_node answers every image; no frame dropped on a slow machine)')
    parser.add_argument('--pace-timeout', type=float, default=0.5, metavar='S',
                        help=f'least wait for an answer (default 0.5 s; '
                             f'{_PACE_TIMEOUT_MEDIANS:g} times the median answer time once '
                             f'that is longer)')
    args = parser.parse_args(argv)
    if args.rate <= 0 or args.loop < 1 or args.pace_timeout <= 0:
        parser.error('--rate and --pace-timeout must be > 0 and --loop >= 1')
    return args, PlayOptions(args.rate, args.clock, args.qos, args.raw, tuple(args.exclude),
                             args.loop, args.duration, tuple(args.wait_for), pace=args.pace,
                             pace_timeout_s=args.pace_timeout)


def main(argv=None):
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args, options = parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = rclpy.create_node('brightvo_play')
    code = 0
    try:
        with BagReader(args.bag, on_error='skip') as bag:
            player = Player(node, options, log=lambda line: print(line, flush=True))
            for topic, why in player.prepare(bag.topics).items():
                print(f'brightvo_play: {topic} left out: {why}', file=sys.stderr)
            player.wait_for_subscribers()
            count = player.play(bag)
        print(f'brightvo_play: {count} messages published', flush=True)
        if player.pacer is not None:
            print(f'brightvo_play: {player.pacer.timeouts} images went on without an answer '
                  f'on {options.pace}', flush=True)
    except BrightVOError as err:
        print(f'brightvo_play: {err}', file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        code = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
