#!/usr/bin/env python3
"""Checks bench/family_feature_table.py on results folders and a features file made up here, with figures
worked out by hand: S and the outcome shares by bin, two sources pooled into one row, the smallest value of a
list feature, rows of other families and incomplete rows left out, each row's pedestrian profile and evaluation
env, and the refusals (a source listed twice, a source without rows of the family, sources of one name under
different profiles, a layout without the feature, per-run counts that do not add up)."""
import json, os, subprocess, sys, tempfile, unittest

TOOL = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'family_feature_table.py')


def run(run_index, success, pc=0, oc=0, to=0, episodes=10):
    return {'run': run_index, 'seed': 1, 'episodes': episodes, 'success': success, 'pedestrian_collision': pc,
            'obstacle_collision': oc, 'timeout': to}


def row(policy, layout, peds, runs, complete=True):
    return {'policy': policy, 'layout': layout, 'pedestrians': peds, 'complete': complete, 'profile': 'paper',
            'per_run': runs}


def table_rows(text):
    return [[c.strip() for c in line.strip().strip('|').split('|')] for line in text.splitlines()
            if line.startswith('|')][2:]


class FamilyFeatureTable(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        t = self.tmp.name
        # FLAT-500000's narrowest hall is 1.1 m (a list feature), FLAT-500001's 1.5, FLAT-500002's 1.6.
        with open(os.path.join(t, 'features.jsonl'), 'w') as f:
            f.write('generated in 3 ms\n')
            for name, halls in (('FLAT-500000', [1.5, 1.1]), ('FLAT-500001', [1.5]), ('FLAT-500002', [1.6])):
                f.write(json.dumps({'name': name, 'features': {'corridor_widths': halls, 'rooms': 4}}) + '\n')
        self.a = self.results('a', [
            row('p', 'FLAT-500000', 6, [run(0, 4, pc=1, oc=5), run(1, 6, oc=3, to=1)]),  # S 50
            row('p', 'FLAT-500001', 6, [run(0, 8, oc=2), run(1, 8, pc=2)]),             # S 80
            row('p', 'FLAT-1', 6, [run(0, 0, oc=10)]),                                    # training layout
            row('p', 'FLAT-500002', 6, [run(0, 0, oc=10)], complete=False),              # incomplete
            row('q', 'FLAT-500000', 6, [run(0, 10)])])
        # Another seed of p, stored apart: on FLAT-500002 it is S 100 (10 of 10), on FLAT-500001 S 60 (6 of 10).
        self.b = self.results('b', [
            row('p', 'FLAT-500002', 6, [run(0, 10)]),
            row('p', 'FLAT-500001', 6, [run(0, 6, to=4)])])

    def tearDown(self):
        self.tmp.cleanup()

    def results(self, name, rows, env=None):
        """A results folder; `env` is its evaluation's env beside the paper profile."""
        d = os.path.join(self.tmp.name, name)
        os.makedirs(d)
        with open(os.path.join(d, 'results.json'), 'w') as f:
            json.dump({'rows': rows}, f)
        with open(os.path.join(d, 'spec.json'), 'w') as f:
            json.dump({'evaluate': {'env': {'pedestrians': {'profile': 'paper'}, **(env or {})}}}, f)
        return d

    def table(self, *groups, bins='1.2,1.55'):
        p = subprocess.run([sys.executable, TOOL, '--features', os.path.join(self.tmp.name, 'features.jsonl'),
                            '--family', 'FLAT-VAL', '--bins', bins, *groups], capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    def test_bins_pool_and_shares(self):
        rc, out, err = self.table(f'P={self.a}:p|{self.b}:p', f'Q={self.a}:q')
        self.assertEqual(rc, 0, err)
        self.assertEqual(table_rows(out), [
            # FLAT-500000 (1.1 m): 10 successes, 1 PC, 8 OC, 1 TO of 20 episodes.
            ['P', 'paper', '6', '< 1.2', '1', '50.0', '50.0', '5.0 / 40.0 / 5.0'],
            # FLAT-500001 (1.5 m) pooled over a and b: 22 of 30 (73.3); 2 PC, 2 OC, 4 TO of 30.
            ['P', 'paper', '6', '1.2-1.55', '1', '73.3', '73.3', '6.7 / 6.7 / 13.3'],
            # FLAT-500002 (1.6 m) from b only (a's row is incomplete): 10 of 10.
            ['P', 'paper', '6', '>= 1.55', '1', '100.0', '100.0', '0.0 / 0.0 / 0.0'],
            ['Q', 'paper', '6', '< 1.2', '1', '100.0', '100.0', '0.0 / 0.0 / 0.0']])

    def test_median_and_mean_over_the_layouts_of_a_bin(self):
        rc, out, err = self.table(f'P={self.a}:p|{self.b}:p', bins='1.2')
        self.assertEqual(rc, 0, err)
        # Above 1.2 m: FLAT-500001 73.3 and FLAT-500002 100; median and mean 86.7; 2 / 2 / 4 of 40 episodes.
        self.assertEqual(table_rows(out)[1], ['P', 'paper', '6', '>= 1.2', '2', '86.7', '86.7', '5.0 / 5.0 / 10.0'])

    def test_the_evaluation_env_is_named_and_profiles_are_not_pooled(self):
        c = self.results('c', [row('p', 'FLAT-500000', 6, [run(0, 7, oc=3)])], env={'waypoint_skip': 'in_sight'})
        rc, out, err = self.table(f'C={c}:p')
        self.assertEqual(rc, 0, err)
        self.assertEqual(table_rows(out), [['C', 'paper with env {"waypoint_skip":"in_sight"}', '6', '< 1.2', '1',
                                            '70.0', '70.0', '0.0 / 30.0 / 0.0']])
        rc, _, err = self.table(f'P={self.a}:p|{c}:p')
        self.assertNotEqual(rc, 0)
        self.assertIn('ran under paper with env {"waypoint_skip":"in_sight"}, an earlier source under paper', err)

    def test_refusals(self):
        cases = [((f'P={self.a}:p|{self.a}:p',), 'listed twice'),
                 ((f'P={self.b}:q',), 'no complete row of q on FLAT-VAL'),
                 ((f'P={self.a}',), 'expected DIR:POLICY')]
        for args, message in cases:
            rc, _, err = self.table(*args)
            self.assertNotEqual(rc, 0, args)
            self.assertIn(message, err, args)
        with open(os.path.join(self.tmp.name, 'features.jsonl'), 'w') as f:
            f.write(json.dumps({'name': 'FLAT-500000', 'features': {'corridor_widths': [1.1]}}) + '\n')
        rc, _, err = self.table(f'P={self.b}:p')
        self.assertNotEqual(rc, 0)
        self.assertIn('FLAT-500001: no feature "corridor_widths"', err)
        bad = self.results('bad', [row('p', 'FLAT-500000', 6, [run(0, 4, oc=5)])])
        rc, _, err = self.table(f'P={bad}:p')
        self.assertNotEqual(rc, 0)
        self.assertIn('outcomes sum to 9, not its 10 episodes', err)


if __name__ == '__main__':
    unittest.main()
