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
vo_node soak: a long simulated drive through the node, for memory growth and IMU loss.

    python benchmarks/node_soak.py --duration 600 --loops 6 --rate 4 --out runs/soak

Simulates one drive (monocular, small images, 200 Hz IMU; kept in OUT for the next run),
starts vo_node as users do and replays the drive into it ``--loops`` times (the clock jumps
back at each loop and the estimator resets, as on a looped bag) faster than real time,
sampling the node's resident memory every few seconds. The simulator's world map grows with
the drive's extent (a 3600 s drive needs more than 15 GB), hence loops of a shorter one.
Prints the median RSS of the first and the last quarter of the sensor time and their ratio
(goal: within 10 %), the IMU messages published against those the node counted (goal: none
lost), frames dropped, and writes soak.png (RSS over sensor time) and soak.json.
"""

import argparse
import json
from pathlib import Path
import signal
import sys
import threading
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _harness():
    """Return the node tests' helpers (vo_node as a process, a collector node)."""
    sys.path.insert(0, str(ROOT / 'test' / 'ros'))
    import node_harness

    return node_harness


def simulated_drive(out, duration_s, scale):
    from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
    from tqdm import tqdm

    bag = out / 'drive' / 'sim.mcap'
    if bag.exists():
        return bag
    spec = SimulationSpec('day', duration_s, seed=7, scale=scale, compress=True, stereo=False)
    total = int(duration_s * spec.camera_hz)
    with tqdm(total=total, unit='frame', desc='simulate the soak drive') as bar:
        simulate(spec, out / 'drive', progress=lambda n: bar.update(n - bar.n), overwrite=True)
    return bag


def rss_mb(pid):
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


class MemorySampler:
    """Samples a process's RSS with the replay's sensor time, on a thread of its own."""

    def __init__(self, pid, period_s):
        self.pid, self.period_s = pid, period_s
        self.sensor_s = 0.0
        self.samples = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.wait(self.period_s):
            self.samples.append((self.sensor_s, rss_mb(self.pid)))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def soak(bag, frontend, rate, period_s, loops):
    from brightvo_core.datasets.rosbag import BagReader
    from brightvo_ros.play import Player, PlayOptions

    h = _harness()
    domain = h.new_domain()
    # without /path: a soak's path messages hold up to path_max_length poses each, and
    # decoding and keeping every one of them grew this process past 20 GB and stalled the
    # player (which then lost IMU samples in bursts)
    collector = h.Collector(domain, paths=False)
    node = h.NodeProcess(domain, {'frontend': frontend, 'stereo': False},
                         params_file=ROOT / 'config' / 'sim.yaml')
    imu_published = [0]
    try:
        collector.wait_ready()
        with BagReader(bag) as reader, MemorySampler(node.process.pid, period_s) as memory:
            start_ns, duration_s = reader.start_time_ns, reader.duration_ns * 1e-9
            loop = [0, 0.0]  # loops done, the last stamp's offset

            def on_publish(topic, t_ns):
                offset = (t_ns - start_ns) * 1e-9
                loop[0] += offset < loop[1] - 1.0  # the stamps went back: the next loop
                loop[1] = offset
                memory.sensor_s = loop[0] * duration_s + offset
                imu_published[0] += topic == '/imu/data'

            player = Player(collector.node, PlayOptions(rate=rate, loops=loops, wait_for=(
                '/camera/image_raw/compressed', '/imu/data')), on_publish=on_publish,
                log=lambda line: print(line, file=sys.stderr))
            player.prepare(reader.topics)
            player.wait_for_subscribers()
            player.play(reader)
            time.sleep(3.0)
        diagnostics = dict(collector.diagnostics)
    finally:
        died = node.process.poll()  # before the stop: an exit of its own is a finding
        node.stop(signal.SIGINT)
        collector.close()
    diagnostics['_exit_before_stop'] = died
    diagnostics['_node_output'] = node.text[-20_000:]
    return memory.samples, imu_published[0], diagnostics


def summarise(samples, imu_published, diagnostics, rate):
    t = np.array([s for s, _ in samples])
    rss = np.array([m for _, m in samples])
    end = t.max()
    first = float(np.median(rss[t <= end / 4]))
    last = float(np.median(rss[t >= 3 * end / 4]))
    imu_in = int(diagnostics.get('imu messages in', 0))
    return {'sensor_s': float(end), 'rate': rate, 'rss_first_quarter_mb': first,
            'rss_last_quarter_mb': last, 'rss_ratio': last / first,
            'rss_max_mb': float(rss.max()), 'imu_published': imu_published,
            'imu_received': imu_in, 'imu_lost': imu_published - imu_in,
            'frames_in': int(diagnostics.get('images in', 0)),
            'frames_dropped': int(diagnostics.get('frames dropped (busy)', 0)),
            'estimates_out': int(diagnostics.get('estimates out', 0)),
            'resets': int(diagnostics.get('pipeline resets', 0))}


def plot(samples, path, summary):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot([s / 60 for s, _ in samples], [m for _, m in samples])
    ax.set_xlabel('sensor time (min)')
    ax.set_ylabel('vo_node resident memory (MB)')
    ax.set_title(f'vo_node soak: last/first quarter RSS x{summary["rss_ratio"]:.3f}, '
                 f'IMU lost {summary["imu_lost"]}')
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main(argv=None):
    from brightvo_core.fileio import write_text_atomic

    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0,
                        help='seconds of the simulated drive (default 600)')
    parser.add_argument('--loops', type=int, default=6, help='replays of it (default 6)')
    parser.add_argument('--rate', type=float, default=4.0, help='replay rate (default 4)')
    parser.add_argument('--scale', type=float, default=0.2, help='image scale (default 0.2)')
    parser.add_argument('--frontend', default='geometric')
    parser.add_argument('--period', type=float, default=5.0, help='RSS sampling period, s')
    parser.add_argument('--out', default='runs/soak')
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bag = simulated_drive(out, args.duration, args.scale)
    samples, imu_published, diagnostics = soak(bag, args.frontend, args.rate, args.period,
                                               args.loops)
    summary = summarise(samples, imu_published, diagnostics, args.rate)
    write_text_atomic(out / 'soak.json', json.dumps(
        {'summary': summary, 'diagnostics': diagnostics, 'samples': samples}, indent=1) + '\n')
    plot(samples, out / 'soak.png', summary)
    if diagnostics['_exit_before_stop'] is not None:
        print(f'vo_node EXITED during the soak (code {diagnostics["_exit_before_stop"]}); its '
              f'last output is in {out}/soak.json (_node_output):\n'
              + diagnostics['_node_output'][-3000:])
    for key, value in summary.items():
        print(f'{key:<22} {value:.3f}' if isinstance(value, float) else f'{key:<22} {value}')
    flat = abs(summary['rss_ratio'] - 1.0) <= 0.10
    print(f'memory {"flat" if flat else "NOT flat"} within 10 %; '
          f'{"no IMU lost" if summary["imu_lost"] == 0 else "IMU LOST"}; plot {out}/soak.png')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
