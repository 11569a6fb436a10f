#!/usr/bin/env python3
"""The table of the procedural test benchmark, from `proc_bench --json eval` outputs.

  bench/proc_bench_table.py [NAME=]FILE[:POLICY] [...] [--features] [--out FILE.md]

Each argument names one file and, after a colon, one of its policies (the file's "policy" name); without one,
every policy of the file. NAME= shows it under another name (two files may both hold "ros-nav"). For each
policy: the distribution of S over the layouts (median, IQR, 10th percentile, mean of the worst tenth of the
layouts, mean, min; computed from the file's per-layout S, and refused when the file's own summary disagrees)
and PC / OC / TO % over all its episodes. --features adds the median and worst-decile mean of S by layout
feature (door width bins, corridor width bins, skeleton kinds, hall obstacles), as proc_bench binned them.
Policies are compared only on the same benchmark: files that differ in layouts, episodes per layout,
pedestrians, pedestrian profile or root seed are refused, naming what differs.
"""
import argparse, json, sys

from layout_family import distribution

ap = argparse.ArgumentParser()
ap.add_argument('inputs', nargs='+', metavar='[NAME=]FILE[:POLICY]')
ap.add_argument('--features', action='store_true')
ap.add_argument('--out')
a = ap.parse_args()

# What makes two runs the same benchmark.
BENCHMARK_KEYS = ('layouts', 'episodes_per_layout', 'pedestrians', 'pedestrian_profile', 'seed')


def fail(message):
    sys.exit(f'proc_bench_table: {message}')


def load(path):
    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError) as e:
        fail(f'{path}: {e}')
    for k in BENCHMARK_KEYS + ('policies',):
        if k not in d:
            fail(f'{path}: no "{k}": not the output of proc_bench --json eval')
    return d


files, policies, names = {}, [], set()
for arg in a.inputs:
    name, sep, rest = arg.partition('=')
    if not sep:
        name, rest = '', arg
    path, _, wanted = rest.partition(':')
    if path not in files:
        files[path] = load(path)
    d = files[path]
    chosen = [p for p in d['policies'] if not wanted or p['policy'] == wanted]
    if not chosen:
        fail(f'{path} has no policy "{wanted}" (it has {", ".join(p["policy"] for p in d["policies"])})')
    if name and len(chosen) > 1:
        fail(f'{arg}: NAME= needs one policy (FILE:POLICY); {path} has {len(chosen)}')
    for p in chosen:
        shown = name or p['policy']
        if shown in names:
            fail(f'two policies are named "{shown}": give one of them NAME=')
        names.add(shown)
        policies.append((shown, path, p))

first_path, first = next(iter(files.items()))
for path, d in files.items():
    for k in BENCHMARK_KEYS:
        if d[k] != first[k]:
            fail(f'{path} and {first_path} are different benchmarks: "{k}" is {json.dumps(d[k])} against '
                 f'{json.dumps(first[k])}')

rows = []
for shown, path, p in policies:
    per_layout = p.get('per_layout', [])
    if len(per_layout) != first['layouts']['count']:
        fail(f'{path}: policy "{p["policy"]}" has {len(per_layout)} layouts, the benchmark {first["layouts"]["count"]}')
    st = distribution([100.0 * x['S'] for x in per_layout])
    for k, v in p['S'].items():
        if k in st and k != 'layouts' and abs(100.0 * v - st[k]) > 1e-6:
            fail(f'{path}: policy "{p["policy"]}": its summary {k} {v} disagrees with its per-layout S ({st[k] / 100})')
    outcomes = p['outcomes']
    episodes = sum(outcomes.values())
    if episodes != first['layouts']['count'] * first['episodes_per_layout']:
        fail(f'{path}: policy "{p["policy"]}" has {episodes} episodes, the benchmark '
             f'{first["layouts"]["count"] * first["episodes_per_layout"]}')
    share = {k: 100.0 * outcomes.get(k, 0) / episodes for k in ('pedestrian_collision', 'obstacle_collision', 'timeout')}
    rows.append((shown, st, share, episodes))


def pct(v):
    return f'{v:.1f}'


out = ['| policy | layouts | episodes | S median | S IQR | S p10 | S worst decile | S mean | S min | PC / OC / TO |',
       '|---|---|---|---|---|---|---|---|---|---|']
for shown, st, share, episodes in rows:
    out.append(f'| {shown} | {st["layouts"]} | {episodes} | {pct(st["median"])} | [{pct(st["q25"])}, {pct(st["q75"])}] | '
               f'{pct(st["p10"])} | {pct(st["worst_decile_mean"])} | {pct(st["mean"])} | {pct(st["min"])} | '
               f'{pct(share["pedestrian_collision"])} / {pct(share["obstacle_collision"])} / {pct(share["timeout"])} |')

if a.features:
    features = []
    for _, _, p in policies:
        for k in p.get('by_feature', {}):
            if k not in features:
                features.append(k)
    out += ['', '| feature | layouts | ' + ' | '.join(f'{s} S median / worst decile' for s, _, _ in policies) + ' |',
            '|---|---|' + '---|' * len(policies)]
    for k in sorted(features):
        cells, counts = [], set()
        for _, _, p in policies:
            f = p.get('by_feature', {}).get(k)
            if not f or not f.get('layouts'):
                cells.append('-')
                continue
            counts.add(f['layouts'])
            cells.append(f'{pct(100.0 * f["median"])} / {pct(100.0 * f["worst_decile_mean"])}')
        out.append(f'| {k} | {" / ".join(str(c) for c in sorted(counts))} | ' + ' | '.join(cells) + ' |')

lay = first['layouts']
out += ['', f'S in % of episodes per layout, over {lay["count"]} layouts from {lay["first"]}, '
        f'{first["episodes_per_layout"]} episodes each, {first["pedestrians"]} pedestrians, profile '
        f'{first["pedestrian_profile"]}, root seed {first["seed"]}; PC / OC / TO in % of all episodes. Files: '
        + ', '.join(sorted(files)) + '.']
text = '\n'.join(out) + '\n'
if a.out:
    with open(a.out, 'w') as f:
        f.write(text)
else:
    sys.stdout.write(text)
