#!/usr/bin/python3
# Recomputes the reference statistics kept in tests/cli/review_cli_test.cpp (SimulatedStudy...) with scipy.stats
# from the known errors of the simulated study:
#   hipnav-cli review simulate --plan plans/demo.plan.json --out /tmp/s/study.csv --truth /tmp/s/truth.json
#   /usr/bin/python3 tests/data/review/scipy_reference.py /tmp/s/truth.json
# (Debian's python3-scipy; 3 groups of 30 trials in order.)
import json
import sys

import numpy as np
from scipy import stats

trials = json.load(open(sys.argv[1]))["trials"]
for key in ["position_error_mm", "direction_error_deg", "inclination_error_deg", "version_error_deg"]:
    groups = [np.array([t[key] for t in trials[30 * g:30 * g + 30]]) for g in range(3)]
    anova = stats.f_oneway(*groups)
    welch = stats.ttest_ind(groups[0], groups[2], equal_var=False)
    student = stats.ttest_ind(groups[0], groups[2])
    print('{"%s", {%s}, {%s}, %r, %r, %r, %r, %r, %r},' % (
        key, ", ".join(repr(float(g.mean())) for g in groups), ", ".join(repr(float(g.std(ddof=1))) for g in groups),
        float(anova.statistic), float(anova.pvalue), float(welch.statistic), float(welch.pvalue),
        float(student.statistic), float(student.pvalue)))
