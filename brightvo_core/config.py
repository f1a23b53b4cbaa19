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
Typed configuration: the single source of defaults for the node and the CLI.

A config is a tree of frozen dataclasses. Files are YAML, either plain nested sections
(``topics: {imu: /imu}``) or a ROS 2 parameter file (``vo_node: {ros__parameters: ...}``) with
nested or dotted names, so one file serves ``brightvo run`` and ``ros2 run``. Every value is
checked on load; an error names the file and the dotted parameter.
"""

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
import typing

from brightvo_core.errors import ConfigError
import yaml

ALIGNMENTS = ('se3', 'sim3', 'none')
RPE_UNITS = ('frames', 'm')


@dataclass(frozen=True)
class TopicsConfig:
    """Topic names in bags and on the ROS graph (the node's are relative and remapped)."""

    image: str = '/camera/image_raw'
    camera_info: str = '/camera/camera_info'
    imu: str = '/imu/data'
    gnss: str = '/gnss/fix'
    ground_truth: str = '/ground_truth/odom'
    tf_static: str = '/tf_static'
    odom: str = '/brightvo/odom'
    path: str = '/brightvo/path'
    tf: str = '/tf'

    def validate(self):
        for f in dataclasses.fields(self):
            name = getattr(self, f.name)
            if not name or ' ' in name:
                raise ConfigError(f'topics.{f.name}: {name!r} is not a valid topic name')


@dataclass(frozen=True)
class FramesConfig:
    """TF frame names (REP-105: odom -> base_link)."""

    odom_frame: str = 'odom'
    base_frame: str = 'base_link'

    def validate(self):
        if self.odom_frame == self.base_frame:
            raise ConfigError('frames: odom_frame and base_frame must differ')


@dataclass(frozen=True)
class EvaluationConfig:
    """How trajectories are compared (``brightvo evaluate`` and the metrics of ``run``)."""

    alignment: str = 'se3'
    rpe_delta: float = 1.0
    rpe_unit: str = 'frames'
    max_time_difference_s: float = 0.01

    def validate(self):
        if self.alignment not in ALIGNMENTS:
            raise ConfigError(f'evaluation.alignment: {self.alignment!r} not in {ALIGNMENTS}')
        if self.rpe_unit not in RPE_UNITS:
            raise ConfigError(f'evaluation.rpe_unit: {self.rpe_unit!r} not in {RPE_UNITS}')
        if not self.rpe_delta > 0:
            raise ConfigError(f'evaluation.rpe_delta: must be > 0, got {self.rpe_delta}')
        if self.rpe_unit == 'frames' and self.rpe_delta != int(self.rpe_delta):
            raise ConfigError('evaluation.rpe_delta: must be a whole number of frames')
        if not self.max_time_difference_s >= 0:
            raise ConfigError('evaluation.max_time_difference_s: must be >= 0')


@dataclass(frozen=True)
class BrightVOConfig:
    """The whole configuration; sections are added by the modules that own them."""

    topics: TopicsConfig = field(default_factory=TopicsConfig)
    frames: FramesConfig = field(default_factory=FramesConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)

    def validate(self):
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate()
        return self


def _coerce(value, kind, where):
    """Check one YAML value against a field's type; ints are accepted where floats are."""
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind in (str, float, int, bool) and type(value) is kind:
        return value
    raise ConfigError(f'{where}: expected {kind.__name__}, got {value!r}')


def _build(cls, values, prefix):
    if not isinstance(values, dict):
        raise ConfigError(f'{prefix or "config"}: expected a mapping, got {values!r}')
    fields = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in values.items():
        where = f'{prefix}{key}'
        if key not in fields:
            raise ConfigError(f'{where}: unknown parameter (known: {", ".join(fields)})')
        kind = fields[key]
        if dataclasses.is_dataclass(kind):
            kwargs[key] = _build(kind, value, f'{where}.')
        else:
            kwargs[key] = _coerce(value, kind, where)
    return cls(**kwargs)


def _unflatten(values):
    """Turn ROS-style dotted keys ('topics.imu') into nested mappings."""
    nested = {}
    for key, value in values.items():
        parts = str(key).split('.')
        node = nested
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f'{key}: conflicts with a value set for {part!r}')
        if isinstance(value, dict):
            node.setdefault(parts[-1], {}).update(_unflatten(value))
        else:
            node[parts[-1]] = value
    return nested


def _ros_parameters(document):
    """Return the parameters of a ROS 2 params file, or the document itself when plain."""
    if isinstance(document, dict) and len(document) == 1:
        (only,) = document.values()
        if isinstance(only, dict) and 'ros__parameters' in only:
            return only['ros__parameters']
    return document


def config_from_dict(values):
    """Build and validate a BrightVOConfig from nested or dotted parameter names."""
    return _build(BrightVOConfig, _unflatten(_ros_parameters(values) or {}), '').validate()


def load_config(path):
    """Read a YAML config file; errors name the file."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except FileNotFoundError as err:
        raise ConfigError(f'{path}: config file not found') from err
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: not valid YAML ({err})') from err
    try:
        return config_from_dict(document)
    except ConfigError as err:
        raise ConfigError(f'{path}: {err}') from err


def flatten_config(config, prefix=''):
    """Map every leaf parameter's dotted name to its value (what the node declares)."""
    flat = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            flat.update(flatten_config(value, f'{prefix}{f.name}.'))
        else:
            flat[f'{prefix}{f.name}'] = value
    return flat
