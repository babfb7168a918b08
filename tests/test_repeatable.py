"""Bitwise-repeatable records: the same run gives the same numbers in one process and in several,
with one thread of the batched integrator and with two (docs/runs.md, "Repeatable records")."""
import json
import os
import subprocess
import sys

import numpy as np

from sqpglide.runs.store import without_times

#: a minimum-time Dubins car of our own through sg.OCP, with PCHIP controls (its CVP QPs miss
#: Clarabel's check on many iterations and are polished or handed on: the chain is exercised too)
DUBINS = '''
import json, sys
import numpy as np
import sqpglide as sg
from sqpglide.problems.dubins import GUESS, dubins_ocp


def solved():
    res = sg.solve_cvp(dubins_ocp(), 10, {"kind": "pchip"}, **GUESS)
    rows = [{k: v for k, v in r.items() if k != "qp_time"} for r in res.nlp.history]
    return {"history": rows, "z": [float(v) for v in res.z], "t_f": float(res.t_f)}


if __name__ == "__main__":
    print(json.dumps(solved()))
'''


def _in_processes(tmp_path, n: int, env=None) -> list:
    script = tmp_path / "dubins.py"
    script.write_text(DUBINS)
    out = []
    for _ in range(n):
        r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600,
                           env=env)
        assert r.returncode == 0, r.stderr
        out.append(json.loads(r.stdout.splitlines()[-1]))
    return out


def test_a_cvp_run_repeats_bit_for_bit_in_one_process_and_in_three(tmp_path):
    namespace = {}
    exec(compile(DUBINS, "dubins", "exec"), namespace)
    here = [json.loads(json.dumps(namespace["solved"]())) for _ in range(3)]
    there = _in_processes(tmp_path, 3)
    first = here[0]
    assert len(first["history"]) > 20 and any(r["qp_status"] != "solved" for r in first["history"])
    for other in here[1:] + there:
        assert other == first            # every field of every row, z and t_f: the same floats


def test_a_reproduce_record_is_the_same_with_one_and_two_integrator_threads(tmp_path):
    """``nonuniform_N10`` with NUMBA_NUM_THREADS=1 and =2 (the batched integrator's threads):
    every number of its record and every array of its .npz, bit for bit."""
    recs, arrays = {}, {}
    for threads in ("1", "2"):
        out = tmp_path / threads
        env = {**os.environ, "NUMBA_NUM_THREADS": threads}
        r = subprocess.run([sys.executable, "-m", "sqpglide.cli", "reproduce", "--only", "nonuniform_N10",
                            "--jobs", "1", "--no-figures", "--quiet", "--out", str(out)],
                           capture_output=True, text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stderr
        rec = json.loads((out / "runs" / "nonuniform_N10.json").read_text())
        recs[threads] = without_times({k: v for k, v in rec.items() if k != "code_version"})
        with np.load(out / "runs" / "nonuniform_N10.npz") as z:
            arrays[threads] = {k: z[k] for k in z.files}
    assert recs["1"]["results"]["iterations"] > 5
    assert recs["1"] == recs["2"]
    assert sorted(arrays["1"]) == sorted(arrays["2"])
    assert all(np.array_equal(arrays["1"][k], arrays["2"][k]) for k in arrays["1"])
