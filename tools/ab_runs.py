#!/usr/bin/env python3
"""Before/after timing of mesofrac builds on a shared machine (docs/performance.md, "Measuring").

On a virtual machine whose speed drifts by tens of percent within the hour, one run of each
build says little: the builds must alternate, several rounds each, and be compared round by
round. This runs `BUILD run SCENE --out DIR --threads T --quiet [--steps S]` for every build in
turn, ROUNDS times, and prints per stage (summary.json `stage_seconds`) the minimum and the
median over the rounds of each build, the run's wall time, the fluid / DEM ratio of wet scenes,
and the final state hash of each build. Builds that end at different hashes are reported (exit
1): a change meant to keep the bits did not. Bad input exits 2, a run that fails exits 3.

    tools/ab_runs.py scenes/wet_100.toml --steps 3000 --threads 1 --rounds 3 \\
        --build before=/tmp/mesofrac.before --build after=target/release/mesofrac

Copy the "before" binary aside before rebuilding (`cp target/release/mesofrac /tmp/...`). The
runs go to OUT/NAME_rROUND; without --out each run's directory is deleted once its summary is
read, so nothing is left behind. Stage seconds are the pipeline's own timers, and the wall time
is the run's `wall_seconds` (its steps and final outputs; neither includes the specimen
generation).
"""
import argparse, json, os, re, shutil, statistics, subprocess, sys, tempfile

# the DEM stages, as benches/fluid.rs counts them (fluid / DEM)
DEM = ('collide', 'contacts', 'integrate', 'clumps', 'plates', 'monitor')


def bad(msg):
    """Refuses bad input as mesofrac does: the message on stderr, exit 2."""
    print(f'ab_runs: {msg}', file=sys.stderr)
    sys.exit(2)


def parse_build(text):
    name, sep, path = text.partition('=')
    if not sep or not name or not path:
        bad(f'--build {text!r}: give NAME=PATH')
    if not re.fullmatch(r'[A-Za-z0-9_.-]+', name) or name in ('.', '..'):
        bad(f'--build {text!r}: a name of letters, digits, _ . - (it names the run directories)')
    # the file checked is the file run: a bare name would be looked up on PATH
    path = os.path.abspath(path)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        bad(f'--build {text!r}: {path} is not an executable file')
    return name, path


def run_once(exe, scene, out, threads, steps):
    cmd = [exe, 'run', scene, '--out', out, '--threads', str(threads), '--quiet', '--force']
    if steps:
        cmd += ['--steps', str(steps)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        print(f'ab_runs: {" ".join(cmd)} could not start: {e}', file=sys.stderr)
        sys.exit(3)
    if p.returncode != 0:
        print(f'ab_runs: {" ".join(cmd)} failed (exit {p.returncode}):\n{p.stderr}', file=sys.stderr)
        sys.exit(3)
    with open(os.path.join(out, 'summary.json')) as f:
        return json.load(f)


def value(st, r):
    """Row `st` of one run's summary `r` (seconds, or the fluid / DEM ratio); None where the
    run has no such value (a stage its build lacks, or no fluid stage)."""
    s = r['stage_seconds']
    if st == 'wall':
        return r['wall_seconds']
    if st == 'fluid / DEM':
        fl = sum(v for k, v in s.items() if k.startswith('fluid'))
        dem = sum(s.get(k, 0.0) for k in DEM)
        return fl / dem if fl > 0.0 and dem > 0.0 else None
    return s.get(st)


def table(names, results):
    """The rows: (row name, per build the values over its rounds, or None where a round has
    none), stages in name order, then wall and fluid / DEM; rows no build has are left out."""
    stages = sorted({k for n in names for r in results[n] for k in r['stage_seconds']})
    rows = []
    for st in stages + ['wall', 'fluid / DEM']:
        cells = []
        for n in names:
            vals = [value(st, r) for r in results[n]]
            cells.append(None if any(v is None for v in vals) else vals)
        if all(c is None for c in cells):
            continue
        rows.append((st, cells))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('scene')
    ap.add_argument('--build', action='append', default=[], metavar='NAME=PATH', help='a build to time (two or more)')
    ap.add_argument('--rounds', type=int, default=3, help='runs of each build, alternating (default 3)')
    ap.add_argument('--threads', type=int, default=1)
    ap.add_argument('--steps', type=int, default=0, help='steps per run (default: the whole run)')
    ap.add_argument('--out', help='keep the runs in OUT/NAME_rROUND')
    a = ap.parse_args()
    if len(a.build) < 2:
        bad('give at least two --build NAME=PATH')
    builds = [parse_build(b) for b in a.build]
    names = [n for n, _ in builds]
    if len(set(names)) != len(names):
        bad('the build names must differ')
    if a.rounds < 1 or a.threads < 0 or a.steps < 0:
        bad('--rounds must be at least 1, --threads (0 = all cores) and --steps at least 0')
    if not os.path.isfile(a.scene):
        bad(f'{a.scene}: no such scene file')
    out = a.out or tempfile.mkdtemp(prefix='ab_runs_')
    results = {n: [] for n in names}
    try:
        for r in range(a.rounds):
            for n, exe in builds:
                d = os.path.join(out, f'{n}_r{r}')
                results[n].append(run_once(exe, a.scene, d, a.threads, a.steps))
                if not a.out:
                    shutil.rmtree(d, ignore_errors=True)
                s = results[n][-1]
                print(f'round {r + 1}/{a.rounds} {n}: wall {s["wall_seconds"]:.2f} s, hash {s["final_state_hash"][:12]}', file=sys.stderr)
    finally:
        if not a.out:
            shutil.rmtree(out, ignore_errors=True)
    print(f'{a.scene}, {a.threads} thread(s), {a.steps or "all"} steps, {a.rounds} alternating rounds; seconds, min / median over the rounds\n')
    print('| stage | ' + ' | '.join(names) + ' |')
    print('|---|' + '---|' * len(names))
    for st, cells in table(names, results):
        txt = []
        for vals in cells:
            if vals is None:
                txt.append('-')
            else:
                txt.append(f'{min(vals):.3f} / {statistics.median(vals):.3f}')
        print(f'| {st} | ' + ' | '.join(txt) + ' |')
    hashes = {n: {r['final_state_hash'] for r in results[n]} for n in names}
    print()
    for n in names:
        print(f'final hash {n}: {", ".join(sorted(h[:12] for h in hashes[n]))}')
    unsteady = [n for n in names if len(hashes[n]) > 1]
    if unsteady:
        print(f'ab_runs: the rounds of {", ".join(unsteady)} end at different state hashes (a run that does not repeat itself)', file=sys.stderr)
        return 1
    if len({h for hs in hashes.values() for h in hs}) != 1:
        print('ab_runs: the builds end at different state hashes', file=sys.stderr)
        return 1
    print('same final hash in every run')
    return 0


if __name__ == '__main__':
    sys.exit(main())
