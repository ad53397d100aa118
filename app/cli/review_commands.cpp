// hipnav-cli review import (digitized trials into the study database, with their errors) and review report (the
// seed's Table 1 and the statistics per group).
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "base/error.h"
#include "base/file_io.h"
#include "commands.h"
#include "evaluation/measurements.h"
#include "evaluation/statistics.h"
#include "evaluation/study_database.h"
#include "evaluation/trial_errors.h"
#include "plan/femur_anatomy.h"
#include "plan/plan.h"

namespace hipnav::cli {
namespace {

struct ImportOptions {
  std::string db;
  std::string file;
};

int runImport(const ImportOptions& o) {
  const std::vector<evaluation::TrialRecord> records = evaluation::readMeasurementsCsv(o.file);
  if (records.empty()) throw InvalidInput(o.file + ": no trials");
  // Every trial's plan (relative to the CSV's folder) and its femur's anatomy, once per plan.
  struct PlanData {
    plan::LoadedPlan loaded;
    plan::FemurAnatomy anatomy;
    std::string json;
  };
  std::map<std::string, PlanData> plans;
  const std::filesystem::path base = std::filesystem::path(o.file).parent_path();
  std::vector<evaluation::TrialErrors> errors;
  for (const auto& r : records) {
    auto it = plans.find(r.plan);
    if (it == plans.end()) {
      const std::filesystem::path file = std::filesystem::path(r.plan).is_absolute() ? std::filesystem::path(r.plan) : base / r.plan;
      PlanData data{plan::loadPlan(file), {}, readFileContent(file)};
      plan::AnatomyOptions options;
      options.side = data.loaded.plan.side;
      data.anatomy = plan::analyzeFemur(*data.loaded.model, options);
      it = plans.emplace(r.plan, std::move(data)).first;
    }
    try {
      errors.push_back(evaluation::computeTrialErrors(it->second.loaded.plan, it->second.anatomy, r.points));
    } catch (const InvalidInput& e) {
      throw InvalidInput(o.file + ":" + std::to_string(r.first_line) + ": " + e.what() + "; nothing was imported");
    }
  }
  std::vector<std::pair<std::string, std::string>> plan_texts;
  for (const auto& [path, data] : plans) plan_texts.emplace_back(path, data.json);
  evaluation::StudyDatabase db(o.db);
  db.importTrials(records, errors, plan_texts);
  int outliers = 0, guided = 0;
  for (const auto& e : errors) {
    for (const auto& f : e.residuals) outliers += f.outlier;
    guided += e.within_guidance;
  }
  std::cout << "imported " << records.size() << " trials from " << o.file << " into " << o.db << " (" << db.trialCount()
            << " in all); " << guided << " within the guidance thresholds; " << outliers << " fiducial outliers flagged\n";
  return kExitOk;
}

struct ReportOptions {
  std::string db;
  std::string out;
  bool json = false;
};

std::string meanSd(const evaluation::Descriptive& d, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << d.mean << " +- " << d.sd;
  return s.str();
}

nlohmann::json describeJson(const evaluation::Descriptive& d) {
  return {{"n", d.n}, {"mean", d.mean}, {"sd", d.sd}, {"median", d.median}, {"q1", d.q1}, {"q3", d.q3}, {"min", d.min}, {"max", d.max}};
}

int runReport(const ReportOptions& o) {
  const evaluation::StudyDatabase db(o.db);
  const std::vector<evaluation::StoredTrial> trials = db.trials();
  if (trials.empty()) throw InvalidInput(o.db + ": no trials to report");
  struct Measures {
    std::vector<double> position, direction, inclination, version;
  };
  const char* const kMeasureNames[] = {"position_error_mm", "direction_error_deg", "inclination_error_deg", "version_error_deg"};
  auto series = [](const Measures& m) { return std::vector<const std::vector<double>*>{&m.position, &m.direction, &m.inclination, &m.version}; };
  std::map<std::string, Measures> by_group, by_operator;
  for (const auto& t : trials) {
    for (Measures* m : {&by_group[t.record.group], &by_operator[t.record.operator_name]}) {
      m->position.push_back(t.errors.position_error_mm);
      m->direction.push_back(t.errors.direction_error_deg);
      m->inclination.push_back(t.errors.inclination_error_deg);
      m->version.push_back(t.errors.version_error_deg);
    }
  }
  nlohmann::json report = {{"db", o.db}, {"trials", trials.size()}, {"groups", nlohmann::json::object()}};
  std::filesystem::create_directories(o.out);
  std::ofstream csv(std::filesystem::path(o.out) / "table1.csv"), md(std::filesystem::path(o.out) / "table1.md");
  if (!csv || !md) throw FileError(o.out, "cannot write the tables");
  csv << "group,n,position_mean_mm,position_sd_mm,direction_mean_deg,direction_sd_deg,inclination_mean_deg,"
         "inclination_sd_deg,version_mean_deg,version_sd_deg\n";
  md << "| group | n | position error (mm) | direction error (deg) | inclination error (deg) | version error (deg) |\n"
     << "|---|---|---|---|---|---|\n";
  csv << std::setprecision(17);
  for (const auto& [group, m] : by_group) {
    nlohmann::json g;
    std::vector<evaluation::Descriptive> d;
    for (size_t k = 0; k < 4; ++k) {
      d.push_back(evaluation::describe(*series(m)[k]));
      g[kMeasureNames[k]] = describeJson(d.back());
    }
    report["groups"][group] = g;
    csv << group << ',' << d[0].n;
    for (const auto& x : d) csv << ',' << x.mean << ',' << x.sd;
    csv << '\n';
    md << "| " << group << " | " << d[0].n << " | " << meanSd(d[0], 2) << " | " << meanSd(d[1], 2) << " | " << meanSd(d[2], 2)
       << " | " << meanSd(d[3], 2) << " |\n";
  }
  // One-way ANOVA across groups and across operators; t-tests between every pair of groups.
  auto anovaOver = [&](const std::map<std::string, Measures>& split) {
    nlohmann::json j = nlohmann::json::object();
    if (split.size() < 2) return j;
    for (size_t k = 0; k < 4; ++k) {
      std::vector<std::vector<double>> groups;
      for (const auto& [name, m] : split) groups.push_back(*series(m)[k]);
      try {
        const evaluation::Anova a = evaluation::oneWayAnova(groups);
        j[kMeasureNames[k]] = {{"f", a.f}, {"df_between", a.df_between}, {"df_within", a.df_within}, {"p", a.p}};
      } catch (const InvalidInput& e) {
        j[kMeasureNames[k]] = {{"unavailable", e.what()}};
      }
    }
    return j;
  };
  report["anova_groups"] = anovaOver(by_group);
  report["anova_operators"] = anovaOver(by_operator);
  nlohmann::json tests = nlohmann::json::array();
  for (auto a = by_group.begin(); a != by_group.end(); ++a)
    for (auto b = std::next(a); b != by_group.end(); ++b)
      for (size_t k = 0; k < 4; ++k) {
        nlohmann::json t = {{"groups", {a->first, b->first}}, {"measure", kMeasureNames[k]}};
        try {
          const auto s = evaluation::studentTTest(*series(a->second)[k], *series(b->second)[k]);
          const auto w = evaluation::welchTTest(*series(a->second)[k], *series(b->second)[k]);
          t["student"] = {{"t", s.t}, {"df", s.df}, {"p", s.p}};
          t["welch"] = {{"t", w.t}, {"df", w.df}, {"p", w.p}};
        } catch (const InvalidInput& e) {
          t["unavailable"] = e.what();
        }
        tests.push_back(t);
      }
  report["t_tests"] = tests;
  csv.close();
  md.close();
  if (!csv || !md) throw FileError(o.out, "writing the tables failed");
  std::ofstream(std::filesystem::path(o.out) / "statistics.json") << report.dump(2) << '\n';
  if (o.json) {
    std::cout << report.dump(2) << '\n';
    return kExitOk;
  }
  std::cout << "Review of " << o.db << ": " << trials.size() << " trials\n\n";
  std::cout << readFileContent(std::filesystem::path(o.out) / "table1.md");
  for (const char* over : {"anova_groups", "anova_operators"})
    for (const auto& [measure, a] : report[over].items())
      if (a.contains("f"))
        std::cout << "ANOVA " << (std::string(over) == "anova_groups" ? "across groups" : "across operators") << ", "
                  << measure << ": F(" << a["df_between"] << ", " << a["df_within"] << ") = " << std::setprecision(4)
                  << a["f"].get<double>() << ", p = " << a["p"].get<double>() << '\n';
  std::cout << "written: " << o.out << "/table1.csv, table1.md, statistics.json\n";
  return kExitOk;
}

}  // namespace

void addReviewCommands(CLI::App& app, Action& action) {
  CLI::App* review = app.add_subcommand("review", "Post-operative review: import digitized trials, report errors per group");
  review->require_subcommand(1);
  static ImportOptions import;
  CLI::App* i = review->add_subcommand("import", "Import a measurements CSV (all trials or none) into a study database");
  i->add_option("--db", import.db, "Study database (SQLite, created if missing)")->required();
  i->add_option("FILE", import.file, "Measurements CSV, version 1 (plans relative to its folder)")->required();
  i->callback([&action] { action = [] { return runImport(import); }; });
  static ReportOptions report;
  CLI::App* r = review->add_subcommand("report", "Table 1 (mean +- SD per group), ANOVA and t-tests");
  r->add_option("--db", report.db, "Study database")->required();
  r->add_option("--out", report.out, "Folder for table1.csv, table1.md and statistics.json")->required();
  r->add_flag("--json", report.json, "Print every number as JSON");
  r->callback([&action] { action = [] { return runReport(report); }; });
}

}  // namespace hipnav::cli
