"""The SecOC key is a secret: a key file its group or others can read is refused in one line
by every command that loads one (as ssh refuses such a private key) unless the user accepts
it on purpose (--secoc-readable-key-ok), and the key appears in no output, log, summary or
trace of a run."""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
from pathlib import Path

import pytest

from can_protocol.secoc import READABLE_KEY_OPTION, SecOcKeyError, load_key

REPO = Path(__file__).resolve().parents[2]
COMMANDS = {"hil-run": ["hil.cli"], "ecu-run": ["ecu.cli", "--interface", "virtual",
                                                "--channel", "key-test"],
            "can-trace": ["can_protocol.trace_cli"]}


def _key_file(folder: Path, mode: int) -> tuple[Path, bytes]:
    key = secrets.token_bytes(16)
    path = folder / f"key_{mode:o}.hex"
    path.write_text(key.hex().upper() + "\n")
    path.chmod(mode)
    return path, key


def _leaks(text: bytes, key: bytes) -> bool:
    """Whether ``text`` holds the key, as hex in either case or as its 16 bytes."""
    low = text.lower()
    return key.hex().encode() in low or key in text


def _run(module: list[str], args: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *module, *args], capture_output=True,
                          timeout=timeout, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)))


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660, 0o602])
def test_a_key_file_open_to_group_or_others_is_refused(tmp_path, mode):
    path, key = _key_file(tmp_path, mode)
    with pytest.raises(SecOcKeyError) as exc:
        load_key(path)
    text = str(exc.value)
    assert f"mode {mode:04o}" in text and READABLE_KEY_OPTION in text and "chmod 600" in text
    assert "\n" not in text and not _leaks(text.encode(), key)
    assert load_key(path, readable_ok=True) == key


@pytest.mark.parametrize("mode", [0o600, 0o400])
def test_a_private_key_file_is_read(tmp_path, mode):
    path, key = _key_file(tmp_path, mode)
    assert load_key(path) == key


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_refuses_a_readable_key_in_one_line_without_the_key(tmp_path, command):
    path, key = _key_file(tmp_path, 0o644)
    tail = ["stats", str(tmp_path / "none.log")] if command == "can-trace" else []
    out = ["--out", str(tmp_path / "run")] if command == "hil-run" else []
    res = _run(COMMANDS[command], ["--secoc", str(path), *out, *tail])
    lines = res.stderr.decode().strip().splitlines()
    assert res.returncode == 2, res.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith(f"{command}: error:"), lines
    assert "open to its group or others (mode 0644)" in lines[0]
    assert not _leaks(res.stdout + res.stderr, key)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("command", list(COMMANDS))
def test_the_option_without_a_key_file_is_refused(tmp_path, command):
    tail = ["stats", str(tmp_path / "none.log")] if command == "can-trace" else []
    out = ["--out", str(tmp_path / "run")] if command == "hil-run" else []
    res = _run(COMMANDS[command], [READABLE_KEY_OPTION, *out, *tail])
    lines = res.stderr.decode().strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr[-2000:]
    assert f"{READABLE_KEY_OPTION} applies to a --secoc key file" in lines[0]


@pytest.mark.realtime
@pytest.mark.parametrize("mode, accept", [(0o600, []), (0o644, [READABLE_KEY_OPTION])],
                         ids=["private", "readable-accepted"])
def test_a_secured_run_leaves_the_key_nowhere(tmp_path, mode, accept):
    """A real-time SecOC run (bench and spawned ecu-run), then can-trace verifying its
    trace: no file of the run folder and no output holds the key."""
    path, key = _key_file(tmp_path, mode)
    folder = tmp_path / "run"
    res = _run(["hil.cli"], ["--duration", "1", "--no-plots", "--trace-format", "mf4",
                             "--full-trace", "--secoc", str(path), *accept, "--out",
                             str(folder)], timeout=180)
    assert res.returncode in (0, 3), res.stderr[-3000:]  # 3: degraded by a busy machine
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["can"]["secoc"]["authentic"] > 0  # the key was used on both sides
    assert summary["config"]["bus"]["secoc_readable_key_ok"] is bool(accept)
    trace = _run(["can_protocol.trace_cli"], ["--secoc", str(path), *accept, "stats",
                                              "--json", str(folder / "candump.log")])
    assert trace.returncode == 0, trace.stderr
    per_id = json.loads(trace.stdout).values()  # every frame verified with the key
    assert sum(st["secured"] for st in per_id) > 0
    assert sum(st["secoc_failures"] for st in per_id) == 0
    files = [p for p in folder.rglob("*") if p.is_file()]
    assert {"summary.json", "candump.log", "trace.mf4", "ecu.log"} <= {p.name for p in files}
    leaked = [str(p) for p in files if _leaks(p.read_bytes(), key)]
    assert leaked == []
    for out in (res, trace):
        assert not _leaks(out.stdout + out.stderr, key)
