"""bench/root_edge.py: its comparison of two results files (the medians count a run not
converged in truth as 101) and its refusals of bad input, without running a robot."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import root_edge  # noqa: E402  (bench/, not a package)


def write(path: Path, runs):
    path.write_text("".join(json.dumps(dict(zip(
        ("robot", "group", "start", "strokes", "converged", "true_ok"), r))) + "\n"
        for r in runs))


def test_compare_counts_a_run_not_converged_in_truth_as_101(tmp_path, capsys):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    write(a, [(1, "limit", "nothing", 8, False, False), (2, "limit", "nothing", 6, True, True),
              (3, "limit", "nothing", 7, True, False)])  # converged, not within in truth
    write(b, [(1, "limit", "nothing", 12, True, True), (2, "limit", "nothing", 6, True, True),
              (3, "limit", "nothing", 9, True, True)])
    root_edge.compare(a, b)
    row = [ln for ln in capsys.readouterr().out.splitlines()
           if ln.startswith("| limit | nothing |")][0]
    assert row == "| limit | nothing | 3 | >100, 1 | 9, 3 | 2 |"


def test_bad_input_is_one_line_and_a_nonzero_exit(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, str(ROOT / "bench" / "root_edge.py"), *args],
                              capture_output=True, text=True)

    no_out = run()
    assert no_out.returncode == 2 and "give --out FILE" in no_out.stderr
    wrong = run("--code", str(tmp_path), "--out", str(tmp_path / "x.jsonl"))
    assert wrong.returncode == 2 and f"--code {tmp_path} is not an onearm checkout" in wrong.stderr
    assert not (tmp_path / "x.jsonl").exists()
