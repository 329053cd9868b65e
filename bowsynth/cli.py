"""The ``bowsynth`` command line.

``bowsynth render``   render a bowed note to a WAV file (+ sidecar JSON)
``bowsynth midi``     render a MIDI file as a bowed-string performance (bowsynth.midi)
``bowsynth presets``  list the presets (name, description, key parameters)
``bowsynth sweep``    parameter sweeps and regime maps (bowsynth.experiments)
``bowsynth analyze``  pitch of a WAV file (bowsynth.analysis)
``bowsynth bench``    engine speed against an in-process baseline (bowsynth.bench)
``bowsynth warmup``   compile and cache every kernel (bowsynth.warmup)

Exit status: 0 success; 2 every failure the user can cause (a
:class:`~bowsynth.errors.BowsynthError`: bad parameters, input or output
files, a run that went unstable or would need unbounded work), one line on
stderr; 1 a failure that is not the input's fault (the disk is full, an
internal error: one line, ``--debug`` shows the traceback); 130 interrupted
(Ctrl-C at any moment, start-up included); 143 terminated (SIGTERM; temporary
files removed).  Warnings (a huge normalisation
gain, an all-zero output, no writable numba cache) are ``bowsynth: warning:``
lines.

Two flags of the issue's synopsis collide (``--force`` for the bow force and
for overwriting).  Here ``--bow-force`` is the bow force and ``--force``
(alias ``--overwrite``, ``-f``) allows overwriting, as in cp/git.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from .errors import BowsynthError, BowsynthWarning

#: longest message line printed (a longer one is cut, its length stated)
MAX_LINE = 400

CURVE_HELP = ("a constant, or breakpoints 't:v, t:v [lin|exp|step], ...' (seconds); "
              "see bowsynth.controls")

EPILOG = """\
curves: a number, or "t:v, t:v [shape], ..." with shape lin (default), exp or
step for the segment ending at that point, e.g. --v0 "0:0, 0.2:0.15, 2.5:0.15, 2.8:0".
Units follow the preset: instrument presets take m/s and N, dimensionless
presets v0 and mu.  --position is xi = bow-bridge distance / vibrating length,
--pitch semitones, --vibrato-rate Hz, --vibrato-depth cents.
Bow lift = force 0: the string rings freely.

examples:
  bowsynth render                                   # default preset -> default.wav
  bowsynth render --preset violin_a --duration 4 --vibrato-rate 5.5 --vibrato-depth "0:0, 1:0, 2:15"
  bowsynth render --preset cello_c --v0 "0:0, 0.1:0.3, 1.9:0.3, 2.1:-0.3, 3.8:-0.3" --release 0.6
  bowsynth render --preset paper_linear_vw --subtype FLOAT --gain 0 --out paper.wav
