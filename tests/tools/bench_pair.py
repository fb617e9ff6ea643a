"""Paired timing on a shared, noisy machine: two renderers measured in alternating rounds,
so that both see the same drift. Prints each round's M samples/s and ratio, then the
median ratio. Not part of the test suite.

    python3 tests/tools/bench_pair.py builds A B [--set SET] [--rounds N]
    python3 tests/tools/bench_pair.py mitsuba BENCH MITSUBA_SET [--set SET] [--rounds N]
    python3 tests/tools/bench_pair.py targets BENCH [--set SET[,SET...]] [--rounds N]
    python3 tests/tools/bench_pair.py three A B MITSUBA_SET [--set SET] [--rounds N]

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

`targets`: the `mitsuba` comparison on each set of issue 12's speed target (the living
room and the demo street at least 1.2x Mitsuba, the Cornell box at least parity), writing
the two Mitsuba scenes first if they are missing (with `tests/tools/living_room_flat.py`,
which needs ../shared/scenes/living-room, and the `export_mitsuba` example beside BENCH),
then one line per set with its median and whether its rounds meet the target (all of
them above it, all below, or on both sides: undecided), after a line naming the machine:
facade's speed relative to Mitsuba's changes with the CPU by up to 1.5x (README,
Performance), so a figure means little without it. `--set` (comma-separated) measures only
those of the three.

`three`: two builds and Mitsuba, each on all cores as in `mitsuba`, in rounds that go
through the six orders of the three (the three rotations, then the three reversed; a
multiple of 6 rounds puts each side first, second and third, and after each of the
others, equally often): whether a change moves facade's
ratio to Mitsuba, when the machine drifts by more than the change between two `mitsuba`
runs. Prints A/Mitsuba, B/Mitsuba and B/A per round and their medians.

SET is a `bench_render --only` set: cornell, living-room, street (default living-room;
for `targets`, all three).
"""

import argparse
import os
import re
import statistics
import subprocess
import sys

RATE = re.compile(r"([0-9.]+) M samples/s")
HERE = os.path.dirname(os.path.abspath(__file__))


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


def machine():
    """The CPU's model name and family, whether it has AVX-512, and the cores we may use."""
    info = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                info.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    avx512 = "yes" if "avx512f" in info.get("flags", "").split() else "no"
    return (f"{info.get('model name', 'unknown CPU')}, cpu family {info.get('cpu family', '?')}, "
            f"AVX-512 {avx512}, {len(os.sched_getaffinity(0))} cores")


def against_mitsuba(bench, mitsuba_set, facade_set, rounds):
    """Alternating rounds of BENCH on `facade_set` and Mitsuba on `mitsuba_set`, each
    round's ratio printed; returns the ratios."""
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
    tool = os.path.join(HERE, "bench_mitsuba.py")
    facade = [bench, "--only", facade_set, "--runs", "3"]
    mitsuba = [sys.executable, tool, "--runs", "3", mitsuba_set]
    ratios = []
    for i in range(rounds):
        if i % 2 == 0:
            rm, rf = run(mitsuba), run(facade)
        else:
            rf, rm = run(facade), run(mitsuba)
        ratios.append(rf / rm)
        print(f"  {facade_set} round {i + 1}: facade {rf:.3f}  Mitsuba {rm:.3f}  "
              f"ratio {rf / rm:.3f}", flush=True)
    return ratios


def three(a, b, mitsuba_set, facade_set, rounds):
    """The `three` mode: builds A and B and Mitsuba in rounds of changing order."""
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
    tool = os.path.join(HERE, "bench_mitsuba.py")
    cmds = {"A": [a, "--only", facade_set, "--runs", "3"],
            "B": [b, "--only", facade_set, "--runs", "3"],
            "Mitsuba": [sys.executable, tool, "--runs", "3", mitsuba_set]}
    # The three rotations, then the three reversed: each third of six rounds puts each
    # side first, second and third once.
    orders = [("A", "B", "Mitsuba"), ("B", "Mitsuba", "A"), ("Mitsuba", "A", "B"),
              ("A", "Mitsuba", "B"), ("Mitsuba", "B", "A"), ("B", "A", "Mitsuba")]
    print(f"machine: {machine()}", flush=True)
    ratios = {"A/Mitsuba": [], "B/Mitsuba": [], "B/A": []}
    for i in range(rounds):
        order = orders[i % len(orders)]
        r = {n: run(cmds[n]) for n in order}
        ratios["A/Mitsuba"].append(r["A"] / r["Mitsuba"])
        ratios["B/Mitsuba"].append(r["B"] / r["Mitsuba"])
        ratios["B/A"].append(r["B"] / r["A"])
        print(f"round {i + 1} ({', '.join(order)}): A {r['A']:.3f}  B {r['B']:.3f}  "
              f"Mitsuba {r['Mitsuba']:.3f}  " + "  ".join(f"{k} {v[-1]:.3f}" for k, v in
                                                         ratios.items()), flush=True)
    print(f"medians over {rounds} rounds: " +
          ", ".join(f"{k} {statistics.median(v):.3f}" for k, v in ratios.items()))


