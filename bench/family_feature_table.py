#!/usr/bin/env python3
"""S of a family of generated layouts by one layout feature, from the daemon's stored results.

  bench/family_feature_table.py --features FILE.jsonl --family FAMILY [--feature KEY] --bins E1,E2,...
                                NAME=DIR:POLICY[|DIR:POLICY...] [...] [--out FILE.md]

FILE.jsonl holds one line per layout as `socnav-layouts flat|rooms|proc FIRST COUNT --json` prints it (lines
not starting with '{' are skipped); KEY is one of its `features` (default corridor_widths, the hall width of an
apartment), a list feature taken at its smallest value (the narrowest hall). The bin edges split the feature
into "< E1", "E1-E2", ..., ">= En". Each NAME groups the rows of POLICY in DIR/results.json (a folder that
socnav-report --export wrote), several sources pooled (a policy's seeds stored apart); only the complete
rows of FAMILY's layouts (bench/layout_family.py) count. For every NAME, pedestrian count and bin: the
pedestrian profile and evaluation env (as socnav-report names them), the layouts, the median and mean over them
of each layout's S, and PC / OC / TO % of all their episodes, all from the rows' per-run outcome counts.
Refused, naming what: a source listed twice, a source with no complete row of the family, sources of one NAME
under different profiles, a layout without the feature, a row whose per-run counts do not sum to its episodes.
"""
import argparse, json, os, statistics, sys

from layout_family import family_of, profile_of


def fail(message):
    sys.exit(f'family_feature_table: {message}')


def load_features(path, key):
    values = {}
    with open(path) as f:
        for line in f:
            if not line.startswith('{'):
                continue
            d = json.loads(line)
            v = d.get('features', {}).get(key)
            if isinstance(v, list):
                v = min(v) if v else None
            if v is not None:
                values[d['name']] = float(v)
    return values


def bin_names(edges):
    fmt = lambda e: f'{e:g}'
    names = [f'< {fmt(edges[0])}']
    names += [f'{fmt(lo)}-{fmt(hi)}' for lo, hi in zip(edges, edges[1:])]
    return names + [f'>= {fmt(edges[-1])}']


def bin_of(value, edges):
    return sum(value >= e for e in edges)


def load_group(spec, family):
    """NAME=DIR:POLICY|... -> (NAME, profile, {(layout, pedestrians): [success, pc, oc, to, episodes]})."""
    name, sep, sources = spec.partition('=')
    if not sep or not name or not sources:
        fail(f'"{spec}": expected NAME=DIR:POLICY[|DIR:POLICY...]')
    counts, seen, profile = {}, set(), None
    for source in sources.split('|'):
        d, sep, policy = source.partition(':')
        if not sep or not policy:
            fail(f'"{source}": expected DIR:POLICY')
        key = (os.path.normpath(d), policy)
        if key in seen:
            fail(f'{name}: {d}:{policy} listed twice')
        seen.add(key)
        with open(os.path.join(d, 'results.json')) as f:
            rows = json.load(f)['rows']
        with open(os.path.join(d, 'spec.json')) as f:
            spec_doc = json.load(f)
        used = 0
        for row in rows:
            if row['policy'] != policy or not row.get('complete') or family_of(row['layout']) != family:
                continue
            used += 1
            p = profile_of(spec_doc, row)
            if profile not in (None, p):
                fail(f'{name}: {d}:{policy} ran under {p}, an earlier source under {profile}')
            profile = p
            c = counts.setdefault((row['layout'], row['pedestrians']), [0, 0, 0, 0, 0])
            for run in row['per_run']:
                parts = [run['success'], run['pedestrian_collision'], run['obstacle_collision'], run['timeout']]
                if sum(parts) != run['episodes']:
                    fail(f'{d}: {policy} on {row["layout"]} at {row["pedestrians"]}: run {run["run"]} outcomes '
                         f'sum to {sum(parts)}, not its {run["episodes"]} episodes')
                for i, v in enumerate(parts + [run['episodes']]):
                    c[i] += v
        if used == 0:
            fail(f'{d}: no complete row of {policy} on {family}')
    return name, profile, counts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('groups', nargs='+', metavar='NAME=DIR:POLICY[|DIR:POLICY...]')
    ap.add_argument('--features', required=True)
    ap.add_argument('--family', required=True)
    ap.add_argument('--feature', default='corridor_widths')
    ap.add_argument('--bins', required=True)
    ap.add_argument('--out')
    a = ap.parse_args()
    try:
        edges = sorted(float(e) for e in a.bins.split(','))
    except ValueError:
        fail(f'--bins "{a.bins}": expected numbers separated by commas')
    features = load_features(a.features, a.feature)
    names = bin_names(edges)
    lines = [f'| policy | profile | pedestrians | {a.feature} (m) | layouts | S median | S mean | PC / OC / TO |',
             '|---|---|---|---|---|---|---|---|']
    for spec in a.groups:
        name, profile, counts = load_group(spec, a.family)
        for peds in sorted({p for _, p in counts}):
            by_bin = {}
            for (layout, p), c in sorted(counts.items()):
                if p != peds:
                    continue
                if layout not in features:
                    fail(f'{layout}: no feature "{a.feature}" in {a.features}')
                by_bin.setdefault(bin_of(features[layout], edges), []).append(c)
            for b in sorted(by_bin):
                cs = by_bin[b]
                s = [100.0 * c[0] / c[4] for c in cs]
                episodes = sum(c[4] for c in cs)
                pc, oc, to = (100.0 * sum(c[i] for c in cs) / episodes for i in (1, 2, 3))
                lines.append(f'| {name} | {profile} | {peds} | {names[b]} | {len(cs)} | {statistics.median(s):.1f} | '
                             f'{statistics.mean(s):.1f} | {pc:.1f} / {oc:.1f} / {to:.1f} |')
    text = '\n'.join(lines) + '\n'
    if a.out:
        with open(a.out, 'w') as f:
            f.write(text)
    sys.stdout.write(text)


if __name__ == '__main__':
    main()
