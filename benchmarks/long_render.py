"""Long renders in constant memory (issue 12 item 5): `bowsynth render` of the default preset
for 30 s, 120 s, 600 s and 3600 s, each in its own process; wall time, peak RSS, and the WAV
checked afterwards (finite, amplitude stable: the rms of each minute within 1 % of the first).

    python benchmarks/long_render.py [--durations 30,120,600,3600] [--out-dir DIR]

Prints one JSON object.  A benchmark, not a test: it takes ~10 minutes for the hour.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
import soundfile as sf


def one(duration: float, folder: str) -> dict:
    out = os.path.join(folder, f"long_{int(duration)}.wav")
    cmd = [sys.executable, "-m", "bowsynth.cli", "render", "--duration", str(duration),
           "--release", "0", "--out", out, "-f", "-q"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - t
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    info = sf.info(out)
    rms, finite = [], True
    block = 60 * info.samplerate if duration >= 120 else 5 * info.samplerate
    for b in sf.blocks(out, blocksize=block, dtype="float64"):
        finite = finite and bool(np.all(np.isfinite(b)))
        if b.size == block:
            rms.append(float(np.sqrt(np.mean(b * b))))
    drift = max(abs(r / rms[1] - 1.0) for r in rms[1:]) if len(rms) > 2 else 0.0
    os.unlink(out)
    os.unlink(out + ".json")
    return {"duration_s": duration, "wall_s": wall, "realtime_factor": duration / wall,
            "peak_rss_mib": peak_kib / 1024.0, "peak_rss_grew_over_previous": peak_kib > before,
            "finite": finite, "rms_drift_after_first_block": drift}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", default="30,120,600,3600")
    ap.add_argument("--out-dir", default=None)
    a = ap.parse_args(argv)
    folder = a.out_dir or tempfile.mkdtemp(prefix="bowsynth-long-")
    res = [one(float(d), folder) for d in a.durations.split(",")]
    print(json.dumps({"runs": res}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
