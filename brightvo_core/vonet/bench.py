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
``brightvo bench``: time preprocessing and inference of every Predictor mode in one run.

Random weights (speed does not depend on their values), KITTI-sized uint8 frames, batch 1.
Each mode is compared with fp32 eager on the same pairs (cosine of the outputs) and run twice
on one pair to show it is bit-for-bit repeatable: a mode that is fast and wrong shows it here.
"""

import resource
import sys
import time

from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
from brightvo_core.vonet.predictor import MODES, Predictor
import numpy as np
import torch


def synthetic_pairs(n, height=376, width=1241, seed=0):
    """Textured (smoothed noise) frame pairs, the second shifted like a forward motion."""
    import cv2
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(n):
        noise = rng.random((height, width + 8)).astype(np.float32)
        image = cv2.GaussianBlur(noise, (0, 0), 2.0)
        image = (255 * (image - image.min()) / np.ptp(image)).astype(np.uint8)
        pairs.append((image[:, :width].copy(), image[:, 8:].copy()))
    return pairs


def _outputs(predictor, pairs):
    values = []
    for prev, cur in pairs:
        pose, variance = predictor.predict(prev, cur)
        values.append(np.concatenate([pose, np.log(variance)]))
    return np.concatenate(values)


def cosine(a, b):
    return float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))


def bench(size='base', fusion='early', modes=MODES, runs=50, warmup=5, threads=2,
          height=224, width=224, log=None):
    """Return {'config': ..., 'modes': {mode: figures}}; fp32 always runs first (the baseline)."""
    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    torch.manual_seed(0)
    model = BrightVONet(ModelConfig(size=size, fusion=fusion, image_height=height,
                                    image_width=width)).eval()
    pairs = synthetic_pairs(8)
    modes = ['fp32'] + [m for m in modes if m != 'fp32']
    results, reference = {}, None
    for mode in modes:
        log(f'bench {size}/{fusion} {mode}: preparing (torch.compile takes a while)')
        start = time.perf_counter()
        predictor = Predictor(model, mode=mode, threads=threads, warmup=warmup)
        prepare_s = time.perf_counter() - start
        outputs = _outputs(predictor, pairs)
        reference = outputs if reference is None else reference
        prep, infer = [], []
        for k in range(runs):
            p, i = predictor.timed(*pairs[k % len(pairs)])
            prep.append(p * 1e3)
            infer.append(i * 1e3)
        repeat = _outputs(predictor, pairs[:1])
        results[mode] = {
            'median_ms': float(np.median(infer)), 'p90_ms': float(np.percentile(infer, 90)),
            'preprocess_median_ms': float(np.median(prep)),
            'preprocess_p90_ms': float(np.percentile(prep, 90)),
            'prepare_s': prepare_s,
            'cosine_vs_fp32': cosine(outputs, reference),
            'max_abs_diff_vs_fp32': float(np.max(np.abs(outputs - reference))),
            'bitwise_repeatable': bool(np.array_equal(repeat, outputs[:repeat.size])),
            'peak_rss_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        }
        base = results['fp32']['median_ms']
        results[mode]['speedup_vs_fp32'] = base / results[mode]['median_ms']
        log(f'  {mode}: median {results[mode]["median_ms"]:.1f} ms, '
            f'p90 {results[mode]["p90_ms"]:.1f} ms, x{results[mode]["speedup_vs_fp32"]:.2f}, '
            f'cosine {results[mode]["cosine_vs_fp32"]:.6f}')
    tokens = (height // 16) * (width // 16) * (1 if fusion == 'early' else 2)
    return {'config': {'model': size, 'fusion': fusion, 'height': height, 'width': width,
                       'tokens': tokens, 'threads': threads, 'runs': runs, 'batch': 1,
                       'torch': torch.__version__,
                       'params_m': sum(p.numel() for p in model.parameters()) / 1e6},
            'modes': results}


def format_table(result):
    c = result['config']
    lines = [f'{c["model"]} / {c["fusion"]} fusion, {c["height"]}x{c["width"]} '
             f'({c["tokens"]} tokens), {c["threads"]} threads, {c["runs"]} runs, '
             f'{c["params_m"]:.1f} M parameters',
             f'{"mode":<13}{"median ms":>10}{"p90 ms":>9}{"x fp32":>8}{"prep ms":>9}'
             f'{"cosine":>10}{"repeat":>8}{"RSS MB":>8}']
    for mode, r in result['modes'].items():
        lines.append(f'{mode:<13}{r["median_ms"]:>10.1f}{r["p90_ms"]:>9.1f}'
                     f'{r["speedup_vs_fp32"]:>8.2f}{r["preprocess_median_ms"]:>9.1f}'
                     f'{r["cosine_vs_fp32"]:>10.6f}{"yes" if r["bitwise_repeatable"] else "NO":>8}'
                     f'{r["peak_rss_mb"]:>8.0f}')
    lines.append('peak RSS is the process peak after each mode (modes run in this order)')
    return '\n'.join(lines)
