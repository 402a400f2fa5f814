"""Start-up cost of the plugin: CPU seconds of ``import lerobot_lidea`` after LeRobot's own imports.

    python benchmarks/bench_import.py --repeats 5

LeRobot's plugin discovery imports ``lerobot_policy_lidea`` in every ``lerobot-*`` command, so this is added
to each of them. Each repeat runs in a fresh interpreter; the baseline row is LeRobot's own
``import lerobot.policies, lerobot.processor, lerobot.configs.train`` measured in the same processes.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

PROBE = """
import json, resource, sys
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
start = cpu()
import lerobot.policies, lerobot.processor, lerobot.configs.train
lerobot_done = cpu()
import lerobot_lidea
heavy = [m for m in ("trimesh", "pytorch_kinematics", "mujoco", "open3d", "yourdfpy") if m in sys.modules]
print(json.dumps({"lerobot": lerobot_done - start, "lidea": cpu() - lerobot_done, "heavy": heavy}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    runs = []
    for _ in range(args.repeats):
        out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    lerobot = statistics.median(r["lerobot"] for r in runs)
    lidea = statistics.median(r["lidea"] for r in runs)
    print(f"| import | CPU s (median of {args.repeats} fresh interpreters) |")
    print("|---|---:|")
    print(f"| lerobot.policies + processor + configs.train (baseline) | {lerobot:.2f} |")
    print(f"| + lerobot_lidea | {lidea:.2f} |")
    print(f"heavy modules loaded by the plugin import: {runs[-1]['heavy'] or 'none'}")


if __name__ == "__main__":
    main()
