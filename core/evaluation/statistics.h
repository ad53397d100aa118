// Group statistics of the post-operative review: descriptive figures, Student's and Welch's two-sample t-tests and
// the one-way ANOVA, with p-values from Boost.Math's distributions.
#pragma once

#include <string>
#include <vector>

namespace hipnav::evaluation {

struct Descriptive {
  int n = 0;
  double mean = 0;
  double sd = 0;        // sample standard deviation (n - 1)
  double median = 0;
  double q1 = 0, q3 = 0;  // quartiles by linear interpolation between order statistics (numpy's default)
  double min = 0, max = 0;
};
// Throws InvalidInput for no values or a non-finite one.
Descriptive describe(const std::vector<double>& values);

struct TTest {
  double t = 0;
  double df = 0;
  double p = 0;  // two-sided
};
// Student's two-sample t-test with pooled variance (scipy.stats.ttest_ind(a, b)). Throws InvalidInput when a group
// has fewer than 2 values or both have no variance.
TTest studentTTest(const std::vector<double>& a, const std::vector<double>& b);
// Welch's t-test with the Welch-Satterthwaite degrees of freedom (scipy.stats.ttest_ind(a, b, equal_var=False)).
TTest welchTTest(const std::vector<double>& a, const std::vector<double>& b);

struct Anova {
  double f = 0;
  int df_between = 0;
  int df_within = 0;
  double p = 0;
};
// One-way ANOVA across groups (scipy.stats.f_oneway). Throws InvalidInput for fewer than 2 groups, an empty group,
// no degrees of freedom within the groups, or no variance within them.
Anova oneWayAnova(const std::vector<std::vector<double>>& groups);

}  // namespace hipnav::evaluation
