#!/usr/bin/env python3
"""Sums collision_anatomy --json outputs (one per layout) into one table row per policy.

  bench/anatomy_table.py NAME=FILE[,FILE...] [NAME=...] [--out FILE.md]

For each NAME: episodes, wall collisions, those with a pedestrian within 0.8 m of the robot, where that
pedestrian was (ahead, beside, behind: within 45 degrees of the heading, 45-135, beyond), how many came while
reversing and the robot's mean speed then (episode-weighted over the files).
"""
import argparse, json, sys

ap = argparse.ArgumentParser()
ap.add_argument('runs', nargs='+')
ap.add_argument('--out')
a = ap.parse_args()
lines = ['| policy | layouts | episodes | wall collisions | with a pedestrian within 0.8 m | ahead | beside | behind | '
         'reversing | mean robot v (m/s) |', '|---|---|---|---|---|---|---|---|---|---|']
for run in a.runs:
    name, _, files = run.partition('=')
    if not name or not files:
        sys.exit(f'anatomy_table: {run!r}: expected NAME=FILE[,FILE...]')
    tot = dict(episodes=0, total=0, near=0, ahead=0, beside=0, behind=0, reversing=0, v=0.0)
    paths = files.split(',')
    for path in paths:
        d = json.load(open(path))
        w = d['wall_collisions']
        tot['episodes'] += d['episodes']
        tot['total'] += w['total']
        tot['near'] += w['pedestrian_within_0_8_m']
        for k in ('ahead', 'beside', 'behind', 'reversing'):
            tot[k] += w[k]
        if w['mean_robot_v'] is not None:
            tot['v'] += w['mean_robot_v'] * w['pedestrian_within_0_8_m']
    v = f"{tot['v'] / tot['near']:.2f}" if tot['near'] else '-'
    lines.append(f"| {name} | {len(paths)} | {tot['episodes']} | {tot['total']} | {tot['near']} | {tot['ahead']} | "
                 f"{tot['beside']} | {tot['behind']} | {tot['reversing']} | {v} |")
text = '\n'.join(lines) + '\n'
if a.out:
    open(a.out, 'w').write(text)
print(text, end='')
