// Statistics with Boost.Math's Student's t and Fisher's F distributions.
#include "evaluation/statistics.h"

#include <algorithm>
#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>

#include "base/error.h"

namespace hipnav::evaluation {
namespace {

void checkValues(const std::vector<double>& values, const char* what) {
  for (double v : values)
    if (!std::isfinite(v)) throw InvalidInput(std::string(what) + ": a value is not finite");
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// Sum of squared deviations from the mean, in two passes for accuracy.
double squaredDeviations(const std::vector<double>& v, double m) {
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return s;
}

double quantile(const std::vector<double>& sorted, double q) {
  const double position = q * static_cast<double>(sorted.size() - 1);
  const auto below = static_cast<size_t>(std::floor(position));
  const size_t above = std::min(below + 1, sorted.size() - 1);
  return sorted[below] + (position - static_cast<double>(below)) * (sorted[above] - sorted[below]);
}

double twoSidedP(double t, double df) {
  const boost::math::students_t distribution(df);
  return 2 * boost::math::cdf(boost::math::complement(distribution, std::abs(t)));
}

void checkTwoGroups(const std::vector<double>& a, const std::vector<double>& b, const char* test) {
  checkValues(a, test);
  checkValues(b, test);
  if (a.size() < 2 || b.size() < 2)
    throw InvalidInput(std::string(test) + ": each group needs at least 2 values (" + std::to_string(a.size()) + " and " +
                       std::to_string(b.size()) + ")");
}

}  // namespace

Descriptive describe(const std::vector<double>& values) {
  if (values.empty()) throw InvalidInput("statistics: no values");
  checkValues(values, "statistics");
  Descriptive d;
  d.n = static_cast<int>(values.size());
  d.mean = mean(values);
  d.sd = values.size() > 1 ? std::sqrt(squaredDeviations(values, d.mean) / static_cast<double>(values.size() - 1)) : 0;
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  d.min = sorted.front();
  d.max = sorted.back();
  d.median = quantile(sorted, 0.5);
  d.q1 = quantile(sorted, 0.25);
  d.q3 = quantile(sorted, 0.75);
  return d;
}

TTest studentTTest(const std::vector<double>& a, const std::vector<double>& b) {
  checkTwoGroups(a, b, "Student's t-test");
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  const double ma = mean(a), mb = mean(b);
  const double pooled = (squaredDeviations(a, ma) + squaredDeviations(b, mb)) / (na + nb - 2);
  if (!(pooled > 0)) throw InvalidInput("Student's t-test: neither group varies");
  TTest r;
  r.df = na + nb - 2;
  r.t = (ma - mb) / std::sqrt(pooled * (1 / na + 1 / nb));
  r.p = twoSidedP(r.t, r.df);
  return r;
}

TTest welchTTest(const std::vector<double>& a, const std::vector<double>& b) {
  checkTwoGroups(a, b, "Welch's t-test");
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  const double ma = mean(a), mb = mean(b);
  const double va = squaredDeviations(a, ma) / (na - 1) / na, vb = squaredDeviations(b, mb) / (nb - 1) / nb;
  if (!(va + vb > 0)) throw InvalidInput("Welch's t-test: neither group varies");
  TTest r;
  r.t = (ma - mb) / std::sqrt(va + vb);
  r.df = (va + vb) * (va + vb) / (va * va / (na - 1) + vb * vb / (nb - 1));
  r.p = twoSidedP(r.t, r.df);
  return r;
}

Anova oneWayAnova(const std::vector<std::vector<double>>& groups) {
  if (groups.size() < 2) throw InvalidInput("ANOVA: at least 2 groups are needed, not " + std::to_string(groups.size()));
  size_t total = 0;
  double grand = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    if (groups[g].empty()) throw InvalidInput("ANOVA: group " + std::to_string(g + 1) + " is empty");
    checkValues(groups[g], "ANOVA");
    total += groups[g].size();
    for (double x : groups[g]) grand += x;
  }
  grand /= static_cast<double>(total);
  double between = 0, within = 0;
  for (const auto& g : groups) {
    const double m = mean(g);
    between += static_cast<double>(g.size()) * (m - grand) * (m - grand);
    within += squaredDeviations(g, m);
  }
  Anova r;
  r.df_between = static_cast<int>(groups.size()) - 1;
  r.df_within = static_cast<int>(total - groups.size());
  if (r.df_within < 1) throw InvalidInput("ANOVA: no degrees of freedom within the groups (one value per group)");
  if (!(within > 0)) throw InvalidInput("ANOVA: no variance within the groups");
  r.f = (between / r.df_between) / (within / r.df_within);
  const boost::math::fisher_f distribution(r.df_between, r.df_within);
  r.p = boost::math::cdf(boost::math::complement(distribution, r.f));
  return r;
}

}  // namespace hipnav::evaluation
