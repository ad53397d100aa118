// The study database on SQLite's C API: schema v1, migrations, one transaction per import.
#include "evaluation/study_database.h"

#include <sqlite3.h>

#include <cmath>
#include <limits>
#include <map>

#include "base/json_reader.h"
#include "geometry/pose_json.h"

#include "base/error.h"

namespace hipnav::evaluation {
namespace {

// Schema version 1. Later versions append their migration to kMigrations; open() runs those the file lacks.
const char* const kSchemaV1 = R"sql(
CREATE TABLE studies (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE);
CREATE TABLE study_groups (id INTEGER PRIMARY KEY, study_id INTEGER NOT NULL REFERENCES studies(id), name TEXT NOT NULL,
                     UNIQUE (study_id, name));
CREATE TABLE operators (id INTEGER PRIMARY KEY, study_id INTEGER NOT NULL REFERENCES studies(id), name TEXT NOT NULL,
                        UNIQUE (study_id, name));
CREATE TABLE plans (id INTEGER PRIMARY KEY, path TEXT NOT NULL UNIQUE, json TEXT NOT NULL);
CREATE TABLE trials (id INTEGER PRIMARY KEY, study_id INTEGER NOT NULL REFERENCES studies(id),
                     group_id INTEGER NOT NULL REFERENCES study_groups(id), operator_id INTEGER NOT NULL REFERENCES operators(id),
                     plan_id INTEGER NOT NULL REFERENCES plans(id), trial_key TEXT NOT NULL, date TEXT NOT NULL,
                     procedure_s REAL NOT NULL, notes TEXT NOT NULL, first_line INTEGER NOT NULL,
                     UNIQUE (study_id, trial_key));
CREATE TABLE measurements (trial_id INTEGER NOT NULL REFERENCES trials(id), point TEXT NOT NULL, ord INTEGER NOT NULL,
                           x_mm REAL NOT NULL, y_mm REAL NOT NULL, z_mm REAL NOT NULL, PRIMARY KEY (trial_id, point));
CREATE TABLE errors (trial_id INTEGER PRIMARY KEY REFERENCES trials(id), fre_mm REAL NOT NULL,
                     position_error_mm REAL NOT NULL, direction_error_deg REAL NOT NULL,
                     inclination_error_deg REAL NOT NULL, version_error_deg REAL NOT NULL,
                     entry_u_mm REAL NOT NULL, entry_v_mm REAL NOT NULL,
                     entry_x_mm REAL NOT NULL, entry_y_mm REAL NOT NULL, entry_z_mm REAL NOT NULL,
                     dir_x REAL NOT NULL, dir_y REAL NOT NULL, dir_z REAL NOT NULL,
                     within_guidance INTEGER NOT NULL, acceptable INTEGER NOT NULL);
CREATE TABLE fiducial_residuals (trial_id INTEGER NOT NULL REFERENCES trials(id), name TEXT NOT NULL, ord INTEGER NOT NULL,
                                 residual_mm REAL NOT NULL, outlier INTEGER NOT NULL, PRIMARY KEY (trial_id, name));
)sql";
// Version 2: version_error_deg may be NULL (a proximal model has no version), and the registration found at import
// (model_from_digitizer, 16 numbers row-major as JSON text; NULL for trials imported by version 1) is kept.
const char* const kMigrationV2 = R"sql(
CREATE TABLE errors_v2 (trial_id INTEGER PRIMARY KEY REFERENCES trials(id), fre_mm REAL NOT NULL,
                        position_error_mm REAL NOT NULL, direction_error_deg REAL NOT NULL,
                        inclination_error_deg REAL NOT NULL, version_error_deg REAL,
                        entry_u_mm REAL NOT NULL, entry_v_mm REAL NOT NULL,
                        entry_x_mm REAL NOT NULL, entry_y_mm REAL NOT NULL, entry_z_mm REAL NOT NULL,
                        dir_x REAL NOT NULL, dir_y REAL NOT NULL, dir_z REAL NOT NULL,
                        within_guidance INTEGER NOT NULL, acceptable INTEGER NOT NULL, model_from_digitizer TEXT);
INSERT INTO errors_v2 SELECT *, NULL FROM errors;
-- Version 1 stored 0 for a trial without version (a proximal model); a measured version error of exactly 0 is not
-- a number real measurements give, so those zeros become NULL.
UPDATE errors_v2 SET version_error_deg = NULL WHERE version_error_deg = 0;
DROP TABLE errors;
ALTER TABLE errors_v2 RENAME TO errors;
)sql";
const char* const kMigrations[] = {kSchemaV1, kMigrationV2};

