// The study database: one SQLite file (WAL mode, so the workstation can write while others read) holding the
// studies, groups, operators, plans, trials, their digitized points and the computed errors. The schema is
// versioned (PRAGMA user_version) and migrated forward on open; an import is one transaction, so a failure or a
// crash in the middle of it leaves the database as it was.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "evaluation/measurements.h"
#include "evaluation/trial_errors.h"

namespace hipnav::evaluation {

constexpr int kStudySchemaVersion = 2;

// A trial as stored: its record and its errors (the points are in the digitizer frame, mm).
struct StoredTrial {
  TrialRecord record;
  TrialErrors errors;
};

class StudyDatabase {
 public:
  // Opens (creating it if needed) and migrates the schema. Throws FileError when the file cannot be opened or is
  // not an SQLite database, FormatError when its schema is newer than this build reads.
  explicit StudyDatabase(const std::filesystem::path& file);
  ~StudyDatabase();
  StudyDatabase(const StudyDatabase&) = delete;
  StudyDatabase& operator=(const StudyDatabase&) = delete;

  int schemaVersion() const;
  // Stores the trials with their errors (same order and size) and the plans they name (path -> JSON text) in one
  // transaction. Throws InvalidInput (nothing stored) when a trial id already exists in its study, FileError on a
  // database failure (rolled back).
  void importTrials(const std::vector<TrialRecord>& records, const std::vector<TrialErrors>& errors,
                    const std::vector<std::pair<std::string, std::string>>& plans);
  // Every trial of every study, in import order.
  std::vector<StoredTrial> trials() const;
  std::size_t trialCount() const;

 private:
  struct Impl;
  std::vector<StoredTrial> readTrials() const;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hipnav::evaluation
