// The study database: import, read back, refuse a duplicate without storing anything, keep the file as it was
// after a failed import, read while another connection writes, and refuse a newer schema.
#include "evaluation/study_database.h"

#include <gtest/gtest.h>

#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "base/error.h"
#include "support/temp_dir.h"

namespace hipnav::evaluation {
namespace {

using hipnav::testing::TempDir;
using hipnav::testing::writeFile;

TrialRecord record(const std::string& id, const std::string& group) {
  TrialRecord r;
  r.study = "S1";
  r.group = group;
  r.operator_name = "op1";
  r.date = "2026-12-01";
  r.plan = "plans/demo.plan.json";
  r.procedure_s = 301.5;
  r.points.id = id;
  r.points.fiducials_mm = {{"F01", {1, 2, 3}}, {"F02", {4, 5, 6}}, {"F03", {7, 8, 10}}};
  r.points.entry_mm = {10, 10, 10};
  r.points.along_mm = {12, 10, 10};
  r.first_line = 3;
  return r;
}

TrialErrors errorsOf(const std::string& id, double position) {
  TrialErrors e;
  e.id = id;
  e.fre_mm = 0.21;
  e.position_error_mm = position;
  e.direction_error_deg = 1.7;
  e.inclination_error_deg = -0.8;
  e.version_error_deg = 1.1;
  e.entry_offset_mm = {0.5, -0.3};
  e.entry_mm = {1, 2, 3};
  e.direction = {0, 0.6, 0.8};
  e.within_guidance = true;
  e.acceptable = true;
  e.residuals = {{"F01", 0.1, false}, {"F02", 0.2, false}, {"F03", 0.3, true}};
  return e;
}

TEST(StudyDatabase, ImportsAndReadsBackEveryField) {
  TempDir dir;
  {
    StudyDatabase db(dir / "study.sqlite");
    EXPECT_EQ(db.schemaVersion(), kStudySchemaVersion);
    db.importTrials({record("T1", "AR"), record("T2", "conventional")}, {errorsOf("T1", 1.9), errorsOf("T2", 3.4)},
                    {{"plans/demo.plan.json", "{\"version\": 1}"}});
  }
  StudyDatabase db(dir / "study.sqlite");  // reopened: nothing to migrate
  const auto trials = db.trials();
  ASSERT_EQ(trials.size(), 2u);
  EXPECT_EQ(trials[0].record.points.id, "T1");
  EXPECT_EQ(trials[1].record.group, "conventional");
  EXPECT_EQ(trials[0].record.procedure_s, 301.5);
  EXPECT_EQ(trials[0].record.points.fiducials_mm.size(), 3u);
  EXPECT_EQ(trials[0].record.points.fiducials_mm[2].second, Eigen::Vector3d(7, 8, 10));
  EXPECT_EQ(trials[0].record.points.along_mm, Eigen::Vector3d(12, 10, 10));
  EXPECT_EQ(trials[1].errors.position_error_mm, 3.4);
  EXPECT_EQ(trials[0].errors.inclination_error_deg, -0.8);
  EXPECT_EQ(trials[0].errors.direction, Eigen::Vector3d(0, 0.6, 0.8));
  ASSERT_EQ(trials[0].errors.residuals.size(), 3u);
  EXPECT_TRUE(trials[0].errors.residuals[2].outlier);
  EXPECT_TRUE(trials[0].errors.within_guidance);
}

TEST(StudyDatabase, AFailedImportStoresNothing) {
  TempDir dir;
  StudyDatabase db(dir / "study.sqlite");
  db.importTrials({record("T1", "AR")}, {errorsOf("T1", 1.0)}, {});
  // T3 is new but T1 is there already: the whole import is refused and T3 is not stored.
  try {
    db.importTrials({record("T3", "AR"), record("T1", "AR")}, {errorsOf("T3", 1.0), errorsOf("T1", 1.0)}, {});
    ADD_FAILURE();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("trial T1 (line 3) is already in study S1"), std::string::npos) << e.what();
  }
  EXPECT_EQ(db.trialCount(), 1u);
  EXPECT_THROW(db.importTrials({record("T4", "AR")}, {}, {}), InvalidInput);
  EXPECT_EQ(db.trialCount(), 1u);
}

TEST(StudyDatabase, OthersReadWhileTheWorkstationWrites) {
  TempDir dir;
  StudyDatabase writer(dir / "study.sqlite");
  writer.importTrials({record("T1", "AR")}, {errorsOf("T1", 1.0)}, {});
  // A second connection holds a read transaction open (WAL: the writer does not wait for it).
  sqlite3* reader = nullptr;
  ASSERT_EQ(sqlite3_open_v2((dir / "study.sqlite").c_str(), &reader, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(reader, "BEGIN; SELECT COUNT(*) FROM trials;", nullptr, nullptr, nullptr), SQLITE_OK);
  writer.importTrials({record("T2", "AR")}, {errorsOf("T2", 1.0)}, {});
  EXPECT_EQ(writer.trialCount(), 2u);
  int count = -1;
  sqlite3_exec(reader, "SELECT COUNT(*) FROM trials;", [](void* out, int, char** v, char**) {
    *static_cast<int*>(out) = std::atoi(v[0]);
    return 0;
  }, &count, nullptr);
  EXPECT_EQ(count, 1);  // its snapshot, not a half-written state
  sqlite3_exec(reader, "COMMIT;", nullptr, nullptr, nullptr);
  sqlite3_close(reader);
}

// A workstation killed (SIGKILL) in the middle of an import: the database is as it was before the import.
TEST(StudyDatabase, AnImportKilledHalfWayLeavesTheDatabaseAsItWas) {
  TempDir dir;
  const auto file = dir / "study.sqlite";
  {
    StudyDatabase db(file);
    db.importTrials({record("T0", "AR")}, {errorsOf("T0", 1.0)}, {});
  }
  std::vector<TrialRecord> records;
  std::vector<TrialErrors> errors;
  for (int i = 1; i <= 20000; ++i) {
    records.push_back(record("T" + std::to_string(i), "AR"));
    errors.push_back(errorsOf("T" + std::to_string(i), 1.0));
  }
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    StudyDatabase db(file);
    db.importTrials(records, errors, {});
    _exit(0);
  }
  // Kill it once the transaction is writing (its pages reach the write-ahead log), not before it began.
  const auto wal = std::filesystem::path(file.string() + "-wal");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < deadline) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(wal, ec);
    if (!ec && size > 256 * 1024) break;  // the page cache spilled: half-way through, uncommitted
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the import finished before it could be killed";
  StudyDatabase db(file);
  EXPECT_EQ(db.trialCount(), 1u);  // only the trial from before
  db.importTrials({records[0]}, {errors[0]}, {});  // and it is still writable
  EXPECT_EQ(db.trialCount(), 2u);
}

TEST(StudyDatabase, RefusesOtherFilesAndNewerSchemas) {
  TempDir dir;
  writeFile(dir / "not.sqlite", "this is not a database, just some text that is long enough to have a header");
  EXPECT_THROW(StudyDatabase(dir / "not.sqlite"), FileError);
  {
    StudyDatabase db(dir / "new.sqlite");
  }
  sqlite3* raw = nullptr;
  sqlite3_open((dir / "new.sqlite").c_str(), &raw);
  sqlite3_exec(raw, "PRAGMA user_version = 99;", nullptr, nullptr, nullptr);
  sqlite3_close(raw);
  try {
    StudyDatabase db(dir / "new.sqlite");
    ADD_FAILURE();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("version 99 is newer"), std::string::npos) << e.what();
  }
  EXPECT_THROW(StudyDatabase(dir / "missing/dir/study.sqlite"), FileError);
}

}  // namespace
}  // namespace hipnav::evaluation
