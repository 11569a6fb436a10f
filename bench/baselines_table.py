#!/usr/bin/env python3
"""Tabulates an eval job's output folder (socnav-worker eval SPEC --out DIR: DIR/work/episodes.csv) beside the
paper's figures for one of its policies (ROS-NAV unless named: e.g. PI_T1).

  bench/baselines_table.py DIR [PAPER_CSV [PAPER_POLICY]] > table.md

Per cell (layout, pedestrians): S/C/PC/OC/TO in % and PSO in cm, means over the episodes so far (runs pooled),
with the paper's Table II/IV ROS-NAV row where there is one. Partial folders (a run in progress) work too.
"""
import csv, sys, collections

d = sys.argv[1]
paper_csv = sys.argv[2] if len(sys.argv) > 2 else 'configs/paper/results.csv'
paper_policy = sys.argv[3] if len(sys.argv) > 3 else 'ROS-NAV'
paper = {}
try:
    for r in csv.DictReader(open(paper_csv)):
        if r['policy'] == paper_policy:
            key = (r['test'], int(r['pedestrians']))
            if key not in paper or r['table'] == 'IV':
                paper[key] = r
except OSError:
    pass
cells = collections.OrderedDict()
import os
episodes = d + '/episodes.csv' if os.path.exists(d + '/episodes.csv') else d + '/work/episodes.csv'
for r in csv.DictReader(open(episodes)):
    if not r.get('pso_cm') or r.get('return') is None:
        continue  # a line still being written
    cells.setdefault((r['layout'], int(r['pedestrians'])), []).append(r)
print('| layout | peds | episodes | S | C | PC | OC | TO | PSO | paper S | C | PC | OC | TO | PSO |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for (lay, n), rows in cells.items():
    k = len(rows)
    pct = lambda o: 100.0 * sum(r['outcome'] == o for r in rows) / k
    s, pc, oc, to = pct('success'), pct('pedestrian_collision'), pct('obstacle_collision'), pct('timeout')
    pso = sum(float(r['pso_cm']) for r in rows) / k
    p = paper.get((lay, n))
    ps = ' | '.join(p[x] for x in ('S', 'C', 'PC', 'OC', 'TO', 'PSO')) if p else ' | '.join(['-'] * 6)
    print(f'| {lay} | {n} | {k} | {s:.1f} | {pc + oc:.1f} | {pc:.1f} | {oc:.1f} | {to:.1f} | {pso:.2f} | {ps} |')
