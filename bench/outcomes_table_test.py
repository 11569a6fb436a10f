#!/usr/bin/env python3
"""Checks bench/outcomes_table.py on episodes.csv files made up here: shares per pedestrian count, per layout
and per family (generated layouts by their family, others by name), and the refusal of a run without a name."""
import os, subprocess, sys, tempfile, unittest

TOOL = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'outcomes_table.py')
HEAD = 'layout,pedestrians,run,episode,seed,outcome,steps,path_length,time,pso_cm,return\n'


def write_run(root, name, episodes):
    d = os.path.join(root, name)
    os.makedirs(d)
    with open(os.path.join(d, 'episodes.csv'), 'w') as f:
        f.write(HEAD)
        for k, (layout, peds, outcome) in enumerate(episodes):
            f.write(f'{layout},{peds},0,{k},{k},{outcome},10,1.0,2.5,0.0,1.0\n')
    return d


def rows(text):
    return [[c.strip() for c in line.strip().strip('|').split('|')] for line in text.splitlines()[2:]]


class OutcomesTable(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        episodes = ([('FLAT-500000', 3, 'success')] * 3 + [('FLAT-500000', 3, 'obstacle_collision')] +
                    [('FLAT-500007', 6, 'pedestrian_collision'), ('FLAT-500007', 6, 'timeout')] +
                    [('WALLS-C', 3, 'success')] * 4)
        self.run = write_run(self.tmp.name, 'a', episodes)

    def tearDown(self):
        self.tmp.cleanup()

    def table(self, *args):
        p = subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    def test_by_pedestrians(self):
        rc, out, err = self.table(f'A={self.run}')
        self.assertEqual(rc, 0, err)
        # 3 pedestrians: 7 of 8 succeed, 1 wall collision; 6: one pedestrian collision, one timeout.
        self.assertEqual(rows(out), [['A', '3', '8', '87.5', '12.5', '0.0', '0.0'],
                                     ['A', '6', '2', '0.0', '0.0', '50.0', '50.0']])

    def test_by_family(self):
        rc, out, err = self.table(f'A={self.run}', '--by', 'family')
        self.assertEqual(rc, 0, err)
        got = {r[1]: r[2:] for r in rows(out)}
        self.assertEqual(got['FLAT-VAL, 3 pedestrians'], ['4', '75.0', '25.0', '0.0', '0.0'])
        self.assertEqual(got['FLAT-VAL, 6 pedestrians'], ['2', '0.0', '0.0', '50.0', '50.0'])
        self.assertEqual(got['WALLS-C, 3 pedestrians'], ['4', '100.0', '0.0', '0.0', '0.0'])

    def test_by_layout_and_refusal(self):
        rc, out, err = self.table(f'A={self.run}', '--by', 'layout')
        self.assertEqual(rc, 0, err)
        self.assertEqual({r[1]: r[2] for r in rows(out)}, {'FLAT-500000': '4', 'FLAT-500007': '2', 'WALLS-C': '4'})
        rc, _, err = self.table(self.run)
        self.assertNotEqual(rc, 0)
        self.assertIn('expected NAME=DIR', err)


if __name__ == '__main__':
    unittest.main()