class Statement {
 public:
  Statement(sqlite3* db, const char* sql, const std::string& file) : db_(db), file_(file) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) fail("prepare");
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& bind(int i, double v) {  // NaN (a value that does not exist) is stored as NULL
    if (std::isnan(v))
      sqlite3_bind_null(stmt_, i);
    else
      sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  // True while there is a row.
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) fail("step");
    return false;
  }
  void run() {
    step();
    reset();
  }
  void reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  std::int64_t integer(int column) const { return sqlite3_column_int64(stmt_, column); }
  double real(int column) const {
    return sqlite3_column_type(stmt_, column) == SQLITE_NULL ? std::numeric_limits<double>::quiet_NaN()
                                                              : sqlite3_column_double(stmt_, column);
  }
  bool isNull(int column) const { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }
  std::string text(int column) const {
    const auto* t = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, column));
    return t ? std::string(t, static_cast<size_t>(sqlite3_column_bytes(stmt_, column))) : std::string();
  }

 private:
  [[noreturn]] void fail(const char* what) const { throw FileError(file_, std::string(what) + ": " + sqlite3_errmsg(db_)); }
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  std::string file_;
};

}  // namespace

struct StudyDatabase::Impl {
  sqlite3* db = nullptr;
  std::string file;

  void exec(const char* sql) const {
    char* message = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
      const std::string reason = message ? message : sqlite3_errmsg(db);
      sqlite3_free(message);
      throw FileError(file, reason);
    }
  }
  // The id of the row with these values, inserted if new.
  std::int64_t idOf(const char* insert, const char* select, const std::vector<std::string>& text,
                    std::int64_t study = -1) const {
    for (const char* sql : {insert, select}) {
      Statement s(db, sql, file);
      int i = 1;
      if (study >= 0) s.bind(i++, study);
      for (const auto& t : text) s.bind(i++, t);
      if (sql == insert) {
        s.run();
      } else if (s.step()) {
        return s.integer(0);
      }
    }
    throw FileError(file, std::string("no row for ") + select);
  }
};

StudyDatabase::StudyDatabase(const std::filesystem::path& file) : impl_(std::make_unique<Impl>()) {
  impl_->file = file.string();
  if (sqlite3_open_v2(impl_->file.c_str(), &impl_->db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr) != SQLITE_OK) {
    const std::string reason = impl_->db ? sqlite3_errmsg(impl_->db) : "cannot open";
    sqlite3_close(impl_->db);
    impl_->db = nullptr;
    throw FileError(impl_->file, reason);
  }
  try {
    sqlite3_busy_timeout(impl_->db, 5000);  // a reader or another writer holds a lock: wait, then fail
    impl_->exec("PRAGMA journal_mode = WAL; PRAGMA foreign_keys = ON;");
    const int version = schemaVersion();
    constexpr int kLatest = static_cast<int>(sizeof(kMigrations) / sizeof(kMigrations[0]));
    static_assert(kLatest == kStudySchemaVersion);
    if (version > kLatest)
      throw FormatError(impl_->file, "schema", "version " + std::to_string(version) + " is newer than this build reads (" +
                                                   std::to_string(kLatest) + ")");
    for (int v = version; v < kLatest; ++v) {
      impl_->exec("BEGIN IMMEDIATE;");
      // Another process may have migrated it while this one waited for the lock.
      if (schemaVersion() > v) {
        impl_->exec("COMMIT;");
        continue;
      }
      try {
        impl_->exec(kMigrations[v]);
        impl_->exec(("PRAGMA user_version = " + std::to_string(v + 1) + ";").c_str());
        impl_->exec("COMMIT;");
      } catch (...) {
        sqlite3_exec(impl_->db, "ROLLBACK;", nullptr, nullptr, nullptr);
        throw;
      }
    }
  } catch (...) {
    sqlite3_close(impl_->db);
    impl_->db = nullptr;
    throw;
  }
}

StudyDatabase::~StudyDatabase() {
  if (impl_ && impl_->db) sqlite3_close(impl_->db);
}

int StudyDatabase::schemaVersion() const {
  Statement s(impl_->db, "PRAGMA user_version;", impl_->file);
  return s.step() ? static_cast<int>(s.integer(0)) : 0;
}

