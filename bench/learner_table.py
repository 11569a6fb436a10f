#!/usr/bin/env python3
"""The table of a learner study, from exported experiments (socnav-report --export DIR).

  bench/learner_table.py DIR [DIR...] [--layouts WALLS-A,WALLS-B,WALLS-F,WALLS-C] [--families FLAT-VAL]
                         [--merge 'NAME=POLICY|POLICY...'] [--skip EXPERIMENT:POLICY]
                         [--skip-family EXPERIMENT:POLICY:FAMILY] [--out FILE.md]

Every DIR holds spec.json and results.json of one experiment. For each policy (rows merged over the
experiments, so seeds submitted as separate experiments join) and layout: S % as the mean over seeds, each
seed's S (the mean of its runs), and PC / OC / TO % over all episodes. Only the layouts asked for are
shown: a learner study is judged on training layouts and the validation layout. --families adds, for each
layout family named (results.json "families"), the median and worst-decile mean of S over its layouts, one
column per pedestrian count the family was evaluated with when there are several, and a second table gives
the same by seed (each seed's S on a layout is the mean of its runs there) with the mean over the layouts and
PC / OC / TO % over the family's episodes, then a row "all" with the seeds' episodes pooled per layout.
When the experiments ran under different profiles (pedestrians, env options), a policy's rows are kept apart
per profile and its name carries the profile. --merge shows the policies listed as one, NAME, each as a seed:
exported models of one training's seeds (a model's runs take the seed its policy file records); a merged
policy's family figures pool each layout's episodes over its members, as the daemon pools a policy's seeds.
A seed's episodes on a layout come from one experiment: a cell or family layout given by two is refused, and
--skip (a policy of one experiment) or --skip-family (a policy's family of one experiment, its other layouts
kept) says which to leave out.
"""
import argparse, json, os, sys
from collections import defaultdict

from layout_family import distribution, family_of, profile_of

ap = argparse.ArgumentParser()
ap.add_argument('dirs', nargs='+')
ap.add_argument('--layouts', default='WALLS-A,WALLS-B,WALLS-F,WALLS-C')
ap.add_argument('--families', default='')
ap.add_argument('--merge', action='append', default=[])
ap.add_argument('--skip', action='append', default=[],
                help="EXPERIMENT:POLICY, a policy's rows of one experiment left out (the same policy run in two)")
ap.add_argument('--skip-family', action='append', default=[],
                help="EXPERIMENT:POLICY:FAMILY, a policy's rows of one layout family in one experiment left out (its "
                     "other layouts kept: the family evaluated again elsewhere)")
ap.add_argument('--out')
a = ap.parse_args()
layouts = a.layouts.split(',')
families = [f for f in a.families.split(',') if f]
skipped = set(a.skip)
for k in skipped:
    if ':' not in k:
        sys.exit(f"learner_table: --skip {k!r}: expected EXPERIMENT:POLICY")
skipped_families = set()
for k in a.skip_family:
    parts = k.split(':')
    if len(parts) != 3 or not all(parts):
        sys.exit(f"learner_table: --skip-family {k!r}: expected EXPERIMENT:POLICY:FAMILY")
    skipped_families.add(tuple(parts))
merged = {}  # policy name -> the name it is shown under
for m in a.merge:
    name, _, members = m.partition('=')
    if not name or not members:
        sys.exit(f"learner_table: --merge {m!r}: expected NAME=POLICY|POLICY...")
    for member in members.split('|'):
        merged[member] = name

results = [(d, json.load(open(os.path.join(d, 'results.json'))), json.load(open(os.path.join(d, 'spec.json'))))
           for d in a.dirs]
# Experiment ids are per data folder, so two exports may share one; a folder given twice is refused.
given = set()
for d in a.dirs:
    if os.path.realpath(d) in given:
        sys.exit(f"learner_table: {d} is given twice: its episodes would count twice")
    given.add(os.path.realpath(d))


several = len({profile_of(spec, r) for _, res, spec in results for r in res['rows'] if r['layout'] in layouts}) > 1


