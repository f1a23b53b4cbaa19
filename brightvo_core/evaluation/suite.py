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
``brightvo evaluate-suite SUITE.yaml --out DIR``: many sequences x configurations, one report.

A suite file lists sequences (a bag, a dataset folder converted on the fly, or a simulator
recipe generated on the fly) and configurations (front end x IMU on/off x GNSS on/off x
checkpoint). Each pair runs as one ``brightvo run`` pass; the per-run outputs go to
DIR/runs/SEQUENCE/CONFIGURATION/, the tables and plots to DIR (see ``suite_report``). A run
that fails becomes a row with its error; the suite goes on.

    name: sim_conditions
    config: ../config/sim.yaml          # parameter file, relative to this file (optional)
    sequences:
      - {name: day, condition: day, simulate: {duration: 60, seed: 1, scale: 0.5}}
      - {name: kitti_05, condition: day, kitti: {root: /data/kitti/dataset, sequence: '05'}}
      - {name: mine, condition: night, bag: /data/night.mcap}
    configurations:
      - {name: geometric+imu, frontend: geometric}
      - {name: geometric, frontend: geometric, imu: false}
      - {name: imu, frontend: none}
      - {name: brightvo+imu, frontend: brightvo, checkpoint: ''}   # '' = the demo one
    quoted:                              # published figures, shown labelled as quoted
      - {system: ORB-SLAM2 (stereo), source: Mur-Artal 2017 Table II, sequence: kitti_00,
         t_rel_pct: 0.70, r_rel_deg_per_100m: 0.25}
"""

import dataclasses
from dataclasses import dataclass, field
import json
from pathlib import Path
import traceback

from brightvo_core.errors import BrightVOError, ConfigError
from brightvo_core.fileio import write_text_atomic
from brightvo_core.frontends import DEFAULT_FRONTEND
from brightvo_core.frontends import FRONTENDS as PIPELINE_FRONTENDS
import yaml

SOURCES = ('bag', 'simulate', 'kitti', 'kic4r', 'euroc')
FRONTENDS = (*PIPELINE_FRONTENDS, 'none')  # 'none': IMU only
# an absent topic: how a configuration with GNSS off keeps the bag's fixes out of the pipeline
GNSS_OFF_TOPIC = '/brightvo/gnss_disabled'


@dataclass(frozen=True)
class SequenceSpec:
    """One sequence of a suite and where its bag comes from."""

    name: str
    condition: str
    source: str
    params: dict

    def describe(self):
        return json.dumps({'source': self.source, **self.params}, sort_keys=True)


@dataclass(frozen=True)
class Configuration:
    """One way of running a sequence."""

    name: str
    frontend: str = DEFAULT_FRONTEND
    imu: bool = True
    gnss: bool = False
    checkpoint: str = ''

    @property
    def mode(self):
        if self.frontend == 'none':
            return 'imu'
        return 'fused' if self.imu else 'vo'


@dataclass(frozen=True)
class Suite:
    """A parsed suite file."""

    name: str
    sequences: tuple
    configurations: tuple
    config_path: Path | None = None
    quoted: tuple = field(default_factory=tuple)


def load_suite(path):
    """Parse and check a suite file; errors name the file and the entry."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as err:
        raise ConfigError(f'{path}: cannot read the suite ({err.strerror})') from None
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: not valid YAML ({err})') from None
    if not isinstance(document, dict):
        raise ConfigError(f'{path}: expected a mapping with sequences and configurations')
    entries = _list(path, document, 'sequences')
    sequences = tuple(_sequence(path, i, s) for i, s in enumerate(entries))
    configurations = tuple(_configuration(path, i, c) for i, c in enumerate(
        _list(path, document, 'configurations')))
    for kind, items in (('sequence', sequences), ('configuration', configurations)):
        names = [item.name for item in items]
        if len(set(names)) != len(names):
            raise ConfigError(f'{path}: {kind} names must be unique, got {names}')
    config = document.get('config')
    quoted = document.get('quoted') or []
    if not isinstance(quoted, list) or not all(isinstance(q, dict) for q in quoted):
        raise ConfigError(f'{path}: quoted: expected a list of mappings')
    return Suite(str(document.get('name', path.stem)), sequences, configurations,
                 (path.parent / config).resolve() if config else None, tuple(quoted))


