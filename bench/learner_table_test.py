#!/usr/bin/env python3
"""Checks bench/learner_table.py on exported experiments made up here, whose figures are worked out by hand:
per-seed S on a layout, a family's median and worst decile over its layouts, the per-seed family rows with
PC / OC / TO and the pooled row, policies merged over experiments, --skip and --skip-family, and the refusals."""
import json, os, subprocess, sys, tempfile, unittest

HERE = os.path.dirname(os.path.abspath(__file__))
TOOL = os.path.join(HERE, 'learner_table.py')
ENV = {'pedestrians': {'profile': 'paper'}}


def run(seed, episodes, success, pc=0, oc=0, number=0):
    return {'run': number, 'seed': seed, 'episodes': episodes, 'success': success, 'pedestrian_collision': pc,
            'obstacle_collision': oc, 'timeout': episodes - success - pc - oc}


def row(policy, layout, pedestrians, runs):
    episodes = sum(r['episodes'] for r in runs)
    return {'policy': policy, 'layout': layout, 'pedestrians': pedestrians, 'profile': 'paper', 'episodes': episodes,
            'S': 100.0 * sum(r['success'] for r in runs) / episodes, 'per_run': runs}


def export(root, name, experiment, policies, rows, families=()):
    d = os.path.join(root, name)
    os.makedirs(d)
    spec = {'name': name, 'policies': policies, 'evaluate': {'env': ENV}}
    with open(os.path.join(d, 'spec.json'), 'w') as f:
        json.dump(spec, f)
    with open(os.path.join(d, 'results.json'), 'w') as f:
        json.dump({'experiment': experiment, 'profile': 'paper', 'rows': rows, 'families': list(families)}, f)
    return d


def table(*args):
    p = subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def cells(text, first):
    """The cells of the markdown row whose first cells are `first`."""
    for line in text.splitlines():
        parts = [c.strip() for c in line.strip().strip('|').split('|')]
        if parts[:len(first)] == list(first):
            return parts
    raise AssertionError(f'no row {first} in\n{text}')