def label(policy, profile):
    return f'{policy} [{profile}]' if several else policy


def one_source(sources, policy, seed, layout, pedestrians, experiment, folder, hint=''):
    """Seeds of one policy may come from several experiments, but one seed's episodes on a layout from one
    experiment only: a second folder giving them is refused, naming both."""
    first = sources.setdefault((policy, seed, layout, pedestrians), (experiment, folder))
    if first[1] != folder:
        sys.exit(f"learner_table: policy {policy!r} seed {seed} on {layout} ({pedestrians} pedestrians) is in "
                 f"both {first[0]} ({first[1]}) and {experiment} ({folder}): give one of them{hint}")


# (policy, layout, pedestrians) -> seed -> counts
cells = defaultdict(lambda: defaultdict(lambda: defaultdict(int)))
profiles, names = set(), []
source = {}  # (policy, seed, layout, peds) of a cell -> (the experiment, the folder) it came from
family_source = {}  # the same for a family's layouts
family_stats = {}  # (policy label, family, pedestrians) -> S statistics over its layouts
merged_layouts = defaultdict(lambda: defaultdict(lambda: [0, 0]))  # (label, family, peds) -> layout -> [S, n]
family_counts = defaultdict(set)  # family -> the pedestrian counts it was evaluated with
# (label, family, peds) -> seed -> layout -> [successes, episodes, pedestrian, obstacle collisions, timeouts]
seed_layouts = defaultdict(lambda: defaultdict(lambda: defaultdict(lambda: [0, 0, 0, 0, 0])))
OUTCOMES = ('success', 'episodes', 'pedestrian_collision', 'obstacle_collision', 'timeout')
for d, res, spec in results:
    for f in res.get('families', []):
        if (f"{res['experiment']}:{f['policy']}" in skipped
                or (res['experiment'], f['policy'], f['family']) in skipped_families):
            continue
        if f['family'] in families:
            family_counts[f['family']].add(f['pedestrians'])
            if f['policy'] not in merged:
                family_stats[(label(f['policy'], profile_of(spec, res)), f['family'], f['pedestrians'])] = f['S']
    names.append(f"{res['experiment']}: {spec.get('name', '')}")
    for r in res['rows']:
        if f"{res['experiment']}:{r['policy']}" in skipped:
            continue
        family = family_of(r['layout'])
        if (res['experiment'], r['policy'], family) in skipped_families:
            family = None  # left out of the family figures; a cell of its own only if asked for by --layouts
        if r['policy'] in merged and family in families and r.get('episodes'):
            pooled = merged_layouts[(label(merged[r['policy']], profile_of(spec, r)), family, r['pedestrians'])][r['layout']]
            pooled[0] += sum(run['success'] for run in r['per_run'])
            pooled[1] += sum(run['episodes'] for run in r['per_run'])
        policy = next((p for p in spec.get('policies', []) if p.get('name') == r['policy']), {})
        model_seed = policy.get('model_info', {}).get('seed')
        if family in families and r.get('episodes'):
            family_counts[family].add(r['pedestrians'])
            for run in r['per_run']:
                seed = run.get('seed', 0)
                if seed is None and model_seed is not None:
                    seed = model_seed
                k = (label(merged.get(r['policy'], r['policy']), profile_of(spec, r)), family, r['pedestrians'])
                one_source(family_source, k[0], seed, r['layout'], k[2], res['experiment'], d, ' (--skip-family)')
                per = seed_layouts[k][seed][r['layout']]
                for i, name in enumerate(OUTCOMES):
                    per[i] += run[name]
        if r['layout'] not in layouts or not r.get('episodes'):
            continue
        profiles.add(profile_of(spec, r))
        for run in r['per_run']:
            key = (label(merged.get(r['policy'], r['policy']), profile_of(spec, r)), r['layout'], r['pedestrians'])
            seed = run.get('seed', 0)
            if seed is None and model_seed is not None:
                seed = model_seed
            one_source(source, key[0], seed, key[1], key[2], res['experiment'], d)
            c = cells[key][seed]
            for k in OUTCOMES:
                c[k] += run[k]
            c['runs'] += 1

