#!/usr/bin/env python3
"""Checks bench/proc_bench_table.py on proc_bench outputs made up here, with figures worked out by hand: the
distribution of S over layouts and the outcome shares, one policy picked from a file and renamed, the
by-feature table, and the refusals (another benchmark, a summary that disagrees with its layouts, two
policies of one name, a policy the file lacks)."""
import json, os, statistics, subprocess, sys, tempfile, unittest

TOOL = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'proc_bench_table.py')


def policy(name, per_layout_s, outcomes, summary=None):
    """A proc_bench policy entry over len(per_layout_s) layouts (S as fractions)."""
    stored = summary or {'layouts': len(per_layout_s), 'median': statistics.median(per_layout_s)}
    return {'policy': name, 'spec': name, 'S': stored, 'outcomes': outcomes, 'episodes_per_s': 1.0,
            'by_feature': {'door 0.70-0.90 m': {'layouts': 2, 'median': 0.5, 'worst_decile_mean': 0.25}},
            'per_layout': [{'layout': f'PROC-{1000000 + i}', 'S': s, 'features': {}} for i, s in enumerate(per_layout_s)]}


def benchmark(policies, **override):
    d = {'layouts': {'count': 4, 'first': 'PROC-1000000'}, 'episodes_per_layout': 10, 'pedestrians': 3,
         'pedestrian_profile': 'paper', 'seed': 1, 'generation_and_scenes_s': 1.0, 'policies': policies}
    d.update(override)
    return d


def rows(text):
    return [[c.strip() for c in line.strip().strip('|').split('|')] for line in text.splitlines()
            if line.startswith('|')][2:]


class ProcBenchTable(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        # Policy a: S 0.2, 0.6, 0.8, 1.0 over 4 layouts of 10 episodes: 26 successes, 14 failures.
        self.a = self.write('a.json', benchmark([
            policy('a', [0.6, 0.2, 1.0, 0.8], {'success': 26, 'pedestrian_collision': 8, 'obstacle_collision': 4,
                                              'timeout': 2}),
            policy('ros-nav', [0.5, 0.5, 0.5, 0.5], {'success': 20, 'timeout': 20})]))
        self.b = self.write('b.json', benchmark([
            policy('ros-nav', [0.4, 0.4, 0.4, 0.4], {'success': 16, 'timeout': 24})]))

    def tearDown(self):
        self.tmp.cleanup()

    def write(self, name, d):
        path = os.path.join(self.tmp.name, name)
        with open(path, 'w') as f:
            json.dump(d, f)
        return path

    def table(self, *args):
        p = subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    def test_distribution_and_shares(self):
        rc, out, err = self.table(f'{self.a}:a')
        self.assertEqual(rc, 0, err)
        [r] = rows(out)
        # Sorted 20, 60, 80, 100: median 70, q25 at 0.75 -> 50, q75 at 2.25 -> 85, p10 at 0.3 -> 32, the worst
        # tenth of 4 layouts is one layout (20), mean 65, min 20; 8 / 4 / 2 of 40 episodes.
        self.assertEqual(r, ['a', '4', '40', '70.0', '[50.0, 85.0]', '32.0', '20.0', '65.0', '20.0', '20.0 / 10.0 / 5.0'])
        self.assertIn('4 layouts from PROC-1000000, 10 episodes each, 3 pedestrians, profile paper, root seed 1', out)

    def test_whole_file_and_rename(self):
        rc, out, err = self.table(self.a, f'ROS-NAV (b)={self.b}:ros-nav')
        self.assertEqual(rc, 0, err)
        self.assertEqual([r[0] for r in rows(out)], ['a', 'ros-nav', 'ROS-NAV (b)'])
        self.assertEqual(rows(out)[2][3], '40.0')

    def test_features(self):
        rc, out, err = self.table(f'{self.a}:a', '--features')
        self.assertEqual(rc, 0, err)
        self.assertIn('| door 0.70-0.90 m | 2 | 50.0 / 25.0 |', out)

    def test_refuses_two_policies_of_one_name(self):
        rc, out, err = self.table(self.a, self.b)
        self.assertNotEqual(rc, 0)
        self.assertIn('two policies are named "ros-nav"', err)

    def test_refuses_another_benchmark(self):
        other = self.write('c.json', benchmark([policy('c', [0.5] * 4, {'success': 20, 'timeout': 20})],
                                               pedestrians=6))
        rc, out, err = self.table(f'{self.a}:a', other)
        self.assertNotEqual(rc, 0)
        self.assertIn('different benchmarks: "pedestrians" is 6 against 3', err)

    def test_refuses_a_summary_that_disagrees(self):
        bad = self.write('d.json', benchmark([policy('d', [0.2, 0.4, 0.6, 0.8], {'success': 20, 'timeout': 20},
                                                     summary={'layouts': 4, 'median': 0.7})]))
        rc, out, err = self.table(bad)
        self.assertNotEqual(rc, 0)
        self.assertIn('its summary median 0.7 disagrees with its per-layout S', err)

    def test_refuses_a_missing_policy(self):
        rc, out, err = self.table(f'{self.b}:a')
        self.assertNotEqual(rc, 0)
        self.assertIn('has no policy "a" (it has ros-nav)', err)


if __name__ == '__main__':
    unittest.main()
