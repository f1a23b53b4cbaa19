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
vo_node latency through the real ROS graph: image published -> its odometry received.

    python benchmarks/node_latency.py [BAG] [--frontends geometric tracks brightvo] [--rate 1]

vo_node runs as users start it (its console script, its own process, config/sim.yaml); this
process replays the bag (brightvo_ros.play.Player) and listens to ``/odom``, so publish and
receive times come from one clock. Per front end: median / p90 / p99 latency in ms, odometry
per image, frames/s, and the node's own counters (frames dropped, IMU messages in). Needs
rclpy (the Jazzy wheels of requirements-ros.txt). Goal: geometric p99 <= 50 ms on the day bag.
"""

import argparse
import json
from pathlib import Path
import signal
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _harness():
    """Return the node tests' helpers (vo_node as a process, a collector node)."""
    sys.path.insert(0, str(ROOT / 'test' / 'ros'))
    import node_harness

    return node_harness


LEFT = ('/camera/image_raw/compressed', '/camera/image_raw')


def measure(bag, frontend, rate):
    """Replay ``bag`` into a fresh vo_node; returns the figures of one front end."""
    from brightvo_core.datasets.rosbag import BagReader
    from brightvo_ros.play import Player, PlayOptions
    from nav_msgs.msg import Odometry

    h = _harness()
    domain = h.new_domain()
    collector = h.Collector(domain)
    received = {}
    collector.node.create_subscription(
        Odometry, '/odom',
        lambda m: received.setdefault(h.stamp_ns(m.header.stamp), time.perf_counter()), 1000)
    node = h.NodeProcess(domain, {'frontend': frontend}, params_file=ROOT / 'config' / 'sim.yaml')
    published = {}

    def on_publish(topic, t_ns):
        if topic in LEFT:
            published[t_ns] = time.perf_counter()

    try:
        collector.wait_ready()
        player = Player(collector.node, PlayOptions(rate=rate, wait_for=(LEFT[0],)),
                        on_publish=on_publish, log=lambda line: print(line, file=sys.stderr))
        with BagReader(bag) as reader:
            player.prepare(reader.topics)
            player.wait_for_subscribers()
            start = time.perf_counter()
            player.play(reader)
            elapsed = time.perf_counter() - start
        time.sleep(2.0)
        diagnostics = dict(collector.diagnostics)
    finally:
        node.stop(signal.SIGINT)
        collector.close()
    latency = np.array([(received[t] - published[t]) * 1e3 for t in published if t in received])
    return {
        'frontend': frontend, 'images': len(published), 'odometry': len(latency),
        'median_ms': float(np.median(latency)), 'p90_ms': float(np.percentile(latency, 90)),
        'p99_ms': float(np.percentile(latency, 99)), 'max_ms': float(latency.max()),
        'frames_per_s': len(latency) / elapsed,
        'frames_dropped': int(diagnostics.get('frames dropped (busy)', 0)),
        'imu_messages_in': int(diagnostics.get('imu messages in', 0)),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', nargs='?', default=str(ROOT / 'bags' / 'sim_day.mcap'))
    parser.add_argument('--frontends', nargs='+', default=['geometric', 'tracks', 'brightvo'])
    parser.add_argument('--rate', type=float, default=1.0, help='replay rate (default 1)')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    rows = []
    for frontend in args.frontends:
        print(f'node_latency: {frontend} on {args.bag} at {args.rate}x ...', file=sys.stderr)
        rows.append(measure(args.bag, frontend, args.rate))
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f'{"front end":<10} {"images":>6} {"odom":>5} {"median":>8} {"p90":>8} {"p99":>8} '
          f'{"max":>8} {"frames/s":>8} {"dropped":>7}')
    for r in rows:
        print(f'{r["frontend"]:<10} {r["images"]:>6} {r["odometry"]:>5} {r["median_ms"]:>6.1f}ms '
              f'{r["p90_ms"]:>6.1f}ms {r["p99_ms"]:>6.1f}ms {r["max_ms"]:>6.1f}ms '
              f'{r["frames_per_s"]:>8.1f} {r["frames_dropped"]:>7}')
    if len(rows) > 1:
        base = rows[0]
        for r in rows[1:]:
            print(f'{r["frontend"]} / {base["frontend"]}: median '
                  f'x{r["median_ms"] / base["median_ms"]:.2f}, '
                  f'p99 x{r["p99_ms"] / base["p99_ms"]:.2f}')
    geometric = next((r for r in rows if r['frontend'] == 'geometric'), None)
    if geometric is not None:
        verdict = 'meets' if geometric['p99_ms'] <= 50.0 else 'misses'
        print(f'geometric p99 {geometric["p99_ms"]:.1f} ms: {verdict} the 50 ms goal')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
