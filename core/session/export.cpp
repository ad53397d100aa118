// Stream export through OpenCV (PNG, TIFF): the only file in core/session that includes it. PCD is written here
// directly: PCL's io library links VTK's rendering, which core must not (tests read our PCD back with PCL).
#include "session/export.h"

#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <map>
#include <sstream>

#include "base/error.h"
#include "sensors/frames.h"
#include "session/recording.h"

namespace hipnav::session {
namespace {

using namespace hipnav::sensors;

// PCD v0.7, binary, organized, FIELDS x y z (float, mm); NaN marks pixels without depth, as PCL does.
void writePcd(const std::vector<Eigen::Vector3f>& points, int width, int height, const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary);
  out << "# .PCD v0.7 - Point Cloud Data file format (hipnav, millimetres)\nVERSION 0.7\nFIELDS x y z\n"
      << "SIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << width << "\nHEIGHT " << height
      << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << points.size() << "\nDATA binary\n";
  for (const auto& p : points) out.write(reinterpret_cast<const char*>(p.data()), 3 * sizeof(float));
  if (!out) throw FileError(path.string(), "cannot write the PCD");
}

template <typename T>
cv::Mat toMat(const Image<T>& image, int type) {
  if (image.empty() || image.channels != CV_MAT_CN(type) ||
      image.data.size() != image.pixelCount() * static_cast<size_t>(image.channels))
    throw InvalidInput("export: an image of " + std::to_string(image.width) + "x" + std::to_string(image.height) + "x" +
                       std::to_string(image.channels) + " does not fit its stream kind");
  // A view over our buffer; imwrite only reads it.
  return cv::Mat(image.height, image.width, type, const_cast<T*>(image.data.data()));
}

class Exporter {
 public:
  explicit Exporter(std::filesystem::path out) : out_(std::move(out)) {
    std::error_code ec;
    std::filesystem::create_directories(out_, ec);
    if (ec) throw FileError(out_.string(), "cannot create the export folder: " + ec.message());
    index_.open(out_ / "frames.csv");
    if (!index_) throw FileError((out_ / "frames.csv").string(), "cannot open for writing");
    index_ << "index,sequence,device_time_ns,host_time_ns,files\n";
    ++summary.files;
  }

  void add(const Frame& frame) {
    const FrameHeader& h = headerOf(frame);
    std::ostringstream name;
    name << std::setw(6) << std::setfill('0') << summary.frames;
    files_.clear();
    std::visit([&](const auto& f) { write(f, name.str()); }, frame);
    index_ << summary.frames << ',' << h.sequence << ',' << h.device_time_ns << ',' << h.host_time_ns << ',' << files_
           << '\n';
    ++summary.frames;
  }

  // Flushes every file; throws FileError if any write failed.
  ExportSummary finish() {
    index_.flush();
    if (!index_) throw FileError((out_ / "frames.csv").string(), "write failed");
    for (auto& [name, stream] : csv_) {
      stream.flush();
      if (!stream) throw FileError((out_ / name).string(), "write failed");
    }
    return summary;
  }

  ExportSummary summary;

 private:
  std::filesystem::path file(const std::string& folder, const std::string& name) {
    const std::filesystem::path dir = folder.empty() ? out_ : out_ / folder;
    std::filesystem::create_directories(dir);
    const std::filesystem::path path = dir / name;
    files_ += (files_.empty() ? "" : ";") + std::filesystem::relative(path, out_).generic_string();
    ++summary.files;
    return path;
  }

  void image(const cv::Mat& mat, const std::filesystem::path& path) {
    bool ok = false;
    try {
      ok = cv::imwrite(path.string(), mat);
    } catch (const cv::Exception& e) {
      throw FileError(path.string(), std::string("cannot write the image: ") + e.what());
    }
    if (!ok) throw FileError(path.string(), "cannot write the image");
  }

  void json(const nlohmann::json& value, const std::string& name) {
    if (written_once_.count(name)) return;
    written_once_.insert(name);
    std::ofstream out(out_ / name);
    out << value.dump(2) << '\n';
    if (!out) throw FileError((out_ / name).string(), "write failed");
    ++summary.files;
  }

  static nlohmann::json intrinsicsJson(const PinholeIntrinsics& k) {
    return {{"width", k.width}, {"height", k.height}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy},
            {"distortion_k1_k2_p1_p2_k3", k.distortion}};
  }
  static std::string rowMajor(const geometry::Rigid3& pose) {
    std::ostringstream os;
    os << std::setprecision(17);
    const auto values = pose.rowMajor();
    for (size_t i = 0; i < values.size(); ++i) os << (i ? "," : "") << values[i];
    return os.str();
  }
  std::ofstream& csv(const std::string& name, const std::string& columns) {
    auto& stream = csv_[name];
    if (!stream.is_open()) {
      stream.open(out_ / name);
      if (!stream) throw FileError((out_ / name).string(), "cannot open for writing");
      stream << std::setprecision(17);
      if (!columns.empty()) stream << columns << '\n';
      ++summary.files;
    }
    return stream;
  }

