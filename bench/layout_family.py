"""What the bench/*_table.py scripts share: the family of a generated layout, as the daemon names it
(server/results.cc LayoutFamily), the distribution of S over layouts (core/eval/stats.cc
LayoutDistribution), and the pedestrian profile and evaluation env a stored result row ran under."""
import copy, json


def family_of(layout):
    """FLAT-500003 -> FLAT-VAL, PROC-1000001 -> PROC-TEST, PROC-7 -> PROC; '' for any other layout."""
    prefix, _, seed = layout.rpartition('-')
    if prefix not in ('PROC', 'FLAT', 'ROOMS') or not seed.isdigit():
        return ''
    seed = int(seed)
    return prefix + ('-TEST' if seed >= 1000000 else '-VAL' if seed >= 500000 else '')


def quantile(sorted_values, q):
    """Linear-interpolated quantile of sorted values, as LayoutDistribution computes it."""
    pos = q * (len(sorted_values) - 1)
    i = int(pos)
    j = min(len(sorted_values) - 1, i + 1)
    return sorted_values[i] + (pos - i) * (sorted_values[j] - sorted_values[i])


def distribution(values):
    """S over layouts: mean, median, q25, q75, p10, the mean of the worst tenth of the layouts (at least one) and
    min, the keys and definitions of LayoutDistribution."""
    v = sorted(values)
    worst = max(1, len(v) // 10)
    return {'layouts': len(v), 'mean': sum(v) / len(v), 'median': quantile(v, 0.5), 'q25': quantile(v, 0.25),
            'q75': quantile(v, 0.75), 'p10': quantile(v, 0.1), 'worst_decile_mean': sum(v[:worst]) / worst,
            'min': v[0]}


def profile_of(spec, row):
    """The row's pedestrian profile, with the evaluation's other env settings (as socnav-report names them)."""
    env = copy.deepcopy(spec.get('evaluate', {}).get('env', {}))
    env.get('pedestrians', {}).pop('profile', None)
    if not env.get('pedestrians', True):
        env.pop('pedestrians')
    extra = f" with env {json.dumps(env, separators=(',', ':'), sort_keys=True)}" if env else ''
    return row.get('profile', '?') + extra