void StudyDatabase::importTrials(const std::vector<TrialRecord>& records, const std::vector<TrialErrors>& errors,
                                 const std::vector<std::pair<std::string, std::string>>& plans) {
  if (records.size() != errors.size()) throw InvalidInput("study database: as many error sets as trials are needed");
  Impl& d = *impl_;
  d.exec("BEGIN IMMEDIATE;");
  try {
    // A plan is stored once; trials refer to it. A file that changed since is refused: the earlier trials were
    // measured against the earlier plan, and replacing it would silently change their meaning.
    for (const auto& [path, json] : plans) {
      Statement known(d.db, "SELECT json FROM plans WHERE path = ?;", d.file);
      known.bind(1, path);
      if (known.step()) {
        if (known.text(0) != json)
          throw InvalidInput("study database: plan " + path + " differs from the one stored with earlier trials; save an "
                             "edited plan under a new name; nothing was imported");
        continue;
      }
      Statement s(d.db, "INSERT INTO plans (path, json) VALUES (?, ?);", d.file);
      s.bind(1, path).bind(2, json).run();
    }
    Statement trial(d.db,
                    "INSERT INTO trials (study_id, group_id, operator_id, plan_id, trial_key, date, procedure_s, notes, first_line) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?);",
                    d.file);
    Statement point(d.db, "INSERT INTO measurements (trial_id, point, ord, x_mm, y_mm, z_mm) VALUES (?, ?, ?, ?, ?, ?);", d.file);
    Statement error(d.db,
                    "INSERT INTO errors VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?);", d.file);
    Statement residual(d.db, "INSERT INTO fiducial_residuals VALUES (?, ?, ?, ?, ?);", d.file);
    Statement exists(d.db, "SELECT 1 FROM trials WHERE study_id = ? AND trial_key = ?;", d.file);
    for (size_t i = 0; i < records.size(); ++i) {
      const TrialRecord& r = records[i];
      const TrialErrors& e = errors[i];
      const std::int64_t study = d.idOf("INSERT OR IGNORE INTO studies (name) VALUES (?);", "SELECT id FROM studies WHERE name = ?;", {r.study});
      const std::int64_t group = d.idOf("INSERT OR IGNORE INTO study_groups (study_id, name) VALUES (?, ?);",
                                        "SELECT id FROM study_groups WHERE study_id = ? AND name = ?;", {r.group}, study);
      const std::int64_t op = d.idOf("INSERT OR IGNORE INTO operators (study_id, name) VALUES (?, ?);",
                                     "SELECT id FROM operators WHERE study_id = ? AND name = ?;", {r.operator_name}, study);
      Statement plan_id(d.db, "SELECT id FROM plans WHERE path = ?;", d.file);
      plan_id.bind(1, r.plan);
      if (!plan_id.step()) throw InvalidInput("study database: trial " + r.points.id + " names plan " + r.plan + ", which was not given");
      const std::int64_t plan = plan_id.integer(0);
      exists.bind(1, study).bind(2, r.points.id);
      const bool duplicate = exists.step();
      exists.reset();
      if (duplicate)
        throw InvalidInput("study database: trial " + r.points.id + " (" + r.location + ") is already in study " + r.study +
                           "; nothing was imported");
      trial.bind(1, study).bind(2, group).bind(3, op).bind(4, plan).bind(5, r.points.id).bind(6, r.date)
          .bind(7, r.procedure_s).bind(8, r.notes).bind(9, static_cast<std::int64_t>(r.first_line)).run();
      const std::int64_t id = sqlite3_last_insert_rowid(d.db);
      std::int64_t ord = 0;
      auto addPoint = [&](const std::string& name, const Eigen::Vector3d& p) {
        point.bind(1, id).bind(2, name).bind(3, ord++).bind(4, p.x()).bind(5, p.y()).bind(6, p.z()).run();
      };
      for (const auto& [name, p] : r.points.fiducials_mm) addPoint(name, p);
      addPoint("entry", r.points.entry_mm);
      addPoint("along", r.points.along_mm);
      error.bind(1, id).bind(2, e.fre_mm).bind(3, e.position_error_mm).bind(4, e.direction_error_deg)
          .bind(5, e.inclination_error_deg).bind(6, e.version_error_deg).bind(7, e.entry_offset_mm.x())
          .bind(8, e.entry_offset_mm.y()).bind(9, e.entry_mm.x()).bind(10, e.entry_mm.y()).bind(11, e.entry_mm.z())
          .bind(12, e.direction.x()).bind(13, e.direction.y()).bind(14, e.direction.z())
          .bind(15, static_cast<std::int64_t>(e.within_guidance)).bind(16, static_cast<std::int64_t>(e.acceptable))
          .bind(17, geometry::rowMajorJson(e.model_from_digitizer).dump()).run();
      std::int64_t k = 0;
      for (const auto& f : e.residuals)
        residual.bind(1, id).bind(2, f.name).bind(3, k++).bind(4, f.residual_mm).bind(5, static_cast<std::int64_t>(f.outlier)).run();
    }
    d.exec("COMMIT;");
  } catch (...) {
    sqlite3_exec(d.db, "ROLLBACK;", nullptr, nullptr, nullptr);
    throw;
  }
}

