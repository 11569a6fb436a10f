#!/usr/bin/env python3
"""Writes a SAC benchmark run's figures beside the paper's: one trained policy's eval job (3 x 100 episodes per
cell) and its training job's perf and curves.

  bench/t1_table.py --label TEXT --train TRAIN_DIR --eval EVAL_DIR --out bench/results/t1_runN [--policy PI_T1]

TRAIN_DIR and EVAL_DIR are `socnav-worker train|eval SPEC --out DIR` folders. Writes OUT_table2.md,
OUT_table2.csv (per cell: S with its 95% Wilson interval and per-run values, C/PC/OC/TO %, PSO cm, mean path
length and time to goal over successes, and the paper's row for the policy where it has that cell),
OUT_result.json (label, perf, the eval result) and OUT_curves.csv (every training series).
"""
import argparse, csv, json, os

ap = argparse.ArgumentParser()
ap.add_argument('--label', required=True)
ap.add_argument('--train', required=True)
ap.add_argument('--eval', required=True)
ap.add_argument('--out', required=True)
ap.add_argument('--policy', default='PI_T1', help="the paper's policy name in configs/paper/results.csv")
ap.add_argument('--paper', default='configs/paper/results.csv')
a = ap.parse_args()

perf = json.load(open(os.path.join(a.train, 'work', 'perf.json')))
result = json.load(open(os.path.join(a.eval, 'work', 'result.json')))
paper = {}
for r in csv.DictReader(open(a.paper)):
    if r['policy'] == a.policy:
        paper.setdefault((r['test'], int(r['pedestrians'])), r)

cols = ['layout', 'pedestrians', 'runs', 'episodes', 'S', 'S_lo', 'S_hi', 'S_runs', 'C', 'PC', 'OC', 'TO', 'PSO',
        'path_length', 'time_to_goal', 'paper_S', 'paper_C', 'paper_PC', 'paper_OC', 'paper_TO', 'paper_PSO']
rows = []
for row in result['rows']:
    s = row['summary']
    p = paper.get((row['layout'], row['pedestrians']), {})
    rows.append({
        'layout': row['layout'], 'pedestrians': row['pedestrians'], 'runs': s['runs'], 'episodes': s['episodes'],
        'S': f"{s['S']:.1f}", 'S_lo': f"{s['S_ci'][0]:.1f}", 'S_hi': f"{s['S_ci'][1]:.1f}",
        'S_runs': '/'.join(f"{x:.0f}" for x in s['S_runs']),
        'C': f"{s['C']:.1f}", 'PC': f"{s['PC']:.1f}", 'OC': f"{s['OC']:.1f}", 'TO': f"{s['TO']:.1f}",
        'PSO': f"{s['PSO']:.2f}", 'path_length': f"{s['path_length']:.2f}", 'time_to_goal': f"{s['time_to_goal']:.1f}",
        **{'paper_' + k: p.get(k, '') for k in ('S', 'C', 'PC', 'OC', 'TO', 'PSO')}})

with open(a.out + '_table2.csv', 'w', newline='') as f:
    w = csv.DictWriter(f, cols)
    w.writeheader()
    w.writerows(rows)

dash = lambda v: v if v != '' else '-'
with open(a.out + '_table2.md', 'w') as f:
    f.write(f"### {a.label}\n\n")
    f.write('| layout | peds | S (95% CI) | S per run | C | PC | OC | TO | PSO cm | paper S | paper C | paper PSO |\n')
    f.write('|---|---|---|---|---|---|---|---|---|---|---|---|\n')
    for r in rows:
        f.write(f"| {r['layout']} | {r['pedestrians']} | {r['S']} ({r['S_lo']}-{r['S_hi']}) | {r['S_runs']} | {r['C']} | "
                f"{r['PC']} | {r['OC']} | {r['TO']} | {r['PSO']} | {dash(r['paper_S'])} | {dash(r['paper_C'])} | "
                f"{dash(r['paper_PSO'])} |\n")
    f.write(f"\nTraining: {perf['env_steps']} env steps, {perf['updates']} updates, wall {perf['wall_s']:.0f} s "
            f"({perf['wall_s_per_100k_steps']:.0f} s per 100k steps), {perf['update_ms']:.1f} ms per update, "
            f"{perf['updates_per_s']:.1f} updates/s, {perf['env_steps_per_s']:.0f} env steps/s.\n")

json.dump({'label': a.label, 'perf': perf, 'result': result}, open(a.out + '_result.json', 'w'), indent=1)
with open(a.out + '_curves.csv', 'w', newline='') as f:
    w = csv.writer(f)
    w.writerow(['series', 'step', 'value', 'wall_time'])
    for line in open(os.path.join(a.train, 'metrics.jsonl')):
        m = json.loads(line)
        w.writerow([m['series'], m['step'], f"{m['value']:.6g}", f"{m['wall_time']:.1f}"])