"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {_one_line(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="bowsynth", description="Bowed-string synthesis (Szalai's piecewise-smooth "
                "string, sample-exact stick/slip).", allow_abbrev=False)
    from . import __version__
    p.add_argument("--version", action="version", version=f"bowsynth {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="show the traceback of an error (accepted anywhere on the line)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    r = sub.add_parser("render", help="render a note to a WAV file", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter, allow_abbrev=False,
                       description="Render a bowed note to a WAV file with a sidecar JSON "
                       "(<out>.wav.json) recording the parameters and the gain.")
    r.add_argument("--preset", default="default", help="preset name or .toml file (default: %(default)s)")
    r.add_argument("--duration", type=float, default=None, metavar="S",
                   help="seconds (default: 3, or the control file's duration)")
    r.add_argument("--fs", type=int, default=48000, metavar="HZ", help="sample rate (default: %(default)s)")
    r.add_argument("--out", default=None, metavar="FILE.wav", help="output file (default: <preset>.wav)")
    r.add_argument("--model", choices=("exact", "rom"), default=None,
                   help="string model (default: the preset's; rom is the paper's research model)")
    g = r.add_argument_group("controls (" + CURVE_HELP + ")")
    g.add_argument("--v0", metavar="CURVE", help="bow velocity, signed (m/s or v0)")
    g.add_argument("--bow-force", dest="force", metavar="CURVE", help="bow force (N or mu); 0 lifts the bow")
    g.add_argument("--position", metavar="CURVE", help="bow position xi (fraction of the vibrating length)")
    g.add_argument("--pitch", metavar="CURVE", help="transposition in semitones (finger position)")
    g.add_argument("--vibrato-rate", dest="vibrato_rate", metavar="CURVE", help="vibrato rate in Hz (default 5.5)")
    g.add_argument("--vibrato-depth", dest="vibrato_depth", metavar="CURVE", help="vibrato depth in cents (default 0)")
    g.add_argument("--controls", metavar="FILE", help="TOML or JSON control file (options above override it)")
    g.add_argument("--attack", type=float, metavar="S", help="default stroke: bow-speed ramp (preset's)")
    g.add_argument("--release", type=float, metavar="S",
                   help="default stroke: the bow lifts S before the end (preset's; 0 = bowed to the end)")
    a = r.add_argument_group("audio")
    a.add_argument("--output", choices=("bridge_force", "contact_velocity", "friction"),
                   default="bridge_force", help="signal (default: %(default)s)")
    a.add_argument("--subtype", choices=("PCM_16", "PCM_24", "FLOAT"), default="PCM_24",
                   help="WAV sample format (default: %(default)s; PCM_16 is dithered)")
    lv = a.add_mutually_exclusive_group()
    lv.add_argument("--normalize", type=float, default=None, metavar="DB",
                    help="normalise the sample peak to DB dBFS (default: -1)")
    lv.add_argument("--gain", type=float, default=None, metavar="DB",
                    help="fixed gain in dB on the signal in N (or m/s); clipped samples are reported")
    a.add_argument("--oversample", type=int, default=None, metavar="N",
                   help="internal oversampling factor (default: automatic, at least 2)")
    a.add_argument("--body", choices=("none", "violin", "cello"), default=None,
                   help="body resonance filter (default: the preset's; none for paper presets)")
    a.add_argument("--highpass", type=float, default=10.0, metavar="HZ",
                   help="DC-blocking high-pass, >= 0.1 Hz (default: %(default)s; 0 = off)")
    a.add_argument("--seed", type=int, default=0, help="dither seed, >= 0 (default: %(default)s)")
    a.add_argument("-f", "--force", "--overwrite", dest="overwrite", action="store_true",
                   help="overwrite an existing output file")
    a.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    r.set_defaults(func=cmd_render)

    from .midi import add_subparser as add_midi
    add_midi(sub)

    ps = sub.add_parser("presets", help="list the presets", allow_abbrev=False,
                        description="List the presets: name, description, key parameters.")
    ps.add_argument("name", nargs="?", help="show one preset in detail")
    ps.set_defaults(func=cmd_presets)

    b = sub.add_parser("bench", help="measure the engine's speed", allow_abbrev=False,
                       description="ns per sample and real-time factor of one voice per model at "
                                   "48 kHz, with an STK-style bowed waveguide run in the same "
                                   "process as the baseline.")
    b.add_argument("--seconds", type=float, default=2.0,
                   help="audio seconds per measured run (default: %(default)s)")
    b.add_argument("--repeats", type=int, default=3, help="median of N runs (default: %(default)s)")
    b.add_argument("--json", action="store_true", help="one JSON object on stdout")
    b.set_defaults(func=cmd_bench)

    from . import analysis, experiments, warmup
    analysis.add_parser(sub)
    experiments.add_parser(sub)
    warmup.add_parser(sub)
    return p


def cmd_bench(args) -> int:
    from . import bench
    bench.check_args(args.seconds, args.repeats)
    argv = ["--seconds", str(args.seconds), "--repeats", str(args.repeats)]
    if args.json:
        argv.append("--json")
    return bench.main(argv)


class _Progress:
    """A progress bar on stderr, only on a terminal and only for renders longer than ~1.5 s."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, frac: float):
        check_interrupt()
        if not self.tty:
            return
        el = time.perf_counter() - self.t0
        if not self.shown and (el < 0.5 or frac <= 0 or el / frac < 1.5):
            return
        self.shown = True
        n = 30
        k = int(n * frac)
        eta = el / frac - el if frac > 0 else 0.0
        self.stream.write(f"\r[{'#' * k}{'.' * (n - k)}] {100 * frac:5.1f}%  {eta:5.1f} s left ")
        self.stream.flush()

    def done(self):
        if self.shown:
            self.stream.write("\r" + " " * 60 + "\r")
            self.stream.flush()


def cmd_render(args) -> int:
    from .audio import MAX_SEED, Spool, check_target, render_full, write_wav
    from .presets import load_preset
    from .validate import integer
    integer(args.seed, "--seed", 0, MAX_SEED, what="dither seed")
    pre = load_preset(args.preset)
    out = args.out if args.out is not None else f"{pre.name}.wav"
    check_target(out, args.overwrite)                 # fail before the render, not after
    controls = {k: getattr(args, k) for k in ("v0", "force", "position", "pitch",
                                              "vibrato_rate", "vibrato_depth")
                if getattr(args, k) is not None}
    normalize = args.normalize
    if normalize is None and args.gain is None:
        normalize = -1.0
    if not args.quiet and sys.stderr.isatty() and not _kernels_cached():
        print("bowsynth: compiling the engine's kernels on first use (about a minute; "
              "cached afterwards)", file=sys.stderr)
    bar = _Progress()
    check_interrupt()
    with Spool(out) as spool:            # the samples stream to disk: constant memory at any length
        try:
            r = render_full(pre, args.duration, fs=args.fs, model=args.model, controls=controls,
                            control_file=args.controls, output=args.output, oversample=args.oversample,
                            body=args.body, highpass=args.highpass, normalize=normalize, gain=args.gain,
                            attack=args.attack, release=args.release, progress=bar, spool=spool)
        finally:
            bar.done()
        r.info["command"] = "bowsynth " + " ".join(args.argv)
        check_interrupt()
        meta = write_wav(out, spool, r.fs, subtype=args.subtype, overwrite=args.overwrite,
                         seed=args.seed, info=r.info)
    i = r.info
    if meta["clipped_samples"]:
        print(f"bowsynth: warning: {meta['clipped_samples']} samples clipped at full scale "
              f"(peak {i['peak_dbfs']:+.2f} dBFS before clipping); lower --gain", file=sys.stderr)
    elif args.subtype == "FLOAT" and meta["over_full_scale_samples"]:
        print(f"bowsynth: warning: {meta['over_full_scale_samples']} samples exceed full scale "
              f"(kept in the FLOAT file; peak {i['peak_dbfs']:+.2f} dBFS)", file=sys.stderr)
    if not args.quiet:
        speed = i["duration_s"] / i["render_seconds"] if i["render_seconds"] > 0 else math.inf
        print(f"wrote {out} ({i['duration_s']:g} s, {i['fs']} Hz, {args.subtype}, {i['model']} x{i['oversample']}, "
              f"gain {i['gain_db']:+.2f} dB, peak {i['peak_dbfs']:+.2f} dBFS, "
              f"rendered at {speed:.3g}x real time)")
    return 0


def cmd_presets(args) -> int:
    from .presets import list_presets, load_preset
    if args.name:
        p = load_preset(args.name)
        print(f"{p.name}: {p.description}")
        print(f"  file: {p.path}")
        print(f"  kind: {p.kind}{' (paper)' if p.paper else ''}, model {p.model}, body {p.body}")
        print(f"  {p.summary()}")
        if p.kind == "instrument":
            for t, d in p.physical.items():
                if d:
                    print(f"  [{t}] " + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                                                  for k, v in d.items()))
            print(f"  c = {p.c:.2f} m/s, f0 = c/2L = {p.f0_hz:.2f} Hz, v0/mu = "
                  f"{p.params['v0'] / p.params['mu']:.3g}")
        return 0
    pres = list_presets()
    w = max(len(p.name) for p in pres)
    for p in pres:
        tag = "paper" if p.paper else p.kind
        print(f"{p.name:<{w}}  [{tag}] {p.description}")
        print(f"{'':<{w}}    {p.summary()}")
    return 0


def main(argv=None) -> int:
    """Entry point; returns the exit status (also when called from Python).

    Everything, the engine's imports included, runs inside the handlers: a
    BowsynthError is one line and status 2, Ctrl-C one line and 130, anything
    else one line and 1 (``--debug``: the traceback too)."""
    debug = False
    previous = _catch_sigint()
    hook = sys.unraisablehook
    sys.unraisablehook = _unraisable
    try:
        argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
        debug = "--debug" in argv
        argv = [a for a in argv if a != "--debug"]
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("always", BowsynthWarning)
            warnings.showwarning = _show_warning
            return _run(argv)
    except (KeyboardInterrupt, Terminated) as e:
        return _report_stop(e)
    except Exception as e:
        stop = _stop_behind(e)
        if stop is None and _interrupted:            # a swallowed Ctrl-C broke what followed
            stop = KeyboardInterrupt()
        return _report_stop(stop) if stop is not None else _report_failure(e, debug)
    finally:
        sys.unraisablehook = hook
        _restore_sigint(previous)


def _report_stop(e: BaseException) -> int:
    """Ctrl-C (130) or SIGTERM (143): one line."""
    if isinstance(e, Terminated):
        print("bowsynth: terminated", file=sys.stderr)
        return 143
    print("bowsynth: interrupted", file=sys.stderr)
    # CPython marks a KeyboardInterrupt that leaves code run from a string as unhandled, even
    # when a caller catches it (scipy runs `exec("from numpy import *")`-like code while numba
    # loads a kernel), and `python -m` then ends by killing itself with SIGINT instead of
    # exiting with our status.  Every string eval clears that mark first: this one is harmless.
    exec("pass")
    return 130


def _stop_behind(e: BaseException):
    """The KeyboardInterrupt or Terminated an exception was raised from, or None: numpy, for
    one, turns a Ctrl-C during its import into an ImportError."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, (KeyboardInterrupt, Terminated)):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


def _report_failure(e: Exception, debug: bool) -> int:
    """One line for the exception that ended the run; the exit status."""
    if isinstance(e, BrokenPipeError):               # e.g. `bowsynth presets | head`
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    _traceback(debug)
    if isinstance(e, BowsynthError):
        print(f"bowsynth: error: {_one_line(e)}", file=sys.stderr)
        return 2
    if isinstance(e, OSError):                       # the disk, not the input
        print(f"bowsynth: error: {_one_line(e)}", file=sys.stderr)
        return 1
    print(f"bowsynth: internal error: {type(e).__name__}: {_one_line(e)}"          # a bug
          f"{'' if debug else ' (run with --debug for the traceback)'}", file=sys.stderr)
    return 1


_interrupted = False


class Terminated(BaseException):
    """SIGTERM, raised where the program is so that temporary files are removed
    (exit status 143 = 128 + SIGTERM)."""


def _on_sigterm(signum, frame):
    raise Terminated


def _on_sigint(signum, frame):
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def _unraisable(info) -> None:
    """A Ctrl-C (or SIGTERM) that landed in a callback Python cannot raise from (numba's
    and llvmlite's ctypes callbacks while a kernel compiles or loads): remembered for
    check_interrupt, not printed as "Exception ignored"."""
    global _interrupted
    if isinstance(info.exc_value, (KeyboardInterrupt, Terminated)):
        _interrupted = True
        return
    sys.__unraisablehook__(info)


def _catch_sigint():
    """Note every Ctrl-C: Python drops a KeyboardInterrupt raised inside some import
    machinery callbacks ("Exception ignored in ..."), so the flag is checked again
    (check_interrupt) before the render and before writing."""
    global _interrupted
    _interrupted = False
    import signal
    previous = {}
    try:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_sigint)
        if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
            previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:                           # not the main thread: leave it alone
        pass
    return previous