def _list(path, document, key):
    items = document.get(key)
    if not isinstance(items, list) or not items:
        raise ConfigError(f'{path}: {key}: expected a non-empty list')
    return items


def _sequence(path, index, entry):
    where = f'{path}: sequences[{index}]'
    if not isinstance(entry, dict) or 'name' not in entry:
        raise ConfigError(f'{where}: expected a mapping with a name')
    sources = [s for s in SOURCES if s in entry]
    if len(sources) != 1:
        raise ConfigError(f'{where} ({entry["name"]}): give exactly one of {", ".join(SOURCES)}')
    source = sources[0]
    params = entry[source]
    if source == 'bag':
        params = {'path': str((path.parent / str(params)).resolve())}
    elif not isinstance(params, dict):
        raise ConfigError(f'{where} ({entry["name"]}): {source}: expected a mapping')
    condition = str(entry.get('condition', params.get('condition', 'unknown')))
    if source == 'simulate':
        params = {'condition': condition, **params}
    return SequenceSpec(str(entry['name']), condition, source, dict(params))


def _configuration(path, index, entry):
    where = f'{path}: configurations[{index}]'
    if not isinstance(entry, dict) or 'name' not in entry:
        raise ConfigError(f'{where}: expected a mapping with a name')
    known = {f.name for f in dataclasses.fields(Configuration)}
    unknown = sorted(set(entry) - known)
    if unknown:
        raise ConfigError(f'{where}: unknown keys {unknown} (known: {", ".join(sorted(known))})')
    config = Configuration(**{k: entry[k] for k in entry})
    if config.frontend not in FRONTENDS:
        raise ConfigError(f'{where}: frontend {config.frontend!r} not in {", ".join(FRONTENDS)}')
    return config


def prepare_sequence(spec, data_dir, progress=None):
    """Return the bag of a sequence, simulating or converting it into data_dir once."""
    if spec.source == 'bag':
        return Path(spec.params['path'])
    out = Path(data_dir) / spec.name
    marker = out / 'suite_source.json'
    bag = out / ('sim.mcap' if spec.source == 'simulate' else 'sequence.mcap')
    if bag.exists() and marker.exists() and marker.read_text() == spec.describe():
        return bag
    _materialise(spec, out, bag, progress)
    write_text_atomic(marker, spec.describe())
    return bag


def _materialise(spec, out, bag, progress):
    p = spec.params
    try:
        if spec.source == 'simulate':
            from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
            sim = SimulationSpec(p['condition'], float(p.get('duration', 60)),
                                 int(p.get('seed', 1)), float(p.get('scale', 0.5)),
                                 compress=True, gnss_hz=float(p.get('gnss_hz', 0.0))).validate()
            simulate(sim, out, progress=progress, overwrite=True)
            return
        from brightvo_core.datasets.convert import convert_sequence
        if spec.source == 'euroc':
            from brightvo_core.datasets.euroc import EurocSequence
            sequence = EurocSequence(p['mav0'])
        else:
            from brightvo_core.datasets.kitti import KittiSequence
            sequence = KittiSequence(p['root'], str(p['sequence']), int(p.get('camera', 0)))
        out.mkdir(parents=True, exist_ok=True)
        convert_sequence(sequence, bag, compress=True, overwrite=True, progress=progress)
    except KeyError as err:
        raise ConfigError(f'sequence {spec.name}: {spec.source} needs {err.args[0]!r}') from None