for key, per_layout in merged_layouts.items():
    if len(per_layout) >= 2:
        family_stats[key] = distribution([100.0 * k / n for k, n in per_layout.values()])
# Every policy with a cell on the layouts asked for or a family figure (an experiment may evaluate families only).
policies = sorted({p for p, _, _ in cells} | {p for p, _, _ in family_stats} | {p for p, _, _ in seed_layouts},
                  key=lambda p: (p != 'T1', p))
# One column per (family, pedestrian count); the count is named only where a family has several.
family_columns = [(f, n) for f in families for n in sorted(family_counts[f])]
column_name = {(f, n): f'{f} at {n} pedestrians' if len(family_counts[f]) > 1 else f for f, n in family_columns}
out = ['| policy | ' + ' | '.join(f'{l} S (seeds)' for l in layouts) +
       ''.join(f' | {column_name[c]} S median / worst decile' for c in family_columns) +
       ' | mean S | PC / OC / TO over all |',
       '|---|' + '---|' * (len(layouts) + len(family_columns) + 2)]
for p in policies:
    row, means, tot = [], [], defaultdict(int)
    for l in layouts:
        keys = [k for k in cells if k[0] == p and k[1] == l]
        if not keys:
            row.append('-')
            continue
        seeds = cells[keys[0]]
        per_seed = [100.0 * c['success'] / c['episodes'] for _, c in sorted(seeds.items())]
        m = sum(per_seed) / len(per_seed)
        means.append(m)
        for c in seeds.values():
            for k, v in c.items():
                tot[k] += v
        row.append(f"{m:.1f} ({' / '.join(f'{s:.0f}' for s in per_seed)})")
    for f, n in family_columns:
        st = family_stats.get((p, f, n))
        row.append(f"{st['median']:.1f} / {st['worst_decile_mean']:.1f}" if st else '-')
    n = max(tot['episodes'], 1)
    mean = f"{sum(means) / len(means):.1f}" if means else '-'
    outcomes = (f"{100.0 * tot['pedestrian_collision'] / n:.1f} / {100.0 * tot['obstacle_collision'] / n:.1f} / "
                f"{100.0 * tot['timeout'] / n:.1f}" if tot['episodes'] else '-')
    out.append(f'| {p} | ' + ' | '.join(row) + f' | {mean} | {outcomes} |')
if family_columns:
    out += ['', '| policy | family | seed | layouts | S median | S mean | S worst decile | PC / OC / TO |',
            '|---|---|---|---|---|---|---|---|']
    for p in policies:
        for f, n in family_columns:
            by_seed = sorted(seed_layouts.get((p, f, n), {}).items(), key=lambda x: str(x[0]))
            pooled = defaultdict(lambda: [0, 0, 0, 0, 0])
            for _, per_layout in by_seed:
                for layout, counts in per_layout.items():
                    pooled[layout] = [x + y for x, y in zip(pooled[layout], counts)]
            for seed, per_layout in by_seed + ([('all', pooled)] if len(by_seed) > 1 else []):
                v = [100.0 * c[0] / c[1] for c in per_layout.values() if c[1]]
                if len(v) < 2:
                    continue
                st = distribution(v)
                tot = [sum(c[i] for c in per_layout.values()) for i in range(5)]
                outcomes = ' / '.join(f'{100.0 * x / tot[1]:.1f}' for x in tot[2:])
                out.append(f"| {p} | {column_name[(f, n)]} | {seed} | {len(v)} | {st['median']:.1f} | "
                           f"{sum(v) / len(v):.1f} | {st['worst_decile_mean']:.1f} | {outcomes} |")
text = '\n'.join(out) + '\n\nPedestrian profile: ' + ', '.join(sorted(profiles)) + '. Experiments: ' + \
       '; '.join(names) + '.\n'
if a.out:
    open(a.out, 'w').write(text)
print(text)
