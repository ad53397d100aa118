// Marker definition files and the simple solids the simulator and the GUI draw tools with.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <set>

#include "base/error.h"
#include "model/marker.h"
#include "model/mesh.h"
#include "model/primitives.h"
#include "support/temp_dir.h"

namespace hipnav::model {
namespace {

using hipnav::testing::sourceDir;
using hipnav::testing::TempDir;
using hipnav::testing::writeFile;

constexpr double kPi = 3.14159265358979323846;

TEST(Primitives, SolidsAreClosedFacingOutwardsWithTheirVolume) {
  struct Case {
    const char* name;
    TriangleMesh mesh;
    double volume;
  };
  const int n = 24;
  const double polygon = 0.5 * n * std::sin(2 * kPi / n);  // area of the n-gon inscribed in the unit circle
  for (const Case& c : {Case{"box", makeBox({10, 20, 30}, {5, 5, 5}), 6000.0},
                        Case{"cylinder", makeCylinder(5, -10, 30, n), polygon * 25 * 40},
                        Case{"sphere", makeSphere(10, 24, 48), 4.0 / 3 * kPi * 1000}}) {
    const MeshInfo report = analyzeMesh(c.mesh);
    EXPECT_TRUE(report.closed()) << c.name;
    EXPECT_EQ(report.euler_characteristic, 2) << c.name;
    EXPECT_GT(report.volume_mm3, 0) << c.name << ": triangles face inwards";
    EXPECT_NEAR(report.volume_mm3, c.volume, (std::string(c.name) == "sphere" ? 0.02 : 1e-9) * c.volume) << c.name;
  }
  TriangleMesh two = makeBox({1, 1, 1});
  appendMesh(two, makeBox({1, 1, 1}), geometry::Rigid3::translation({5, 0, 0}));
  EXPECT_EQ(two.vertices.size(), 16u);
  EXPECT_NEAR(two.vertices[8].x(), 4.5, 1e-12);
  EXPECT_NEAR(analyzeMesh(two).volume_mm3, 2.0, 1e-9);
}

TEST(Marker, ShippedDefinitionsLoad) {
  const MarkerDefinition cube = loadMarker(sourceDir() / "resources/tools/drill_cube.json");
  EXPECT_EQ(cube.name, "cube");
  EXPECT_EQ(cube.family, "tag36h11");
  ASSERT_EQ(cube.tags.size(), 5u);
  ASSERT_TRUE(cube.body_size_mm.has_value());
  // Every tag sits on a face of the 40 mm cube, facing out of it.
  for (const auto& tag : cube.tags) {
    EXPECT_EQ(tag.size_mm, 30);
    const Eigen::Vector3d centre = tag.marker_from_tag.translation();
    const Eigen::Vector3d normal = tag.marker_from_tag.rotate(Eigen::Vector3d::UnitZ());
    EXPECT_NEAR(centre.norm(), 20, 1e-12) << tag.id;
    EXPECT_NEAR(normal.dot(centre.normalized()), 1, 1e-12) << tag.id;
  }
  ASSERT_NE(cube.findTag(4), nullptr);
  EXPECT_EQ(cube.findTag(0), nullptr);
  // marker1 and marker2: 2 x 2 boards of 50 mm tags 70 mm apart, no id shared with the cube or each other.
  const MarkerDefinition marker1 = loadMarker(sourceDir() / "resources/tools/marker1.json");
  const MarkerDefinition marker2 = loadMarker(sourceDir() / "resources/tools/marker2.json");
  std::set<int> ids;
  for (const auto& tag : cube.tags) ids.insert(tag.id);
  for (const MarkerDefinition* board : {&marker1, &marker2}) {
    ASSERT_EQ(board->tags.size(), 4u) << board->name;
    for (const auto& tag : board->tags) {
      EXPECT_EQ(tag.size_mm, 50) << board->name;
      EXPECT_NEAR(tag.marker_from_tag.translation().norm(), 35 * std::sqrt(2.0), 1e-9) << board->name;
      EXPECT_TRUE(ids.insert(tag.id).second) << board->name << " reuses tag id " << tag.id;
    }
  }
}

TEST(Marker, BadDefinitionsAreRefusedNamingTheField) {
  TempDir dir;
  struct Bad {
    const char* json;
    const char* field;
  };
  for (const Bad& bad :
       {Bad{R"({"version": 2, "name": "m", "tags": [{"id": 1, "size_mm": 10}]})", "version"},
        Bad{R"({"version": 1, "name": "m", "family": "tag12h3", "tags": [{"id": 1, "size_mm": 10}]})", "family"},
        Bad{R"({"version": 1, "name": "m", "tags": []})", "tags"},
        Bad{R"({"version": 1, "name": "m", "tags": [{"id": 1, "size_mm": 10}, {"id": 1, "size_mm": 10}]})", "tags[1].id"},
        Bad{R"({"version": 1, "name": "m", "tags": [{"id": -1, "size_mm": 10}]})", "tags[0].id"},
        Bad{R"({"version": 1, "name": "m", "tags": [{"id": 587, "size_mm": 10}]})", "tags[0].id"},
        Bad{R"({"version": 1, "name": "m", "family": "tag16h5", "tags": [{"id": 30, "size_mm": 10}]})", "tags[0].id"},
        Bad{R"({"version": 1, "name": "m", "tags": [{"id": 1, "size_mm": 0}]})", "tags[0].size_mm"},
        Bad{R"({"version": 1, "name": "m", "tags": [{"id": 1, "size_mm": 10, "marker_from_tag": [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}]})",
            "tags[0].marker_from_tag"},
        Bad{R"({"version": 1, "name": "m", "tags": [{"id": 1, "size_mm": 10}], "body": {"size_mm": [1, 0, 1]}})", "body.size_mm"}}) {
    writeFile(dir / "m.json", bad.json);
    try {
      loadMarker(dir / "m.json");
      ADD_FAILURE() << bad.json;
    } catch (const FormatError& e) {
      EXPECT_EQ(e.field(), bad.field) << e.what();
    }
  }
  EXPECT_THROW(loadMarker(dir / "missing.json"), FileError);
}

}  // namespace
}  // namespace hipnav::model