def run_configuration(bag, spec, configuration, base_config, out_dir, progress=None):
    """Run one sequence one way; return (row, RunResult or None). Failures become rows."""
    from brightvo_core import runner
    row = {'sequence': spec.name, 'condition': spec.condition,
           'configuration': configuration.name, 'error': None}
    try:
        config = _configured(runner.bag_extrinsics(bag, base_config), configuration)
        frontend = None
        if configuration.mode != 'imu':
            frontend = runner.make_frontend(configuration.frontend, bag, config,
                                            configuration.checkpoint or None)
            if configuration.mode == 'vo' and not getattr(frontend, 'metric', True):
                raise BrightVOError(f'the {frontend.name} front end has no metric scale '
                                    'without IMU')
        result = runner.run_pass(bag, config, frontend, progress)
        runner.write_outputs(result, config, out_dir, bag)
        metrics, timing = runner.summarise(result, {}, config, configuration.frontend)
        runner.write_json(out_dir / 'metrics.json', metrics)
        runner.write_json(out_dir / 'timing.json', timing)
        row.update(_figures(metrics.get('fused') or {}, timing, result))
        return row, result
    except KeyboardInterrupt:
        raise
    except Exception as err:  # noqa: BLE001 (a failed run is a row, never the suite's end)
        row['error'] = f'{type(err).__name__}: {err}'
        row['traceback'] = traceback.format_exc(limit=4)
        return row, None


def _configured(config, configuration):
    backend = dataclasses.replace(config.backend, mode=configuration.mode)
    config = dataclasses.replace(config, backend=backend)
    if not configuration.gnss:
        config = dataclasses.replace(config, topics=dataclasses.replace(
            config.topics, gnss=GNSS_OFF_TOPIC))
    return config


def _figures(metrics, timing, result):
    if 'error' in metrics:
        raise BrightVOError(metrics['error'])
    figures = {k: metrics.get(k) for k in ('ate_rmse_m', 'kitti_t_rel_pct',
                                           'kitti_r_rel_deg_per_100m', 'rpe_trans_m',
                                           'rpe_rot_deg', 'path_length_m', 'n_poses')}
    figures['frames_per_s'] = timing['frames_per_s']
    figures['frames'] = result.counters.get('frames', 0)
    figures['stage_median_ms'] = {name: s['median_ms'] for name, s in timing['stages'].items()}
    figures['resets'] = result.counters.get('resets', 0)
    return figures


def run_suite(suite, out_dir, progress=True):
    """Run every sequence x configuration, then write the report; return the rows."""
    from brightvo_core import runner
    from brightvo_core.config import BrightVOConfig, load_config
    from brightvo_core.datasets.simulator.sequence import SimulationSpec
    from brightvo_core.evaluation import suite_report
    from tqdm import tqdm

    out_dir = Path(out_dir)
    base = load_config(suite.config_path) if suite.config_path else BrightVOConfig().validate()
    rows, tracks = [], {}
    for spec in suite.sequences:
        try:
            frames = (round(float(spec.params.get('duration', 60)) * SimulationSpec.camera_hz)
                      if spec.source == 'simulate' else None)
            with tqdm(total=frames, unit='frame', desc=f'prepare {spec.name}',
                      disable=not progress) as bar:
                bag = prepare_sequence(spec, out_dir / 'data',
                                       lambda n, bar=bar: bar.update(n - bar.n))
            total = runner.message_total(bag, base)
        except Exception as err:  # noqa: BLE001 (an unusable sequence is rows of errors)
            rows.extend({'sequence': spec.name, 'condition': spec.condition,
                         'configuration': c.name, 'error': f'{type(err).__name__}: {err}'}
                        for c in suite.configurations)
            continue
        for configuration in suite.configurations:
            label = f'{spec.name} / {configuration.name}'
            with tqdm(total=total, unit='msg', desc=label, disable=not progress) as bar:
                row, result = run_configuration(
                    bag, spec, configuration, base, out_dir / 'runs' / spec.name /
                    configuration.name, lambda n, bar=bar: bar.update(n - bar.n))
            rows.append(row)
            if result is not None:
                tracks[(spec.name, configuration.name)] = suite_report.track_of(result)
    suite_report.write_report(suite, rows, tracks, out_dir)
    return rows
