"""Print a JSON file with its timing fields removed, sorted, so that two runs
can be compared byte for byte. Timing fields: stage and wall times (keys ending
in `_s` that are not velocities `_m_s` or case times), CPU times, rates per
second and per-frame costs."""
import json
import sys

CASE_TIMES = {"dt_coll_s", "dt_flow_s", "end_time_s", "frame_separation_s", "measurement_s"}
TIMING_PARTS = ("_ms_per", "wall", "runtime", "cpu_", "per_s", "started_at")


def is_timing(key):
    if key in CASE_TIMES or key.endswith("_m_s"):
        return False
    return key.endswith("_s") or any(p in key for p in TIMING_PARTS)


def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if not is_timing(k)}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v


print(json.dumps(strip(json.load(open(sys.argv[1]))), sort_keys=True, indent=1))
