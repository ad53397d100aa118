// Shared by the ui tests: the demo plan with its femur and anatomy, loaded once.
#pragma once

#include <gtest/gtest.h>

#include <QDeadlineTimer>
#include <QTest>
#include <filesystem>
#include <functional>

#include "views/plan_document.h"

namespace hipnav::ui {

// Runs the event loop until `condition` holds or `timeout_ms` has passed; whether it held.
inline bool eventually(const std::function<bool()>& condition, int timeout_ms) {
  const QDeadlineTimer deadline(timeout_ms);
  while (!condition()) {
    if (deadline.hasExpired()) return condition();
    QTest::qWait(10);
  }
  return true;
}

// A wait that fails the test when its condition never holds. (QTest's QTRY_VERIFY only returns from the function
// outside QTest::qExec: under GoogleTest a timeout would pass unseen.) The timeouts are generous: only a failing
// test waits them out.
#define ASSERT_EVENTUALLY(condition, timeout_ms) \
  ASSERT_TRUE(::hipnav::ui::eventually([&]() -> bool { return static_cast<bool>(condition); }, (timeout_ms))) << "never true: " #condition

inline std::filesystem::path demoPlanFile() { return std::filesystem::path(HIPNAV_SOURCE_DIR) / "plans/demo.plan.json"; }

inline const LoadedPlanData& demoPlanData() {
  static const LoadedPlanData data = loadPlanData(demoPlanFile());
  return data;
}

}  // namespace hipnav::ui