# Issue 12's targets: (bench_render set, Mitsuba scene, the least facade / Mitsuba).
LIVING_ROOM_XML = "/tmp/living-room-flat/scene.xml"
STREET_XML = "/tmp/street-mi/scene.xml"
TARGETS = [("living-room", LIVING_ROOM_XML, 1.2), ("street", STREET_XML, 1.2),
           ("cornell", "cornell", 1.0)]


def write_scenes(bench, targets):
    """The Mitsuba scenes `targets` compare against, where missing."""
    needed = {mitsuba_set for _, mitsuba_set, _ in targets}
    if LIVING_ROOM_XML in needed and not os.path.isfile(LIVING_ROOM_XML):
        print("writing /tmp/living-room-flat (tests/tools/living_room_flat.py)", flush=True)
        p = subprocess.run([sys.executable, os.path.join(HERE, "living_room_flat.py")],
                           capture_output=True, text=True)
        if p.returncode != 0:
            fail(f"living_room_flat.py failed ({p.returncode}):\n{p.stderr}")
    if STREET_XML in needed and not os.path.isfile(STREET_XML):
        export = os.path.join(os.path.dirname(os.path.abspath(bench)), "export_mitsuba")
        if not os.access(export, os.X_OK):
            fail(f"{export}: missing (cargo build --release --examples builds it beside "
                 f"bench_render); it writes {STREET_XML}")
        print("writing /tmp/street-mi (export_mitsuba street)", flush=True)
        p = subprocess.run([export, "street", os.path.dirname(STREET_XML)],
                           capture_output=True, text=True)
        if p.returncode != 0:
            fail(f"export_mitsuba failed ({p.returncode}):\n{p.stderr}")


def targets(bench, sets, rounds):
    """The `targets` mode: each target of `sets` (comma-separated, or None for all)
    against Mitsuba, then a verdict a set."""
    chosen = TARGETS
    if sets is not None:
        wanted = sets.split(",")
        known = [t[0] for t in TARGETS]
        unknown = [w for w in wanted if w not in known]
        if unknown:
            fail(f"--set {sets}: no target for {', '.join(unknown)} "
                 f"(expected a comma-separated list of {', '.join(known)})")
        chosen = [t for t in TARGETS if t[0] in wanted]
    write_scenes(bench, chosen)
    print(f"machine: {machine()}", flush=True)
    results = []
    for facade_set, mitsuba_set, target in chosen:
        ratios = against_mitsuba(bench, mitsuba_set, facade_set, rounds)
        results.append((facade_set, target, statistics.median(ratios), ratios))
    print(f"machine: {machine()}")
    for facade_set, target, median, ratios in results:
        # A median from a few rounds on a noisy machine can land either side of the
        # target by chance; only rounds all on one side decide.
        if min(ratios) >= target:
            verdict = "meets it in every round"
        elif max(ratios) < target:
            verdict = "misses it in every round"
        else:
            side = "above" if median >= target else "below"
            verdict = (f"rounds on both sides, median {side}: undecided, run more rounds "
                       f"(--rounds) or on a quieter machine")
        print(f"{facade_set}: median facade/Mitsuba {median:.3f} over {len(ratios)} rounds "
              f"({min(ratios):.3f} to {max(ratios):.3f}); target {target:.1f}x: {verdict}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["builds", "mitsuba", "targets", "three"])
    ap.add_argument("a")
    ap.add_argument("b", nargs="?")
    ap.add_argument("c", nargs="?")
    ap.add_argument("--set")
    ap.add_argument("--rounds", type=int, default=4)
    # Intermixed: `three A B --set X SCENE` as well as `three A B SCENE --set X`.
    args = ap.parse_intermixed_args()
    if args.rounds < 1:
        fail(f"--rounds {args.rounds}: expected at least 1")
    wanted = {"targets": 1, "builds": 2, "mitsuba": 2, "three": 3}[args.mode]
    given = sum(x is not None for x in (args.a, args.b, args.c))
    if given != wanted:
        fail(f"{args.mode} takes {wanted} argument(s), got {given} (see the docstring at the "
             f"top of this file)")
    for exe in [args.a] + ([args.b] if args.mode in ("builds", "three") else []):
        if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
            fail(f"{exe}: not an executable file (a bench_render binary)")
    if args.mode == "targets":
        targets(args.a, args.set, args.rounds)
        return
    facade_set = args.set or "living-room"
    if args.mode == "three":
        three(args.a, args.b, args.c, facade_set, args.rounds)
    elif args.mode == "builds":
        cmd = lambda exe: [exe, "--only", facade_set, "--runs", "3", "--threads", "1"]
        ratios = []
        for i in range(args.rounds):
            if i % 2 == 0:
                ra, rb = side_by_side(cmd(args.a), cmd(args.b))
            else:
                rb, ra = side_by_side(cmd(args.b), cmd(args.a))
            ratios.append(rb / ra)
            print(f"round {i + 1}: A {ra:.3f}  B {rb:.3f}  B/A {rb / ra:.4f}", flush=True)
        print(f"median B/A over {args.rounds} rounds: {statistics.median(ratios):.4f}")
    else:
        print(f"machine: {machine()}", flush=True)
        ratios = against_mitsuba(args.a, args.b, facade_set, args.rounds)
        print(f"median facade/Mitsuba over {args.rounds} rounds: {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
