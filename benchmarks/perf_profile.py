"""Where a voice's time goes: Linux ``perf`` sampling of the numba kernels, by function and by
the hottest loops of the exact kernel.

numba's compiled code lives in anonymous memory, so ``perf`` cannot name it.  This script
loads the voice's kernels from numba's cache, keeps each kernel's object code as numba reads
it (a hook on ``CPUCodeLibrary._unserialize``), locates every function of every object in
memory (the object's symbol table from ``nm`` and one symbol's address from numba), writes
the ``/tmp/perf-PID.map`` that perf reads for JIT code, and samples its own process while
``bowsynth.bench.bench_voice`` runs.  It then prints the share of each function (functions
numba inlined are part of their caller: ``exact_process`` holds most of the step) and the
hottest 128-byte stretches of ``exact_process`` with their instructions (``objdump``), which
is how the loops of the step are told apart (the box filters' loops, the PPM limiter's
min/max chain, the band-limiting taps).

The page zeroing of the bench's own control and output arrays shows as kernel time
(``clear_page_erms``); it is reported and left out of the shares.

    PYTHONPATH=$PWD python3 benchmarks/perf_profile.py [--bandlimit] [--seconds S] [--hot N]

Needs ``perf`` (with permission to sample its own process), ``nm`` and ``objdump``.  It
relies on numba internals (checked with numba 0.68): a measurement aid, not a test.
"""
import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bandlimit", action="store_true", help="the band-limited bridge output")
    ap.add_argument("--seconds", type=float, default=60.0, help="audio seconds per run (3 runs)")
    ap.add_argument("--hot", type=int, default=12, help="hot stretches of exact_process to show")
    ap.add_argument("--lines", type=int, default=0, metavar="N",
                    help="also the N hottest source lines of exact_process (needs the kernels "
                         "built with NUMBA_DEBUGINFO=1, in a cache folder of their own: the "
                         "debug build runs slower, so read its shares, not its times)")
    a = ap.parse_args(argv)
    for tool in ("perf", "nm", "objdump"):
        if shutil.which(tool) is None:
            sys.exit(f"perf_profile: needs {tool!r} on PATH")

    import numba.core.codegen as codegen
    objects = {}
    unserialize = codegen.CPUCodeLibrary._unserialize.__func__

    def keep_object(cls, cg, state):
        lib = unserialize(cls, cg, state)
        if state[1] == "object":
            objects[id(lib)] = (lib, state[2][0])
        return lib

    codegen.CPUCodeLibrary._unserialize = classmethod(keep_object)
    from bowsynth import bench
    kw = {"bandlimit": True} if a.bandlimit else {}
    bench.bench_voice("exact", seconds=0.1, repeats=1, **kw)      # load (or compile) the kernels
    if not objects:
        sys.exit("perf_profile: the kernels were compiled, not loaded from numba's cache: run again")

    work = tempfile.mkdtemp(prefix="bowsynth_perf_")
    symbols = []                     # (address, size, name, object file, load base)
    for i, (lib, obj) in enumerate(objects.values()):
        path = os.path.join(work, f"lib{i}.o")
        with open(path, "wb") as f:
            f.write(obj)
        nm = subprocess.run(["nm", "-S", "--defined-only", path], capture_output=True, text=True).stdout
        rows = []
        for line in nm.splitlines():
            p = line.split()
            if len(p) == 4 and p[2] in "tTwW":
                rows.append((int(p[0], 16), int(p[1], 16), p[3]))
        base = None
        for off, _, name in rows:
            try:
                addr = lib.get_pointer_to_function(name)
            except Exception:
                addr = 0
            if addr:
                base = addr - off
                break
        if base is not None:
            symbols += [(base + off, size, name, path, base) for off, size, name in rows]
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as f:
        for addr, size, name, _, _ in symbols:
            f.write(f"{addr:x} {size:x} {name}\n")

    data = os.path.join(work, "perf.data")
    rec = subprocess.Popen(["perf", "record", "-q", "-F", "4999", "-p", str(os.getpid()), "-o", data],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    r = bench.bench_voice("exact", seconds=a.seconds, repeats=3, **kw)
    rec.send_signal(2)
    rec.wait()
    ips = subprocess.run(["perf", "script", "-i", data, "-F", "ip,sym"], capture_output=True,
                         text=True).stdout.splitlines()
    os.remove(f"/tmp/perf-{os.getpid()}.map")

    def short(name):
        m = re.search(r"_kernels(\d+)(\w+?)B\d", name)
        if m:
            n = int(m.group(1))
            return m.group(2)[:n]
        return name[:40]

    by_fn = collections.Counter()
    in_exact = collections.Counter()
    exact = sorted((s for s in symbols if short(s[2]) == "exact_process"), key=lambda s: -s[1])[:1]
    for line in ips:
        p = line.split(None, 1)
        if not p:
            continue
        sym = p[1].strip() if len(p) > 1 else "?"
        by_fn[short(sym) if "_kernels" in sym else sym] += 1
        if exact:
            ip = int(p[0], 16)
            e = exact[0]
            if e[0] <= ip < e[0] + e[1]:
                in_exact[(ip - e[4]) // 128 * 128] += 1
    pages = by_fn.pop("clear_page_erms", 0)
    total = sum(by_fn.values())
    print(f"{'exact_bandlimited' if a.bandlimit else 'exact'}: {r['ns_per_sample']:.1f} ns/sample "
          f"(median of 3 runs of {a.seconds:g} s); {total} samples, {pages} more in page zeroing "
          "(the bench's arrays, left out)")
    for name, n in by_fn.most_common(12):
        print(f"  {100 * n / total:5.1f} %  {name}")
    if exact and in_exact:
        e = exact[0]
        dis = subprocess.run(["objdump", "-d", "--no-show-raw-insn", e[3]], capture_output=True,
                             text=True).stdout
        code = {}
        for line in dis.splitlines():
            m = re.match(r"\s+([0-9a-f]+):\s+(.*)", line)
            if m:
                code[int(m.group(1), 16)] = m.group(2)
        off0 = e[0] - e[4]
        print("\nhottest stretches of exact_process (offset in its object, share of all samples):")
        for start, n in in_exact.most_common(a.hot):
            lines = [code[k] for k in sorted(code) if start <= k < start + 128]
            ops = [c.split()[0] for c in lines]
            vec = any("ymm" in c or "zmm" in c for c in lines)
            print(f"  {100 * n / total:5.1f} %  +{start - off0:#07x}  {len(ops)} instructions"
                  f"{', vectorised' if vec else ''}: {' '.join(ops[:14])} ...")
    if a.lines and exact and in_exact:
        print_lines(exact[0], ips, total, a.lines)
    print(f"\n(objects and perf.data in {work})")


def print_lines(sym, ips, total, n):
    """The samples of one function by source line (``objdump -l``: its DWARF line table)."""
    addr, size, _, path, base = sym
    dis = subprocess.run(["objdump", "-d", "-l", "--no-show-raw-insn", path], capture_output=True,
                         text=True).stdout
    where = {}
    line = None
    for text in dis.splitlines():
        m = re.match(r"^(/\S+\.py):(\d+)", text)
        if m:
            line = f"{os.path.basename(m.group(1))}:{m.group(2)}"
            continue
        m = re.match(r"\s+([0-9a-f]+):", text)
        if m and line:
            where[int(m.group(1), 16)] = line
    if not where:
        print("\n(no line table: build the kernels with NUMBA_DEBUGINFO=1 in their own cache)")
        return
    by_line = collections.Counter()
    for text in ips:
        p = text.split(None, 1)
        if p:
            ip = int(p[0], 16)
            if addr <= ip < addr + size:
                by_line[where.get(ip - base, "?")] += 1
    sources = {}
    print("\nhottest source lines of exact_process (share of all samples):")
    for key, k in by_line.most_common(n):
        name, _, num = key.partition(":")
        src = ""
        if num:
            if name not in sources:
                from bowsynth import _kernels
                sources[name] = open(os.path.join(os.path.dirname(_kernels.__file__), name)).read().splitlines()
            src = sources[name][int(num) - 1].strip()[:70] if int(num) <= len(sources[name]) else ""
        print(f"  {100 * k / total:5.1f} %  {key:22s} {src}")


if __name__ == "__main__":
    main()
