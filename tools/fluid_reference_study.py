#!/usr/bin/env python3
"""Fluid numerics against the reference setting, with realizations (docs/accuracy.md, section 2,
"The fluid defaults against the reference setting").

Every case is the scene with a few [numerics] keys changed, run as N realizations: realization j
has dt_safety x (1 - j STEP) (default STEP 1e-4, as `mesofrac accuracy`; 1e-9 realizations of a
wet specimen can stay on one branch of the fracture). The first case is the reference. Printed
and written to OUT/summary.md: per case the mean and scatter of f_c and of the strain at peak,
the difference of the means to the reference with its standard error, and the RMS difference of
the mean stress and mean pore-pressure curves up to the reference's peak and up to 70 % of it
(stress in % of the peak, pore pressure in % of its largest excess over the initial value).

    tools/fluid_reference_study.py scenes/wet_100.toml --out study20 --size 0.02 --realizations 8 \\
        --case ref="flow_interval=1,pressure_tolerance=1e-12,remesh_check_interval=1" \\
        --case default= --case fi4="flow_interval=4" --jobs 2

Runs are `mesofrac run CASE.toml --out DIR --threads 1 --quiet`; a finished run (DIR/summary.json)
is not redone. Needs a release build (`cargo build --release`) or --exe. Each run keeps its
replay/ (about 23 MB at 20 mm); `--drop-replays` deletes it once the run has finished (the table
needs only summary.json and curve.csv), for studies of hundreds of runs; `--no-pictures` runs
them without the PNG pictures (about 6 MB a run). A finished run made with or without pictures
counts as the same case either way.

`--pool DIR` (repeatable) adds the runs of another study of the same scene, size and cases whose
realizations have other time steps (made with another --dt-safety, for example half a step off:
0.3 x (1 - 0.5 STEP)) to every case's statistics: the reference's own sampling error is shared by
every row, so more reference runs tighten every comparison. DIR's runs must be finished; nothing
is run there.

    tools/fluid_reference_study.py scenes/wet_100.toml --out study20h --size 0.02 --realizations 8 \\
        --dt-safety 0.299985 --case ref=... --case default= --pool study20
"""
import argparse, csv, json, math, os, re, shutil, subprocess, sys
from concurrent.futures import ThreadPoolExecutor


def case_text(base, size, keys, dt_safety, pictures=True):
    t = base
    if size:
        t, n = re.subn(r'(?m)^(width|height)\s*=.*$', lambda m: f'{m.group(1)} = {size}', t, count=2)
        if n != 2:
            bad('--size: the scene needs width and height in [specimen]')
    if not pictures:
        if sets_pictures(t):
            bad('--no-pictures: give the scene without a pictures key; the option sets it')
        if re.search(r'(?m)^\[output\]\s*$', t):
            t = re.sub(r'(?m)^\[output\]\s*$', '[output]\n' + NO_PICTURES, t, count=1)
        else:
            t = t.rstrip() + '\n\n[output]\n' + NO_PICTURES + '\n'
    lines = [f'dt_safety = {dt_safety!r}'] + [f'{k} = {v}' for k, v in keys]
    if '[numerics]' in t:
        bad('give the scene without a [numerics] table; the cases set it')
    return t.rstrip() + '\n\n[numerics]\n' + '\n'.join(lines) + '\n'


# what --no-pictures adds to a case's [output] table (results do not depend on it)
NO_PICTURES = 'pictures = false'


def case_texts(base, size, keys, dt_safety):
    """The texts a finished run of this case may hold: made with or without pictures (results
    do not depend on them; without, only when the scene leaves the key to the option)."""
    return [case_text(base, size, keys, dt_safety, pictures=p) for p in (True, False) if p or not sets_pictures(base)]


def sets_pictures(t):
    """The scene text sets the pictures key itself."""
    return re.search(r'(?m)^\s*pictures\s*=', t) is not None


def bad(msg):
    """Refuses bad input as mesofrac does: the message on stderr, exit 2."""
    print(f'fluid_reference_study: {msg}', file=sys.stderr)
    sys.exit(2)


