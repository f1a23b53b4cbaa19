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

"""Trajectory plots (matplotlib imported lazily: the metrics never need it)."""

from brightvo_core.fileio import atomic_output
import numpy as np


def save_png(fig, path):
    """Write a matplotlib figure as PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    with atomic_output(path) as tmp:
        fig.savefig(tmp, format='png')
    plt.close(fig)


def top_view_axes(positions):
    """Pick the two axes the path spreads over most: x-y for REP-103 odom, x-z for KITTI."""
    spans = np.ptp(np.asarray(positions), axis=0)
    return tuple(sorted(np.argsort(spans)[-2:]))


def plot_top_view(est_aligned, ref, errors_m, path, title):
    """Top view of reference and aligned estimate, the estimate coloured by position error."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    a, b = top_view_axes(ref.positions)
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    ax.plot(ref.positions[:, a], ref.positions[:, b], '--', color='0.3', lw=1.2,
            label='reference')
    points = ax.scatter(est_aligned.positions[:, a], est_aligned.positions[:, b],
                        c=np.asarray(errors_m), s=3, cmap='viridis', label='estimate')
    fig.colorbar(points, ax=ax, label='position error (m)')
    ax.plot(ref.positions[0, a], ref.positions[0, b], 'ko', ms=5, label='start')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel(f'{"xyz"[a]} (m)')
    ax.set_ylabel(f'{"xyz"[b]} (m)')
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    save_png(fig, path)
