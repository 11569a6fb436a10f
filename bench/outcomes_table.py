#!/usr/bin/env python3
"""Outcome shares of socnav-worker evaluations, from their episodes.csv files.

  bench/outcomes_table.py NAME=DIR [NAME=DIR...] [--by pedestrians|layout|family] [--out FILE.md]

Every DIR holds the episodes.csv a `socnav-worker eval SPEC --out DIR` wrote. One row per NAME and value of
--by (default: the pedestrian count; family: a generated layout's family, as the daemon names it, with the
pedestrian count, any other layout by its name): the episodes, and S, wall collisions, pedestrian collisions
and timeouts as percentages of them.
"""
import argparse, csv, os, sys
from collections import defaultdict

from layout_family import family_of

ap = argparse.ArgumentParser()
ap.add_argument('runs', nargs='+')
ap.add_argument('--by', default='pedestrians', choices=['pedestrians', 'layout', 'family'])
ap.add_argument('--out')
a = ap.parse_args()


def key_of(row):
    if a.by == 'family':
        return f"{family_of(row['layout']) or row['layout']}, {row['pedestrians']} pedestrians"
    return row[a.by]


outcomes = [('success', 'S %'), ('obstacle_collision', 'wall collisions %'),
            ('pedestrian_collision', 'pedestrian collisions %'), ('timeout', 'timeouts %')]
lines = [f'| policy | {a.by} | episodes | ' + ' | '.join(t for _, t in outcomes) + ' |',
         '|---|---|---|' + '---|' * len(outcomes)]
for run in a.runs:
    name, _, d = run.partition('=')
    if not name or not d:
        sys.exit(f'outcomes_table: {run!r}: expected NAME=DIR')
    counts = defaultdict(lambda: defaultdict(int))
    with open(os.path.join(d, 'episodes.csv')) as f:
        for r in csv.DictReader(f):
            counts[key_of(r)][r['outcome']] += 1
    for key in sorted(counts, key=lambda k: (len(k), k)):
        c = counts[key]
        n = sum(c.values())
        lines.append(f'| {name} | {key} | {n} | ' + ' | '.join(f'{100.0 * c[o] / n:.1f}' for o, _ in outcomes) + ' |')
text = '\n'.join(lines) + '\n'
if a.out:
    open(a.out, 'w').write(text)
print(text, end='')
