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
The evaluation suite's report: tables like the paper's, plots, and every figure as JSON.

DIR/report.md and DIR/report.html hold: ATE RMSE per sequence (a row per configuration, like
the paper's KITTI table), t_rel / r_rel per sequence (its RPE tables), the change from the day
sequence per condition, frames/s and per-stage timing, and the failed runs with their errors.
DIR/trajectories.png (top views, one panel per sequence) and DIR/error_vs_distance.png show
the same runs; DIR/results.json has every row. Quoted figures are labelled as such.
"""

import html
import math

from brightvo_core.fileio import write_text_atomic
import numpy as np


def track_of(result):
    """Aligned estimate and reference positions of one run, for the plots (None without GT)."""
    from brightvo_core.runner import aligned_track

    track = aligned_track(result)
    if track is None:
        return None
    aligned, ref, errors = track
    return {'est': aligned.positions, 'ref': ref.positions, 'distance_m': ref.distances_m,
            'error_m': errors}


def _number(value, digits=2):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    return f'{value:.{digits}f}'


def _columns(suite):
    return [(s.name, f'{s.name} ({s.condition})') for s in suite.sequences]


def _cell(rows, sequence, configuration, fmt):
    row = next((r for r in rows if r['sequence'] == sequence
                and r['configuration'] == configuration), None)
    if row is None:
        return ''
    if row.get('error'):
        return 'failed'
    if not row.get('n_poses'):
        return 'no estimate'
    text = fmt(row)
    # a figure over part of the sequence must say so: it is not comparable with a full run
    coverage = row['n_poses'] / max(row.get('frames') or row['n_poses'], 1)
    return text if coverage >= 0.9 else f'{text} ({coverage:.0%} of frames)'


def tables(suite, rows):
    """Return [(title, header, body rows, note)] for every table of the report."""
    columns = _columns(suite)
    names = [c.name for c in suite.configurations]
    ate = [[n] + [_cell(rows, s, n, lambda r: _number(r.get('ate_rmse_m'), 3))
                  for s, _ in columns] for n in names]
    ate += [[f'{q.get("system", "?")} (quoted: {q.get("source", "?")})'] +
            [_number(q.get('ate_rmse_m'), 3) if q.get('sequence') == s else ''
             for s, _ in columns] for q in suite.quoted if 'ate_rmse_m' in q]
    rel = [[n] + [_cell(rows, s, n, lambda r: f'{_number(r.get("kitti_t_rel_pct"))} / '
                                              f'{_number(r.get("kitti_r_rel_deg_per_100m"))}')
                  for s, _ in columns] for n in names]
    rel += [[f'{q.get("system", "?")} (quoted: {q.get("source", "?")})'] +
            [f'{_number(q.get("t_rel_pct"))} / {_number(q.get("r_rel_deg_per_100m"))}'
             if q.get('sequence') == s else '' for s, _ in columns]
            for q in suite.quoted if 't_rel_pct' in q]
    out = [('ATE RMSE (m, SE(3)-aligned)', ['configuration'] + [c for _, c in columns], ate,
            'measured by this run' + (', quoted rows are published figures, not measured'
                                      if suite.quoted else '')),
           ('KITTI t_rel (%) / r_rel (deg/100 m)', ['configuration'] + [c for _, c in columns],
            rel, 'n/a: the path is shorter than the shortest KITTI segment (100 m)')]
    degradation = _degradation(suite, rows, names)
    if degradation:
        out.append(degradation)
    out.append(_timing(rows))
    failed = [[r['sequence'], r['configuration'], r['error']] for r in rows if r.get('error')]
    if failed:
        out.append(('Failed runs', ['sequence', 'configuration', 'error'], failed, ''))
    return out


def _degradation(suite, rows, names):
    """ATE of each condition over the day sequence's ATE, per configuration."""
    day = next((s.name for s in suite.sequences if s.condition == 'day'), None)
    if day is None or len(suite.sequences) < 2:
        return None

    def ate(sequence, name):
        row = next((r for r in rows if r['sequence'] == sequence and r['configuration'] == name
                    and not r.get('error')), None)
        return row.get('ate_rmse_m') if row else None

    body = []
    for name in names:
        base = ate(day, name)
        body.append([name] + [_number(ate(s.name, name) / base) if base and ate(s.name, name)
                              else 'n/a' for s in suite.sequences])
    return (f'ATE relative to the day sequence ({day})', ['configuration'] +
            [c for _, c in _columns(suite)], body, '1.00 = as good as by day')


def _timing(rows):
    stages = sorted({k for r in rows for k in (r.get('stage_median_ms') or {})})
    body = [[r['sequence'], r['configuration'], _number(r.get('frames_per_s'), 1)] +
            [_number((r.get('stage_median_ms') or {}).get(k), 2) for k in stages]
            for r in rows if not r.get('error')]
    return ('Speed: frames/s and median ms per stage', ['sequence', 'configuration',
                                                        'frames/s'] + stages, body,
            'whole pass (decoding, front end, smoother) on this machine')


def markdown(suite, rows):
    lines = [f'# Evaluation suite: {suite.name}', '',
             f'{len(suite.sequences)} sequences x {len(suite.configurations)} configurations, '
             f'{sum(1 for r in rows if r.get("error"))} failed runs.', '']
    for title, header, body, note in tables(suite, rows):
        lines += [f'## {title}', '', '| ' + ' | '.join(header) + ' |',
                  '|' + '---|' * len(header)]
        lines += ['| ' + ' | '.join(str(c).replace('|', '/').replace('\n', ' ') for c in row)
                  + ' |' for row in body]
        lines += ['', f'_{note}_' if note else '', '']
    lines += ['![trajectories](trajectories.png)', '', '![error vs distance]'
              '(error_vs_distance.png)', '']
    return '\n'.join(lines)


def html_report(suite, rows):
    parts = [f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(suite.name)}'
             '</title><style>body{font-family:sans-serif;margin:2em}table{border-collapse:'
             'collapse}td,th{border:1px solid #999;padding:3px 8px;text-align:right}'
             'td:first-child{text-align:left}</style></head><body>',
             f'<h1>Evaluation suite: {html.escape(suite.name)}</h1>']
    for title, header, body, note in tables(suite, rows):
        parts.append(f'<h2>{html.escape(title)}</h2><table><tr>' +
                     ''.join(f'<th>{html.escape(h)}</th>' for h in header) + '</tr>')
        parts += ['<tr>' + ''.join(f'<td>{html.escape(str(c))}</td>' for c in row) + '</tr>'
                  for row in body]
        parts.append(f'</table><p><i>{html.escape(note)}</i></p>')
    parts.append('<img src="trajectories.png"><br><img src="error_vs_distance.png">'
                 '</body></html>')
    return '\n'.join(parts)