std::size_t StudyDatabase::trialCount() const {
  Statement s(impl_->db, "SELECT COUNT(*) FROM trials;", impl_->file);
  return s.step() ? static_cast<std::size_t>(s.integer(0)) : 0;
}

std::vector<StoredTrial> StudyDatabase::trials() const {
  const Impl& d = *impl_;
  // One read transaction: the three queries see the same snapshot while the workstation imports.
  d.exec("BEGIN;");
  try {
    std::vector<StoredTrial> out = readTrials();
    d.exec("COMMIT;");
    return out;
  } catch (...) {
    sqlite3_exec(d.db, "ROLLBACK;", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<StoredTrial> StudyDatabase::readTrials() const {
  const Impl& d = *impl_;
  std::vector<StoredTrial> out;
  std::map<std::int64_t, size_t> index;
  Statement s(d.db,
              "SELECT t.id, st.name, g.name, o.name, p.path, t.trial_key, t.date, t.procedure_s, t.notes, t.first_line, "
              "e.fre_mm, e.position_error_mm, e.direction_error_deg, e.inclination_error_deg, e.version_error_deg, "
              "e.entry_u_mm, e.entry_v_mm, e.entry_x_mm, e.entry_y_mm, e.entry_z_mm, e.dir_x, e.dir_y, e.dir_z, "
              "e.within_guidance, e.acceptable, e.model_from_digitizer FROM trials t JOIN studies st ON st.id = t.study_id "
              "JOIN study_groups g ON g.id = t.group_id JOIN operators o ON o.id = t.operator_id JOIN plans p ON p.id = t.plan_id "
              "JOIN errors e ON e.trial_id = t.id ORDER BY t.id;",
              d.file);
  while (s.step()) {
    StoredTrial t;
    t.record.study = s.text(1);
    t.record.group = s.text(2);
    t.record.operator_name = s.text(3);
    t.record.plan = s.text(4);
    t.record.points.id = t.errors.id = s.text(5);
    t.record.date = s.text(6);
    t.record.procedure_s = s.real(7);
    t.record.notes = s.text(8);
    t.record.first_line = static_cast<int>(s.integer(9));
    TrialErrors& e = t.errors;
    e.fre_mm = s.real(10);
    e.position_error_mm = s.real(11);
    e.direction_error_deg = s.real(12);
    e.inclination_error_deg = s.real(13);
    e.version_error_deg = s.real(14);
    e.entry_offset_mm = {s.real(15), s.real(16)};
    e.entry_mm = {s.real(17), s.real(18), s.real(19)};
    e.direction = {s.real(20), s.real(21), s.real(22)};
    e.within_guidance = s.integer(23) != 0;
    e.acceptable = s.integer(24) != 0;
    if (!s.isNull(25))
      e.model_from_digitizer = geometry::readRowMajorPose(parseJsonText(s.text(25), d.file + ": trial " + t.record.points.id),
                                                          d.file, "model_from_digitizer");
    index[s.integer(0)] = out.size();
    out.push_back(std::move(t));
  }
  Statement points(d.db, "SELECT trial_id, point, x_mm, y_mm, z_mm FROM measurements ORDER BY trial_id, ord;", d.file);
  while (points.step()) {
    DigitizedTrial& p = out[index.at(points.integer(0))].record.points;
    const std::string name = points.text(1);
    const Eigen::Vector3d v(points.real(2), points.real(3), points.real(4));
    if (name == "entry")
      p.entry_mm = v;
    else if (name == "along")
      p.along_mm = v;
    else
      p.fiducials_mm.emplace_back(name, v);
  }
  Statement residuals(d.db, "SELECT trial_id, name, residual_mm, outlier FROM fiducial_residuals ORDER BY trial_id, ord;", d.file);
  while (residuals.step())
    out[index.at(residuals.integer(0))].errors.residuals.push_back({residuals.text(1), residuals.real(2), residuals.integer(3) != 0});
  return out;
}

}  // namespace hipnav::evaluation