  void write(const TofFrame& f, const std::string& name) {
    image(f.sensor.reflectivity_bits <= 8 ? [&] {
      cv::Mat eight;
      toMat(f.reflectivity, CV_16UC1).convertTo(eight, CV_8UC1);
      return eight;
    }()
                                          : toMat(f.reflectivity, CV_16UC1),
          file("reflectivity", name + ".png"));
    image(toMat(f.depth_mm, CV_16UC1), file("depth", name + ".png"));
    // Each chunk decodes its own copy of the map: compare contents, and write a new file only when it changed.
    const bool new_map = f.unprojection && std::none_of(written_maps_.begin(), written_maps_.end(),
                                                         [&](const auto& m) { return *m == *f.unprojection; });
    if (new_map) {
      written_maps_.push_back(f.unprojection);
      const std::string suffix = written_maps_.size() == 1 ? "" : "_" + std::to_string(written_maps_.size() - 1);
      image(toMat(f.unprojection->u, CV_32FC1), out_ / ("u" + suffix + ".tiff"));
      image(toMat(f.unprojection->v, CV_32FC1), out_ / ("v" + suffix + ".tiff"));
      summary.files += 2;
      json({{"sensor", f.sensor.name},
            {"width", f.sensor.width},
            {"height", f.sensor.height},
            {"rate_hz", f.sensor.rate_hz},
            {"reflectivity_bits", f.sensor.reflectivity_bits},
            {"unprojection", f.unprojection->depth_along_ray
                                 ? "point(row i, col j) = depth_mm(i,j) * [u, v, 1] / |[u, v, 1]| (depth along the ray; u.tiff, v.tiff: float32)"
                                 : "point(row i, col j) = depth_mm(i,j) * [u(i,j), v(i,j), 1] (u.tiff, v.tiff: float32)"},
            {"depth_along_ray", f.unprojection->depth_along_ray},
            {"valid_centre_col", f.unprojection->valid_centre_col},
            {"valid_centre_row", f.unprojection->valid_centre_row},
            {"valid_radius_px", f.unprojection->valid_radius_px}},
           "sensor.json");
    }
  }

  void write(const StereoIrFrame& f, const std::string& name) {
    image(toMat(f.left, CV_8UC1), file("left", name + ".png"));
    image(toMat(f.right, CV_8UC1), file("right", name + ".png"));
    json({{"left", intrinsicsJson(f.left_intrinsics)},
          {"right", intrinsicsJson(f.right_intrinsics)},
          {"right_from_left", f.right_from_left.rowMajor()}},
         "calibration.json");
  }

  void write(const DepthFrame& f, const std::string& name) {
    image(toMat(f.depth_mm, CV_16UC1), file("depth", name + ".png"));
    writePcd(organizedCloud(f), f.depth_mm.width, f.depth_mm.height, file("cloud", name + ".pcd"));
    json({{"intrinsics", intrinsicsJson(f.intrinsics)}, {"depth_units", "mm"}, {"cloud_units", "mm"}},
         "intrinsics.json");
  }

  void write(const ColorFrame& f, const std::string& name) {
    cv::Mat bgr;
    cv::cvtColor(toMat(f.rgb, CV_8UC3), bgr, cv::COLOR_RGB2BGR);
    image(bgr, file("color", name + ".png"));
    json({{"intrinsics", intrinsicsJson(f.intrinsics)}}, "intrinsics.json");
  }

  void write(const RobotState& f, const std::string&) {
    auto& out = csv("robot.csv", "host_time_ns,sequence,joints_rad(;),base_from_ee(16 row-major, mm)");
    out << f.header.host_time_ns << ',' << f.header.sequence << ',';
    for (size_t i = 0; i < f.joint_positions_rad.size(); ++i) out << (i ? ";" : "") << f.joint_positions_rad[i];
    out << ',' << rowMajor(f.base_from_ee) << '\n';
  }

  void write(const DigitizerSample& f, const std::string&) {
    csv("digitizer.csv", "host_time_ns,sequence,x_mm,y_mm,z_mm,button")
        << f.header.host_time_ns << ',' << f.header.sequence << ',' << f.tip_mm.x() << ',' << f.tip_mm.y() << ','
        << f.tip_mm.z() << ',' << (f.button ? 1 : 0) << '\n';
  }

  void write(const PoseRecord& f, const std::string&) {
    csv("poses.csv", "host_time_ns,sequence,dst,src,status,quality,dst_from_src(16 row-major, mm)")
        << f.header.host_time_ns << ',' << f.header.sequence << ',' << f.dst << ',' << f.src << ',' << f.status << ','
        << f.quality << ',' << rowMajor(f.dst_from_src) << '\n';
  }

  void write(const EventRecord& f, const std::string&) {
    auto& out = csv("events.jsonl", "");
    nlohmann::json line = {{"host_time_ns", f.header.host_time_ns}, {"sequence", f.header.sequence}, {"type", f.type}};
    const auto payload = nlohmann::json::parse(f.json, nullptr, false);
    line["payload"] = payload.is_discarded() ? nlohmann::json(f.json) : payload;
    out << line.dump() << '\n';
  }

  std::filesystem::path out_;
  std::ofstream index_;
  std::string files_;
  std::set<std::string> written_once_;
  std::vector<std::shared_ptr<const UnprojectionMap>> written_maps_;
  std::map<std::string, std::ofstream> csv_;
};

}  // namespace

ExportSummary exportStream(const std::filesystem::path& recording, const std::string& stream,
                           const std::filesystem::path& out_dir) {
  RecordingReader reader = RecordingReader::open(recording);
  const auto& streams = reader.streams();
  if (std::none_of(streams.begin(), streams.end(), [&](const StreamSummary& s) { return s.info.name == stream; })) {
    std::string names;
    for (const auto& s : streams) names += (names.empty() ? "" : ", ") + s.info.name;
    throw InvalidInput(recording.string() + ": no stream '" + stream + "' (streams: " + names + ")");
  }
  Exporter exporter(out_dir);
  while (auto record = reader.next())
    if (record->stream == stream) exporter.add(*record->frame);
  ExportSummary summary = exporter.finish();
  summary.warnings = reader.health().warnings;
  return summary;
}

}  // namespace hipnav::session
