"""scripts/env.sh: what a shell keeps when it sources the environment twice.

A ros2 install built from source is sourced beside the project's environment
(docs/SETUP_NOTES.md). The venv's ``activate`` starts with ``deactivate``, which
puts PATH back to what it was before the first activation: a second source of
env.sh must not drop what was prepended in between.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_second_source_keeps_what_was_put_on_path_in_between(tmp_path):
    script = (f'source "{ROOT}/scripts/env.sh" && PATH="{tmp_path}:$PATH" && '
              f'source "{ROOT}/scripts/env.sh" && printf "%s\\n%s" "$PATH" "$VIRTUAL_ENV"')
    done = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60,
                          check=True)
    path, venv = done.stdout.split("\n")
    assert str(tmp_path) in path.split(":")
    assert venv == str(ROOT / ".venv")
    assert str(ROOT / ".venv" / "bin") in path.split(":")