def _restore_sigint(previous) -> None:
    import signal
    for sig, handler in (previous or {}).items():
        signal.signal(sig, handler)


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C arrived that Python swallowed."""
    if _interrupted:
        raise KeyboardInterrupt


def _run(argv) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        args.argv = argv
    except SystemExit as e:                      # --help, --version, usage errors
        return int(e.code) if isinstance(e.code, int) else (0 if e.code is None else 2)
    return args.func(args)


def _traceback(debug: bool) -> None:
    if debug:
        import traceback
        traceback.print_exc()


def _show_warning(message, category, filename, lineno, file=None, line=None):
    if issubclass(category, BowsynthWarning):
        print(f"bowsynth: warning: {_one_line(message)}", file=sys.stderr)
    else:
        print(f"bowsynth: warning: {category.__name__}: {_one_line(message)}", file=sys.stderr)


def _kernels_cached() -> bool:
    """Whether numba's cache holds compiled engine kernels (it lives next to the source,
    or in numba's CACHE_DIR)."""
    import glob
    import os
    import numba
    from . import _kernels
    src = os.path.dirname(os.path.abspath(_kernels.__file__))
    dirs = [os.path.join(src, "__pycache__")]
    if numba.config.CACHE_DIR:                   # NUMBA_CACHE_DIR, or bowsynth._jit's fallback
        dirs.append(numba.config.CACHE_DIR)
    return any(glob.glob(os.path.join(d, "**", "_kernels.exact_process*.nbi"), recursive=True)
               for d in dirs)


def _one_line(e) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= MAX_LINE else f"{text[:MAX_LINE]}... ({len(text)} characters)"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