def parse_keys(s):
    keys = [tuple(kv.split('=', 1)) for kv in s.split(',') if kv]
    for kv in keys:
        if len(kv) != 2 or not kv[0] or not kv[1]:
            bad(f'--case: "{"=".join(kv)}" is not key=value')
    return keys


def load(d):
    j = json.load(open(os.path.join(d, 'summary.json')))
    rows = [(float(r['stress_mpa']), float(r['mean_pore_pressure_mpa'])) for r in csv.DictReader(open(os.path.join(d, 'curve.csv')))]
    return j, rows


def mean_sd(v):
    m = sum(v) / len(v)
    return m, (math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0)


def mean_curve(runs):
    n = min(len(r[1]) for r in runs)
    return [tuple(sum(r[1][i][k] for r in runs) / len(runs) for k in (0, 1)) for i in range(n)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('scene')
    ap.add_argument('--out', required=True)
    ap.add_argument('--case', action='append', required=True, help='NAME=key=value,key=value (the first is the reference)')
    ap.add_argument('--size', help='specimen width and height (m), replacing the scene\'s')
    ap.add_argument('--realizations', type=int, default=8)
    ap.add_argument('--step', type=float, default=1e-4, help='relative dt_safety change between realizations')
    ap.add_argument('--dt-safety', type=float, default=0.3)
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--drop-replays', action='store_true', help="delete each finished run's replay/ (keeps summary.json, curve.csv, pictures)")
    ap.add_argument('--no-pictures', action='store_true', help='runs write no PNG pictures (pictures = false in [output]; about 6 MB and 0.1 s a run)')
    ap.add_argument('--pool', action='append', default=[], help="another finished study's directory whose runs of the same cases join the statistics")
    ap.add_argument('--exe', default=os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'target', 'release', 'mesofrac'))
    a = ap.parse_args()
    base = open(a.scene).read()
    cases = []
    if a.realizations < 2:
        bad('--realizations: at least 2 (the table needs a scatter)')
    for c in a.case:
        if '=' not in c or not c.split('=', 1)[0]:
            bad(f'--case {c}: give NAME=key=value,... (NAME= for the scene as it is)')
        name, keys = c.split('=', 1)
        cases.append((name, parse_keys(keys)))
    os.makedirs(a.out, exist_ok=True)
    runs = []
    for name, keys in cases:
        for j in range(a.realizations):
            run = os.path.join(a.out, f'{name}_{j}')
            dts = a.dt_safety * (1 - j * a.step)
            text = case_text(base, a.size, keys, dts, pictures=not a.no_pictures)
            if os.path.exists(run + '.toml'):
                if open(run + '.toml').read() not in case_texts(base, a.size, keys, dts):
                    bad(f'{run}.toml holds another setting; use another --out')
            else:
                # an existing case file stays as it was (it says how its run was made)
                open(run + '.toml', 'w').write(text)
            runs.append(run)

    # the pooled studies first: nothing runs for a pool that cannot join
    steps_seen = {(name, a.dt_safety * (1 - j * a.step)) for name, _ in cases for j in range(a.realizations)}
    for d in a.pool:
        for name, keys in cases:
            for j in range(a.realizations):
                run = os.path.join(d, f'{name}_{j}')
                if not os.path.exists(os.path.join(run, 'summary.json')) or not os.path.exists(run + '.toml'):
                    bad(f'--pool {d}: {run} has not finished (run that study first)')
                text = open(run + '.toml').read()
                m = re.search(r'(?m)^dt_safety = (.*)$', text)
                dts = float(m.group(1)) if m else None
                if dts is None or text not in case_texts(base, a.size, keys, dts):
                    bad(f'--pool {d}: {run}.toml is not case {name} of this scene and size')
                if (name, dts) in steps_seen:
                    bad(f'--pool {d}: {run} repeats the realization with dt_safety {dts!r}; pool studies made with another --dt-safety')
                steps_seen.add((name, dts))

    def one(run):
        if not os.path.exists(os.path.join(run, 'summary.json')):
            r = subprocess.run([a.exe, 'run', run + '.toml', '--out', run, '--threads', '1', '--quiet'], capture_output=True, text=True)
            if r.returncode != 0:
                raise SystemExit(f'fluid_reference_study: {run} failed (exit {r.returncode}): {r.stderr.strip()}')
        if a.drop_replays:
            shutil.rmtree(os.path.join(run, 'replay'), ignore_errors=True)

    with ThreadPoolExecutor(a.jobs) as pool:
        list(pool.map(one, runs))
    data = {name: [load(os.path.join(a.out, f'{name}_{j}')) for j in range(a.realizations)] for name, _ in cases}
    for d in a.pool:
        for name, _ in cases:
            data[name] += [load(os.path.join(d, f'{name}_{j}')) for j in range(a.realizations)]
    ref_name = cases[0][0]
    ref = data[ref_name]
    rc = mean_curve(ref)
    ipk = max(range(len(rc)), key=lambda i: rc[i][0])
    i70 = next(i for i in range(len(rc)) if rc[i][0] > 0.7 * rc[ipk][0])
    p0 = rc[0][1]
    fr, sr = mean_sd([r[0]['strength_mpa'] for r in ref])
    er, ser = mean_sd([r[0]['strain_at_peak'] for r in ref])
    sets = f'dt_safety {a.dt_safety} x (1 - j {a.step:g})' + ''.join(f', and those of {d}' for d in a.pool)
    out = [f'{a.scene}' + (f' at {a.size} m' if a.size else '') + f', {len(ref)} realizations per case ({sets}); reference `{ref_name}`: f_c {fr:.2f} +- {sr:.2f} MPa, strain at peak {100 * er:.4f} +- {100 * ser:.4f} %.',
           '', '| case | keys | f_c MPa (mean +- sd) | f_c vs reference | strain at peak vs reference | stress RMS to peak / 70 % | p_mean RMS to peak / 70 % | steps |', '|---|---|---|---|---|---|---|---|']
    for name, keys in cases:
        rs = data[name]
        f, sf = mean_sd([r[0]['strength_mpa'] for r in rs])
        e, se = mean_sd([r[0]['strain_at_peak'] for r in rs])
        n = len(rs)
        df, sdf = 100 * (f / fr - 1), 100 * math.sqrt(sf ** 2 / n + sr ** 2 / len(ref)) / fr
        de, sde = 100 * (e / er - 1), 100 * math.sqrt(se ** 2 / n + ser ** 2 / len(ref)) / er
        cc = mean_curve(rs)
        rms = []
        for end in (ipk, i70):
            m = min(end + 1, len(cc))
            excess = max(abs(x[1] - p0) for x in rc[:end + 1])
            rms.append((100 * math.sqrt(sum(((cc[i][0] - rc[i][0]) / rc[ipk][0]) ** 2 for i in range(m)) / m),
                        100 * math.sqrt(sum(((cc[i][1] - rc[i][1]) / excess) ** 2 for i in range(m)) / m)))
        steps = sum(r[0]['steps'] for r in rs) / n
        keys_s = ', '.join(f'{k} {v}' for k, v in keys) or 'defaults'
        if name == ref_name:
            out.append(f'| {name} | {keys_s} | {f:.2f} +- {sf:.2f} | reference | reference | 0 | 0 | {steps:.0f} |')
        else:
            out.append(f'| {name} | {keys_s} | {f:.2f} +- {sf:.2f} | {df:+.2f} % +- {sdf:.2f} | {de:+.2f} % +- {sde:.2f} | {rms[0][0]:.2f} / {rms[1][0]:.2f} % | {rms[0][1]:.2f} / {rms[1][1]:.2f} % | {steps:.0f} |')
    text = '\n'.join(out) + '\n'
    print(text)
    open(os.path.join(a.out, 'summary.md'), 'w').write(text)


if __name__ == '__main__':
    main()
