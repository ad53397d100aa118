// Statistics against scipy.stats 1.10.1 (Debian 12's python3-scipy) on the same numbers, to 1e-9. The reference
// values were computed by:
//   a = [1.92, 2.41, 0.87, 3.10, 1.55, 2.02, 1.71, 2.88, 0.95, 1.33, 2.64, 1.18]
//   b = [2.35, 3.02, 2.77, 1.96, 3.45, 2.58, 2.11, 3.90, 2.49]
//   c = [1.10, 0.92, 1.45, 1.77, 0.63, 1.29, 1.02, 1.58, 1.36, 0.85, 1.21]
//   np.mean, np.std(ddof=1), np.median, np.percentile(25, 75); stats.ttest_ind(a, b) and (equal_var=False);
//   stats.f_oneway(a, b, c); d = c + 3: stats.ttest_ind(a, d), stats.f_oneway(a, d)
#include "evaluation/statistics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"

namespace hipnav::evaluation {
namespace {

const std::vector<double> a = {1.92, 2.41, 0.87, 3.10, 1.55, 2.02, 1.71, 2.88, 0.95, 1.33, 2.64, 1.18};
const std::vector<double> b = {2.35, 3.02, 2.77, 1.96, 3.45, 2.58, 2.11, 3.90, 2.49};
const std::vector<double> c = {1.10, 0.92, 1.45, 1.77, 0.63, 1.29, 1.02, 1.58, 1.36, 0.85, 1.21};

// Relative to the value (p-values of 1e-8 keep their digits), absolute below 1e-300.
void expectRelative(double actual, double expected, double tolerance = 1e-9) {
  EXPECT_NEAR(actual, expected, tolerance * std::max(std::abs(expected), 1e-300)) << expected;
}

TEST(Statistics, DescriptiveFiguresEqualNumpys) {
  const Descriptive da = describe(a);
  EXPECT_EQ(da.n, 12);
  expectRelative(da.mean, 1.8800000000000001);
  expectRelative(da.sd, 0.7497514739747251);
  expectRelative(da.median, 1.815);
  expectRelative(da.q1, 1.2925);
  expectRelative(da.q3, 2.4675000000000002);
  EXPECT_EQ(da.min, 0.87);
  EXPECT_EQ(da.max, 3.10);
  const Descriptive db = describe(b);
  expectRelative(db.mean, 2.736666666666667);
  expectRelative(db.sd, 0.6299206299209449);
  expectRelative(db.median, 2.58);
  expectRelative(db.q1, 2.35);
  expectRelative(db.q3, 3.02);
  const Descriptive dc = describe(c);
  expectRelative(dc.mean, 1.1981818181818182);
  expectRelative(dc.sd, 0.33671406807017085);
  expectRelative(dc.median, 1.21);
  expectRelative(dc.q1, 0.97);
  expectRelative(dc.q3, 1.405);
}

TEST(Statistics, TTestsEqualScipys) {
  const TTest student = studentTTest(a, b);
  expectRelative(student.t, -2.7682417862345328);
  EXPECT_EQ(student.df, 19);
  expectRelative(student.p, 0.012240702229100996);
  const TTest welch = welchTTest(a, b);
  expectRelative(welch.t, -2.8408710364491796);
  expectRelative(welch.df, 18.68796161070887);
  expectRelative(welch.p, 0.010566522921526982);
  std::vector<double> d = c;
  for (double& x : d) x += 3;
  const TTest far = studentTTest(a, d);
  expectRelative(far.t, -9.40824907674923);
  expectRelative(far.p, 5.57614886706386e-09);  // relative: a small p-value keeps its digits
}

TEST(Statistics, OneWayAnovaEqualsScipys) {
  const Anova r = oneWayAnova({a, b, c});
  expectRelative(r.f, 16.193848729217077);
  EXPECT_EQ(r.df_between, 2);
  EXPECT_EQ(r.df_within, 29);
  expectRelative(r.p, 1.8949226210708237e-05);
  std::vector<double> d = c;
  for (double& x : d) x += 3;
  const Anova two = oneWayAnova({a, d});
  expectRelative(two.f, 88.51515069015271);
  expectRelative(two.p, 5.576148867063895e-09);
  // With two groups the ANOVA's F is the square of Student's t, and the p-values agree.
  expectRelative(two.f, std::pow(studentTTest(a, d).t, 2));
}

TEST(Statistics, DegenerateInputIsRefusedWithTheReason) {
  EXPECT_THROW(describe({}), InvalidInput);
  EXPECT_THROW(describe({1.0, NAN}), InvalidInput);
  EXPECT_EQ(describe({2.5}).sd, 0);
  EXPECT_THROW(studentTTest({1.0}, b), InvalidInput);
  EXPECT_THROW(welchTTest({1, 1, 1}, {2, 2, 2}), InvalidInput);
  EXPECT_THROW(oneWayAnova({a}), InvalidInput);
  EXPECT_THROW(oneWayAnova({a, {}}), InvalidInput);
  EXPECT_THROW(oneWayAnova({{1.0}, {2.0}}), InvalidInput);
  try {
    studentTTest({1.0}, b);
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("at least 2 values"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hipnav::evaluation
