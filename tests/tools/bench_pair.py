"""Paired timing on a shared, noisy machine: two renderers measured in alternating rounds,
so that both see the same drift. Prints each round's M samples/s and ratio, then the
median ratio. Not part of the test suite.

    python3 tests/tools/bench_pair.py builds A B [--set SET] [--rounds N]
    python3 tests/tools/bench_pair.py mitsuba BENCH MITSUBA_SET [--set SET] [--rounds N]

`builds`: A and B are two `bench_render` binaries (copy target/release/examples/bench_render
aside before and after a change). Each round starts both at once, one thread each
(`--only SET --runs 3 --threads 1`), the start order swapped every round (the one started
first gains a few percent); the ratio is B / A.

`mitsuba`: BENCH is a `bench_render` binary, run on all cores (`--only SET --runs 3`),
alternating with `tests/tools/bench_mitsuba.py --runs 3 MITSUBA_SET` (`cornell`, or a
Mitsuba XML file: /tmp/living-room-flat/scene.xml from `tests/tools/living_room_flat.py`,
/tmp/street-mi/scene.xml from `cargo run --release --example export_mitsuba -- street
/tmp/street-mi`); the ratio is facade / Mitsuba. Needs DRJIT_LIBLLVM_PATH for the LLVM
variant (default here: /usr/lib/x86_64-linux-gnu/libLLVM-19.so).

SET is a `bench_render --only` set: cornell, living-room, street (default living-room).
"""

import argparse
import os
import re
import statistics
import subprocess
import sys

RATE = re.compile(r"([0-9.]+) M samples/s")


def fail(message):
    print(f"bench_pair: {message}", file=sys.stderr)
    sys.exit(2)


def rate(output, what):
    m = RATE.search(output)
    if not m:
        fail(f"no 'M samples/s' in the output of {what}:\n{output}")
    return float(m.group(1))


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        fail(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    return rate(p.stdout + p.stderr, " ".join(cmd))


def side_by_side(first, second):
    """Starts both commands at once and returns their rates, in the order given."""
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for c in (first, second)]
    rates = []
    for c, p in zip((first, second), procs):
        out, _ = p.communicate()
        if p.returncode != 0:
            fail(f"{' '.join(c)} failed ({p.returncode}):\n{out}")
        rates.append(rate(out, " ".join(c)))
    return rates


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["builds", "mitsuba"])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--set", default="living-room")
    ap.add_argument("--rounds", type=int, default=4)
    args = ap.parse_args()
    for exe in [args.a] + ([args.b] if args.mode == "builds" else []):
        if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
            fail(f"{exe}: not an executable file (a bench_render binary)")
    ratios = []
    if args.mode == "builds":
        cmd = lambda exe: [exe, "--only", args.set, "--runs", "3", "--threads", "1"]
        for i in range(args.rounds):
            if i % 2 == 0:
                ra, rb = side_by_side(cmd(args.a), cmd(args.b))
            else:
                rb, ra = side_by_side(cmd(args.b), cmd(args.a))
            ratios.append(rb / ra)
            print(f"round {i + 1}: A {ra:.3f}  B {rb:.3f}  B/A {rb / ra:.4f}", flush=True)
        print(f"median B/A over {args.rounds} rounds: {statistics.median(ratios):.4f}")
    else:
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
        tool = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_mitsuba.py")
        facade = [args.a, "--only", args.set, "--runs", "3"]
        mitsuba = [sys.executable, tool, "--runs", "3", args.b]
        for i in range(args.rounds):
            if i % 2 == 0:
                rm, rf = run(mitsuba), run(facade)
            else:
                rf, rm = run(facade), run(mitsuba)
            ratios.append(rf / rm)
            print(f"round {i + 1}: facade {rf:.3f}  Mitsuba {rm:.3f}  ratio {rf / rm:.3f}",
                  flush=True)
        print(f"median facade/Mitsuba over {args.rounds} rounds: {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