def plot(suite, tracks, path, kind):
    """One panel per sequence: top views (kind 'top') or error vs distance ('error')."""
    import matplotlib
    matplotlib.use('Agg')
    from brightvo_core.evaluation.plots import save_png, top_view_axes
    import matplotlib.pyplot as plt

    n = len(suite.sequences)
    cols = min(n, 3)
    fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(5 * cols, 4.2 * (
        (n + cols - 1) // cols)), dpi=100, squeeze=False)
    colours = plt.get_cmap('tab10')
    for ax, spec in zip(axes.flat, suite.sequences, strict=False):
        ax.set_title(f'{spec.name} ({spec.condition})')
        ax.grid(True, lw=0.3)
        runs = [(i, c.name, tracks.get((spec.name, c.name)))
                for i, c in enumerate(suite.configurations)]
        runs = [(i, name, track) for i, name, track in runs if track is not None]
        if kind == 'top' and runs:
            # the reference of the most complete run: a partial run has a partial reference
            ref = max((track['ref'] for _, _, track in runs), key=len)
            a, b = top_view_axes(ref)
            ax.plot(ref[:, a], ref[:, b], 'k--', lw=1.2, label='ground truth')
            ax.set_aspect('equal', adjustable='datalim')
        for i, name, track in runs:
            # one colour per configuration in every panel
            if kind == 'top':
                ax.plot(track['est'][:, a], track['est'][:, b], lw=1, color=colours(i % 10),
                        label=name)
            else:
                # log scale: IMU-only drift (tens of metres) would flatten everything else
                ax.plot(track['distance_m'], np.maximum(track['error_m'], 1e-3), lw=1,
                        color=colours(i % 10), label=name)
                ax.set_yscale('log')
                ax.set_xlabel('distance travelled (m)')
                ax.set_ylabel('position error (m, log)')
        drawn = bool(runs)
        if drawn:
            ax.legend(fontsize=7, loc='best')
        else:
            ax.text(0.5, 0.5, 'no run with ground truth', ha='center', transform=ax.transAxes)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    save_png(fig, path)


def write_report(suite, rows, tracks, out_dir):
    """Write results.json, report.md, report.html and the two plots into out_dir."""
    from brightvo_core.runner import write_json

    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / 'results.json', {'suite': suite.name, 'rows': rows,
                                          'quoted': list(suite.quoted)})
    write_text_atomic(out_dir / 'report.md', markdown(suite, rows))
    write_text_atomic(out_dir / 'report.html', html_report(suite, rows))
    plot(suite, tracks, out_dir / 'trajectories.png', 'top')
    plot(suite, tracks, out_dir / 'error_vs_distance.png', 'error')