class LearnerTable(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        root = self.tmp.name
        # Policy A, seeds 1 and 2, on WALLS-C and on three FLAT-VAL layouts at 3 pedestrians.
        a = 'A'
        rows = [row(a, 'WALLS-C', 3, [run(1, 100, 90, pc=4, oc=6), run(2, 100, 80, pc=10, oc=5, number=1)])]
        flat = {'FLAT-500000': (60, 90), 'FLAT-500001': (40, 50), 'FLAT-500002': (100, 70)}
        for layout, (s1, s2) in flat.items():
            rows.append(row(a, layout, 3, [run(1, 100, s1, oc=100 - s1), run(2, 100, s2, pc=100 - s2)]))
        fam = {'policy': a, 'family': 'FLAT-VAL', 'pedestrians': 3,
               'S': {'layouts': 3, 'median': 75.0, 'worst_decile_mean': 45.0}}
        self.a = export(root, 'a', 'exp-000001', [{'name': a, 'train': {}}], rows, [fam])
        # Policy B in two experiments: seed 3 here, seed 4 there (one policy's seeds submitted apart).
        self.b3 = export(root, 'b3', 'exp-000002', [{'name': 'B', 'train': {}}],
                         [row('B', 'WALLS-C', 3, [run(3, 50, 25)])])
        self.b4 = export(root, 'b4', 'exp-000003', [{'name': 'B', 'train': {}}],
                         [row('B', 'WALLS-C', 3, [run(4, 50, 45)])])
        # Two exported models of one training, seeds in their model_info: merged, they pool per layout.
        models = [{'name': 'M (seed 1)', 'model': 'm-1', 'model_info': {'seed': 1}},
                  {'name': 'M (seed 2)', 'model': 'm-2', 'model_info': {'seed': 2}}]
        mrows = []
        for layout, (s1, s2) in {'FLAT-500000': (80, 20), 'FLAT-500001': (30, 30)}.items():
            mrows.append(row('M (seed 1)', layout, 3, [{**run(None, 100, s1, oc=100 - s1)}]))
            mrows.append(row('M (seed 2)', layout, 3, [{**run(None, 100, s2, oc=100 - s2)}]))
        self.m = export(root, 'm', 'exp-000004', models, mrows)

    def tearDown(self):
        self.tmp.cleanup()

    def test_per_seed_s_and_outcomes(self):
        rc, out, err = table(self.a, '--layouts', 'WALLS-C')
        self.assertEqual(rc, 0, err)
        c = cells(out, ['A'])
        self.assertEqual(c[1], '85.0 (90 / 80)')  # the mean over seeds, then each seed's S
        self.assertEqual(c[2], '85.0')  # mean S over the layouts shown
        self.assertEqual(c[3], '7.0 / 5.5 / 2.5')  # PC / OC / TO over all 200 episodes

    def test_family_figures(self):
        rc, out, err = table(self.a, '--layouts', 'WALLS-C', '--families', 'FLAT-VAL')
        self.assertEqual(rc, 0, err)
        # The family column is the daemon's figure, as exported.
        self.assertEqual(cells(out, ['A'])[2], '75.0 / 45.0')
        # Seed 1: S 60, 40, 100 -> median 60, mean 66.7, worst decile (the lowest one of three) 40; its failures
        # are all wall collisions.
        s1 = cells(out, ['A', 'FLAT-VAL', '1'])
        self.assertEqual(s1[3:7], ['3', '60.0', '66.7', '40.0'])
        self.assertEqual(s1[7], '0.0 / 33.3 / 0.0')  # 40 + 60 + 0 wall collisions of 300 episodes
        s2 = cells(out, ['A', 'FLAT-VAL', '2'])
        self.assertEqual(s2[3:7], ['3', '70.0', '70.0', '50.0'])
        self.assertEqual(s2[7], '30.0 / 0.0 / 0.0')
        # Pooled per layout: 75, 45, 85 -> median 75, worst 45.
        pooled = cells(out, ['A', 'FLAT-VAL', 'all'])
        self.assertEqual(pooled[3:7], ['3', '75.0', '68.3', '45.0'])
        self.assertEqual(pooled[7], '15.0 / 16.7 / 0.0')

    def test_seeds_from_two_experiments_join(self):
        rc, out, err = table(self.b3, self.b4, '--layouts', 'WALLS-C')
        self.assertEqual(rc, 0, err)
        self.assertEqual(cells(out, ['B'])[1], '70.0 (50 / 90)')
        # The same seed in two experiments is refused, naming both; so is one experiment given twice.
        again = export(self.tmp.name, 'b3-again', 'exp-000005', [{'name': 'B', 'train': {}}],
                       [row('B', 'WALLS-C', 3, [run(3, 50, 10)])])
        rc, _, err = table(self.b3, again, '--layouts', 'WALLS-C')
        self.assertNotEqual(rc, 0)
        self.assertIn('exp-000002', err)
        self.assertIn('exp-000005', err)
        rc, _, err = table(self.b3, self.b3, '--layouts', 'WALLS-C')
        self.assertNotEqual(rc, 0)
        self.assertIn('twice', err)

    def test_merged_models_pool_their_layouts(self):
        rc, out, err = table(self.m, '--layouts', 'WALLS-C', '--families', 'FLAT-VAL',
                             '--merge', 'M=M (seed 1)|M (seed 2)')
        self.assertEqual(rc, 0, err)
        # Pooled per layout: 50 and 30 -> median 40, worst decile 30.
        self.assertEqual(cells(out, ['M'])[2], '40.0 / 30.0')
        self.assertEqual(cells(out, ['M', 'FLAT-VAL', '1'])[3:5], ['2', '55.0'])
        self.assertEqual(cells(out, ['M', 'FLAT-VAL', '2'])[3:5], ['2', '25.0'])

    def test_skip_leaves_a_policy_of_one_experiment_out(self):
        rc, out, err = table(self.a, self.b3, '--layouts', 'WALLS-C', '--skip', 'exp-000002:B')
        self.assertEqual(rc, 0, err)
        self.assertNotIn('| B |', out)
        self.assertIn('| A |', out)
        rc, _, err = table(self.a, '--skip', 'B')
        self.assertNotEqual(rc, 0)
        self.assertIn('EXPERIMENT:POLICY', err)
        rc, _, err = table(self.a, '--merge', 'nothing')
        self.assertNotEqual(rc, 0)
        self.assertIn('NAME=POLICY', err)

    def test_a_family_layout_from_two_experiments_is_refused_or_skipped(self):
        # Policy A's seeds 1 and 2 on FLAT-VAL evaluated again in another experiment (as exported models are
        # evaluated after their training): merged, seed 1's FLAT-500000 would count twice.
        again = export(self.tmp.name, 'a-again', 'exp-000006', [{'name': 'A', 'train': {}}],
                       [row('A', 'FLAT-500000', 3, [run(1, 100, 60, oc=40)]),
                        row('A', 'FLAT-500001', 3, [run(1, 100, 40, oc=60)])])
        rc, _, err = table(self.a, again, '--layouts', 'WALLS-C', '--families', 'FLAT-VAL')
        self.assertNotEqual(rc, 0)
        self.assertIn('FLAT-500000', err)
        self.assertIn('exp-000001', err)
        self.assertIn('exp-000006', err)
        # The first experiment's FLAT-VAL left out: its WALLS-C stays, the family figures are the other's alone.
        rc, out, err = table(self.a, again, '--layouts', 'WALLS-C', '--families', 'FLAT-VAL',
                             '--skip-family', 'exp-000001:A:FLAT-VAL')
        self.assertEqual(rc, 0, err)
        self.assertEqual(cells(out, ['A'])[1], '85.0 (90 / 80)')
        s1 = cells(out, ['A', 'FLAT-VAL', '1'])
        self.assertEqual(s1[3:5], ['2', '50.0'])  # 60 and 40 from exp-000006 only
        self.assertNotIn('| A | FLAT-VAL | 2 |', out)
        rc, _, err = table(self.a, '--skip-family', 'exp-000001:A')
        self.assertNotEqual(rc, 0)
        self.assertIn('EXPERIMENT:POLICY:FAMILY', err)


if __name__ == '__main__':
    unittest.main()
