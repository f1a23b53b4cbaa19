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

"""Atomic output: results appear complete under their final name or not at all."""

import contextlib
import os
from pathlib import Path
import shutil
import tempfile


@contextlib.contextmanager
def atomic_output(path):
    """
    Yield a temporary path beside ``path``; rename it to ``path`` when the block succeeds.

    The temporary path does not exist yet, so the caller may create a file or a directory
    there. On an exception it is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_dir = Path(tempfile.mkdtemp(prefix=f'.{path.name}.', suffix='.partial', dir=path.parent))
    tmp = tmp_dir / path.name
    try:
        yield tmp
        _replace(tmp, path)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)


def _replace(src, dst):
    if dst.is_dir() and not dst.is_symlink():
        shutil.rmtree(dst)
    os.replace(src, dst)


def write_text_atomic(path, text):
    """Write a text file atomically (flushed to disk before the rename)."""
    with atomic_output(path) as tmp:
        with open(tmp, 'w', encoding='utf-8') as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
