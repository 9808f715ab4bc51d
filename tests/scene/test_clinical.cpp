// Clinical inputs (issue 10): the phantom exported the way a 3D Slicer segmentation comes (meshes
// in mm and LPS, lesions as a markups point list) plans like the metre scene; markups in RAS and
// LPS, .fcsv and .mrk.json agree; bad markups files and image-frame fields give clear errors; a
// grid derived from the organs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "hyplan/core/check.hpp"
#include "hyplan/scene/image_frame.hpp"
#include "hyplan/scene/markups.hpp"
#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

namespace fs = std::filesystem;
using namespace hyplan;
using namespace hyplan::scene;

namespace {

const fs::path kData = fs::path(HYPLAN_SOURCE_DIR) / "data";
const fs::path kMetreScene = kData / "scenes/prostate_biopsy.yaml";
const fs::path kMmScene = kData / "scenes/prostate_biopsy_mm_lps.yaml";
const fs::path kClinical = kData / "clinical/phantom_mm_lps";

/// The export of the shipped example (docs/clinical-inputs.md): p_I = R_IP p_P + t_IP [m], then mm.
SE3 X_IP() {
  SE3 X = SE3::Identity();
  X.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  X.translation() = Vec3(0.0025, 0.041, -0.118);
  return X;
}
Vec3 to_lps_mm(const Vec3& p_P) {
  return 1e3 * Vec3(X_IP() * p_P);
}

fs::path scratch(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("hyplan_clinical_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

MarkupPointList lesions_lps_mm(const SceneSpec& metre) {
  MarkupPointList l;
  l.coordinate_system = "LPS";
  // to 1e-9 mm, as a person would write them (1e-12 m: far below the 1e-9 m the tests ask)
  for (const TargetSpec& t : metre.targets)
    l.points.push_back({t.name, Vec3((to_lps_mm(t.center_P) * 1e9).array().round() / 1e9)});
  return l;
}

MarkupPointList to_ras(MarkupPointList l) {
  l.coordinate_system = "RAS";
  for (MarkupPoint& p : l.points) {
    p.position.x() = -p.position.x();
    p.position.y() = -p.position.y();
  }
  return l;
}

void expect_same_targets(const std::vector<TargetSpec>& a, const std::vector<TargetSpec>& b,
                         double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_LE((a[i].center_P - b[i].center_P).cwiseAbs().maxCoeff(), tol) << a[i].name;
    EXPECT_EQ(a[i].radius, b[i].radius);
  }
}

PlanReport quick_plan(const fs::path& scene, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> o{"planning.bed_search=false", "planning.alignment_frame_cap=60",
                             "planning.robustness.enabled=false"};
  o.insert(o.end(), extra.begin(), extra.end());
  const SceneSpec sc = load_scene(scene.string(), o);
  const SceneAssets assets = load_scene_assets(sc);
  return run_biopsy_plan(plan_model_factory(sc, assets), plan_settings(sc));
}

}  // namespace

// ------------------------------------------------------------------------------------------
// the shipped example is the phantom in mm/LPS

// Writes data/clinical/phantom_mm_lps/ from data/meshes/ (run with
// --gtest_also_run_disabled_tests --gtest_filter='*Regenerate*'); ShippedExample* checks them.
TEST(ClinicalExample, DISABLED_RegenerateShippedFiles) {
  const SceneSpec metre = load_scene(kMetreScene.string());
  fs::create_directories(kClinical);
  for (const OrganSpec& o : metre.patient.organs) {
    TriangleMesh m = read_triangle_mesh(o.mesh);
    for (Eigen::Index i = 0; i < m.V.rows(); ++i)
      m.V.row(i) = to_lps_mm(m.V.row(i).transpose()).transpose();
    write_triangle_mesh(kClinical / fs::path(o.mesh).filename(), m);
  }
  write_markups_json(kClinical / "lesions.mrk.json", lesions_lps_mm(metre));
  write_markups_fcsv(kClinical / "lesions_ras.fcsv", to_ras(lesions_lps_mm(metre)));
}

TEST(ClinicalExample, ShippedMeshesAreThePhantomInMillimetresLps) {
  const SceneSpec metre = load_scene(kMetreScene.string());
  const SceneSpec mm = load_scene(kMmScene.string());
  EXPECT_EQ(mm.patient.image.units, "mm");
  EXPECT_EQ(mm.patient.image.coordinates, "LPS");
  EXPECT_LE((mm.patient.image.X_PI.matrix() - X_IP().inverse().matrix()).cwiseAbs().maxCoeff(),
            1e-17);
  const SceneAssets a = load_scene_assets(metre), b = load_scene_assets(mm);
  ASSERT_EQ(a.organ_meshes.size(), b.organ_meshes.size());
  double worst = 0;
  for (std::size_t i = 0; i < a.organ_meshes.size(); ++i) {
    ASSERT_EQ(a.organ_meshes[i].F, b.organ_meshes[i].F) << metre.patient.organs[i].name;
    worst = std::max(worst, (a.organ_meshes[i].V - b.organ_meshes[i].V).cwiseAbs().maxCoeff());
    EXPECT_EQ(a.organ_volumes[i].num_hexes(), b.organ_volumes[i].num_hexes());
  }
  std::printf(
      "  organ vertices, mm/LPS scene vs metre scene: max |difference| %.2e m "
      "(float32 STL)\n",
      worst);
  EXPECT_LE(worst, 2e-8);  // float32 of ~120 mm, then of ~0.1 m
}

TEST(ClinicalExample, MarkupsTargetsEqualTheMetreScenesTo1e9) {
  const SceneSpec metre = load_scene(kMetreScene.string());
  const SceneSpec mm = load_scene(kMmScene.string());
  expect_same_targets(metre.targets, mm.targets, 1e-9);
  double worst = 0;
  for (std::size_t i = 0; i < metre.targets.size(); ++i)
    worst = std::max(worst, (metre.targets[i].center_P - mm.targets[i].center_P).norm());
  std::printf("  targets, mm/LPS markups vs metre scene: max |difference| %.2e m\n", worst);
  // the legacy RAS .fcsv shipped beside it gives the same targets
  const SceneSpec ras = load_scene(
      kMmScene.string(), {"targets_markups=" + (kClinical / "lesions_ras.fcsv").string()});
  expect_same_targets(mm.targets, ras.targets, 1e-12);
}

// The same plan: insertion and per-target statuses. The figures after a capped alignment are not
// compared: the planner's contact active sets make them sensitive to any perturbation (the metre
// scene itself with the bed moved by 1e-9 m changes T4's alignment error from 0.24 m to 4e-4 m at
// 60 frames), and the float32 STL vertices of the two scenes differ by ~4e-9 m. They are printed,
// with that 1e-9 m baseline, for the record.
TEST(ClinicalExample, PlansLikeTheMetreScene) {
  const PlanReport a = quick_plan(kMetreScene), b = quick_plan(kMmScene);
  const PlanReport base = quick_plan(kMetreScene, {"patient.bed_height=1e-9"});
  EXPECT_EQ(a.insertion.status, StepStatus::converged);
  EXPECT_EQ(a.insertion.status, b.insertion.status);
  EXPECT_EQ(a.insertion.frames, b.insertion.frames);
  EXPECT_NEAR(a.insertion.final_error, b.insertion.final_error, 1e-8);
  std::printf("  insertion: metre %s, %d frames, tip error %.4e m | mm/LPS %s, %d frames, %.4e m\n",
              to_string(a.insertion.status), a.insertion.frames, a.insertion.final_error,
              to_string(b.insertion.status), b.insertion.frames, b.insertion.final_error);
  ASSERT_EQ(a.targets.size(), b.targets.size());
  ASSERT_EQ(a.targets.size(), base.targets.size());
  for (std::size_t i = 0; i < a.targets.size(); ++i) {
    const TargetReport &ta = a.targets[i], &tb = b.targets[i], &tc = base.targets[i];
    std::printf(
        "  %s: metre %s (align %.3e m, miss %.3e m) | mm/LPS %s (align %.3e m, miss %.3e m)"
        " | metre, bed +1e-9 m: %s (align %.3e m, miss %.3e m)\n",
        ta.name.c_str(), to_string(ta.status), ta.alignment_error, ta.needle.miss_distance,
        to_string(tb.status), tb.alignment_error, tb.needle.miss_distance, to_string(tc.status),
        tc.alignment_error, tc.needle.miss_distance);
    EXPECT_EQ(ta.name, tb.name);
    EXPECT_EQ(ta.status, tb.status) << ta.name;
    EXPECT_EQ(ta.needle.hit, tb.needle.hit) << ta.name;
    EXPECT_LE((ta.center_P - tb.center_P).norm(), 1e-9);
    EXPECT_EQ(ta.radius, tb.radius);
    // the report echoes each target in the image frame: the markups file's numbers
    EXPECT_EQ(tb.image_frame, "LPS mm");
    EXPECT_EQ(ta.image_frame, "P m");
    EXPECT_EQ(ta.center_image, ta.center_P);
    EXPECT_LE((tb.center_image - to_lps_mm(ta.center_P)).cwiseAbs().maxCoeff(), 1e-9);  // mm
  }
  EXPECT_EQ(a.targets[0].status, TargetStatus::reached);
  const auto j = nlohmann::json::parse(report_to_json(b, "mm.yaml", false));
  EXPECT_EQ(j["targets"][0]["image_frame"], "LPS mm");
  EXPECT_EQ(j["targets"][0]["center_image"].size(), 3u);
}

// ------------------------------------------------------------------------------------------
// markups files

TEST(Markups, JsonAndFcsvOfTheSamePointsAgree) {
  const fs::path d = scratch("formats");
  const SceneSpec metre = load_scene(kMetreScene.string());
  const MarkupPointList l = lesions_lps_mm(metre);
  write_markups_json(d / "a.mrk.json", l);
  write_markups_fcsv(d / "a.fcsv", l);
  const MarkupPointList j = read_markups(d / "a.mrk.json"), f = read_markups(d / "a.fcsv");
  ASSERT_EQ(j.points.size(), l.points.size());
  ASSERT_EQ(f.points.size(), l.points.size());
  for (std::size_t i = 0; i < l.points.size(); ++i) {
    EXPECT_EQ(j.points[i].label, l.points[i].label);
    EXPECT_EQ(f.points[i].label, l.points[i].label);
    EXPECT_EQ(j.points[i].position, l.points[i].position);  // 17 digits: exact
    EXPECT_EQ(f.points[i].position, l.points[i].position);
  }
  EXPECT_EQ(j.coordinate_system, "LPS");
  EXPECT_EQ(f.coordinate_system, "LPS");
  // a scene reading either gives the same targets
  const SceneSpec sj =
      load_scene(kMmScene.string(), {"targets_markups=" + (d / "a.mrk.json").string()});
  const SceneSpec sf =
      load_scene(kMmScene.string(), {"targets_markups=" + (d / "a.fcsv").string()});
  expect_same_targets(sj.targets, sf.targets, 0.0);
}

TEST(Markups, ReadsFilesAsSlicerWritesThem) {
  const fs::path d = scratch("slicer");
  // Slicer 5 point list: extra fields everywhere, a line markup before it (skipped)
  write_text(d / "F.mrk.json", R"({
"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
"markups": [
  {"type": "Line", "coordinateSystem": "LPS", "controlPoints": [{"label": "L-1", "position": [0, 0, 0]}]},
  {"type": "Fiducial", "coordinateSystem": "RAS", "coordinateUnits": "mm", "locked": false,
   "fixedNumberOfControlPoints": false, "labelFormat": "%N-%d", "lastUsedControlPointNumber": 2,
   "controlPoints": [
     {"id": "1", "label": "F-1", "description": "", "associatedNodeID": "vtkMRMLScalarVolumeNode1",
      "position": [-12.5, 30.25, -118.0], "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
      "selected": true, "locked": false, "visibility": true, "positionStatus": "defined"},
     {"id": "2", "label": "lesion, apex", "position": [1, 2, 3]}],
   "measurements": [], "display": {"visibility": true, "opacity": 1.0}}]})");
  const MarkupPointList j = read_markups(d / "F.mrk.json");
  EXPECT_EQ(j.coordinate_system, "RAS");
  ASSERT_EQ(j.points.size(), 2u);
  EXPECT_EQ(j.points[0].label, "F-1");
  EXPECT_EQ(j.points[0].position, Vec3(-12.5, 30.25, -118.0));
  // legacy .fcsv: numeric coordinate system (0 = RAS), a quoted label with a comma
  write_text(
      d / "F.fcsv",
      "# Markups fiducial file version = 4.10\n# CoordinateSystem = 0\n"
      "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n"
      "vtkMRMLMarkupsFiducialNode_0,-12.5,30.25,-118,0,0,0,1,1,1,0,F-1,,vtkMRMLScalarVolumeNode1\n"
      "vtkMRMLMarkupsFiducialNode_1,1,2,3,0,0,0,1,1,1,0,\"lesion, apex\",,\n");
  const MarkupPointList f = read_markups(d / "F.fcsv");
  EXPECT_EQ(f.coordinate_system, "RAS");
  ASSERT_EQ(f.points.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(f.points[i].label, j.points[i].label);
    EXPECT_EQ(f.points[i].position, j.points[i].position);
  }
  write_text(d / "G.fcsv", "# CoordinateSystem = 1\n1,4,5,6,0,0,0,1,1,1,0,G-1,,\n");
  EXPECT_EQ(read_markups(d / "G.fcsv").coordinate_system, "LPS");
  write_text(d / "H.fcsv", "1,4,5,6,0,0,0,1,1,1,0,H-1,,\n");  // no header: RAS (Slicer < 4.11)
  EXPECT_EQ(read_markups(d / "H.fcsv").coordinate_system, "RAS");
}

TEST(Markups, RasAndLpsOfTheSamePointsGiveTheSameTargets) {
  const fs::path d = scratch("ras");
  const SceneSpec metre = load_scene(kMetreScene.string());
  const MarkupPointList lps = lesions_lps_mm(metre), ras = to_ras(lps);
  write_markups_json(d / "lps.mrk.json", lps);
  write_markups_json(d / "ras.mrk.json", ras);
  write_markups_fcsv(d / "ras.fcsv", ras);
  const std::string s = kMmScene.string();
  const SceneSpec a = load_scene(s, {"targets_markups=" + (d / "lps.mrk.json").string()});
  const SceneSpec b = load_scene(s, {"targets_markups=" + (d / "ras.mrk.json").string()});
  const SceneSpec c = load_scene(s, {"targets_markups=" + (d / "ras.fcsv").string()});
  expect_same_targets(a.targets, b.targets, 0.0);  // a sign flip is exact
  expect_same_targets(a.targets, c.targets, 0.0);
  expect_same_targets(a.targets, metre.targets, 1e-9);
  // the same in a scene whose image frame is RAS (meshes in RAS): the markups follow it
  ImageFrameSpec f;
  f.units = "mm";
  f.coordinates = "RAS";
  for (std::size_t i = 0; i < lps.points.size(); ++i) {
    EXPECT_EQ(markup_to_image(f, lps, lps.points[i].position, "x"), ras.points[i].position);
    EXPECT_EQ(markup_to_image(f, ras, ras.points[i].position, "x"), ras.points[i].position);
  }
}

TEST(Markups, BadFilesNameTheFileAndTheLineOrField) {
  const fs::path d = scratch("bad");
  struct Case {
    std::string name, text, expect;
  };
  const std::vector<Case> cases{
      {"syntax.mrk.json", "{\"markups\": [\n{\"type\": \"Fiducial\",\n \"controlPoints\": [}]}",
       "syntax.mrk.json:3: expected markups JSON, got a syntax error"},
      {"nolist.mrk.json", "{\"points\": []}",
       "nolist.mrk.json: markups: expected an object with a 'markups' list"},
      {"cs.mrk.json",
       R"({"markups": [{"type": "Fiducial", "coordinateSystem": "XYZ", "controlPoints": []}]})",
       "cs.mrk.json: markups[0].coordinateSystem: expected \"LPS\" or \"RAS\", got string \"XYZ\""},
      {"units.mrk.json",
       R"({"markups": [{"type": "Fiducial", "coordinateUnits": "um", "controlPoints": []}]})",
       "units.mrk.json: markups[0].coordinateUnits: expected \"mm\""},
      {"pos.mrk.json",
       R"({"markups": [{"type": "Fiducial", "controlPoints": [{"label": "a", "position": [1, 2]}]}]})",
       "pos.mrk.json: markups[0].controlPoints[0].position: expected 3 numbers [mm], got array "
       "[1,2]"},
      {"posnum.mrk.json",
       R"({"markups": [{"type": "Fiducial", "controlPoints": [{"label": "a", "position": [1, "x", 3]}]}]})",
       "posnum.mrk.json: markups[0].controlPoints[0].position[1]: expected a finite number, got "
       "string \"x\""},
      {"undef.mrk.json",
       R"({"markups": [{"type": "Fiducial", "controlPoints": [{"label": "a", "positionStatus": "undefined"}]}]})",
       "undef.mrk.json: markups[0].controlPoints[0].positionStatus: expected \"defined\" (a placed "
       "point)"},
      {"dup.mrk.json",
       R"({"markups": [{"type": "Fiducial", "controlPoints": [{"label": "a", "position": [1, 2, 3]}, {"label": "a", "position": [1, 2, 3]}]}]})",
       "dup.mrk.json: markups[0].controlPoints[1].label: expected unique labels (they name the "
       "targets), got 'a' twice"},
      {"nolabel.mrk.json",
       R"({"markups": [{"type": "Fiducial", "controlPoints": [{"position": [1, 2, 3]}]}]})",
       "nolabel.mrk.json: markups[0].controlPoints[0].label: expected a non-empty label"},
      {"lines.mrk.json", R"({"markups": [{"type": "Line", "controlPoints": []}]})",
       "lines.mrk.json: markups: expected a markup of type Fiducial (a point list), got none"},
      {"empty.mrk.json", R"({"markups": [{"type": "Fiducial", "controlPoints": []}]})",
       "empty.mrk.json: markups: expected at least one control point"},
      {"cs.fcsv", "# CoordinateSystem = 2\n1,1,2,3,0,0,0,1,1,1,0,a,,\n",
       "cs.fcsv:1: CoordinateSystem: expected LPS, RAS, 0 (RAS) or 1 (LPS), got '2'"},
      {"num.fcsv",
       "# CoordinateSystem = LPS\n1,1,2,3,0,0,0,1,1,1,0,a,,\n2,1,abc,3,0,0,0,1,1,1,0,b,,\n",
       "num.fcsv:3: y: expected a finite number [mm], got 'abc'"},
      {"short.fcsv", "# CoordinateSystem = LPS\n1,1,2,3\n",
       "short.fcsv:2: expected at least 12 comma-separated fields (14 columns), got 4"},
      {"cols.fcsv", "# columns = id,x,y,label\n1,1,2,a\n",
       "cols.fcsv:1: expected a 'z' column in '# columns =', got none"},
      {"quote.fcsv", "1,1,2,3,0,0,0,1,1,1,0,\"a,,\n",
       "quote.fcsv:1: expected CSV fields, got an unterminated \" quote"},
      {"dup.fcsv", "1,1,2,3,0,0,0,1,1,1,0,a,,\n2,1,2,3,0,0,0,1,1,1,0,a,,\n",
       "dup.fcsv:2: label: expected unique labels"},
      {"none.fcsv", "# CoordinateSystem = LPS\n", "none.fcsv:1: expected at least one point line"},
      {"points.txt", "1,2,3\n",
       "points.txt: extension: expected a .mrk.json or .fcsv markups file"},
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    write_text(d / k.name, k.text);
    const std::string e = error_of([&] { read_markups(d / k.name); });
    EXPECT_NE(e.find(k.expect), std::string::npos) << e;
    EXPECT_EQ(e.rfind((d / k.name).string(), 0), 0u) << e;
  }
  EXPECT_NE(error_of([&] { read_markups(d / "missing.mrk.json"); }).find("does not name a file"),
            std::string::npos);
  // in a scene: the markups error says which scene line named the file
  const std::string e = error_of(
      [&] { load_scene(kMmScene.string(), {"targets_markups=" + (d / "dup.fcsv").string()}); });
  EXPECT_NE(e.find("dup.fcsv:2: label: expected unique labels"), std::string::npos) << e;
  EXPECT_NE(e.find("(in the targets_markups named at "), std::string::npos) << e;
}

// ------------------------------------------------------------------------------------------
// scene fields

TEST(ClinicalScene, ImageFrameFieldsAreCheckedAndRoundTrip) {
  const std::string s = kMmScene.string();
  auto err = [&](const std::vector<std::string>& o) { return error_of([&] { load_scene(s, o); }); };
  EXPECT_NE(err({"patient.image_units=cm"}).find("patient.image_units: expected m or mm, got cm"),
            std::string::npos);
  EXPECT_NE(err({"patient.image_coordinates=RAI"})
                .find("patient.image_coordinates: expected LPS, RAS or P (already the patient "
                      "frame), got RAI"),
            std::string::npos);
  EXPECT_NE(err({"patient.image_to_patient.scale=2"}).find("unknown field 'scale'"),
            std::string::npos);
  EXPECT_NE(err({"targets_radius=-1"}).find("targets_radius: expected a number > 0 m, got -1"),
            std::string::npos);
  EXPECT_NE(err({"targets_file=../meshes/targets.json"})
                .find("expected one of targets, targets_file or targets_markups, got both "
                      "targets_file and targets_markups"),
            std::string::npos);
  EXPECT_NE(err({"targets.0.radius=0.004"}).find("from targets_markups"), std::string::npos);
  // a wrong transform puts the lesions outside the grid: the message shows both frames
  const std::string far = err({"patient.image_to_patient.position=[0.5, 0, 0]"});
  EXPECT_NE(far.find("lesions.mrk.json: point 'T1': expected a point inside the patient grid"),
            std::string::npos)
      << far;
  EXPECT_NE(far.find("mm LPS in the file; check patient.image_to_patient"), std::string::npos)
      << far;
  // LPS/RAS without a transform; RAS markups in a P scene
  const std::string no_tf = error_of([&] {
    parse_scene(
        "format: 1\nrobot: {urdf: ../robots/arm5.urdf}\npatient:\n  image_coordinates: LPS\n"
        "  organs: [{name: r, role: rectum, mesh: ../clinical/phantom_mm_lps/rectum_wall.stl}]\n"
        "targets: [{name: a, center: [0, 0, 0]}]\n"
        "planning: {insertion_waypoints: [{position: [-0.1, 0, 0]}]}\n",
        s);
  });
  EXPECT_NE(no_tf.find(":4: patient.image_to_patient: expected the pose of the image frame in P"),
            std::string::npos)
      << no_tf;
  const std::string ras_in_p = err({"patient.image_coordinates=P",
                                    "targets_markups=../clinical/phantom_mm_lps/lesions_ras.fcsv"});
  EXPECT_NE(ras_in_p.find("expected LPS coordinates (patient.image_coordinates is P"),
            std::string::npos)
      << ras_in_p;
  // the writer keeps the image frame; targets come back inline, in P, bit for bit
  const SceneSpec a = load_scene(s);
  const fs::path d = scratch("roundtrip");
  write_text(d / "effective.yaml", scene_to_yaml(a));
  const SceneSpec b = load_scene((d / "effective.yaml").string());
  EXPECT_EQ(b.patient.image.units, "mm");
  EXPECT_EQ(b.patient.image.coordinates, "LPS");
  EXPECT_EQ(b.patient.image.X_PI.matrix(), a.patient.image.X_PI.matrix());
  EXPECT_EQ(b.patient.grid_min, a.patient.grid_min);
  EXPECT_FALSE(b.patient.grid_margin.has_value());
  expect_same_targets(a.targets, b.targets, 0.0);
  EXPECT_EQ(scene_to_yaml(b), scene_to_yaml(a));
}

TEST(ClinicalScene, GridFromTheOrgansBoundingBoxPlusTheMargin) {
  // the mm scene without grid_min/grid_max, written next to it so its relative paths hold
  std::ifstream in(kMmScene);
  std::stringstream text;
  text << in.rdbuf();
  std::string yaml = text.str();
  for (const char* key : {"  grid_min:", "  grid_max:"}) {
    const auto at = yaml.find(key);
    ASSERT_NE(at, std::string::npos);
    yaml.erase(at, yaml.find('\n', at) - at + 1);
  }
  const SceneSpec s = parse_scene(yaml, kMmScene.string());
  ASSERT_TRUE(s.patient.grid_margin.has_value());
  EXPECT_EQ(*s.patient.grid_margin, kDefaultGridMargin);
  const SceneAssets assets = load_scene_assets(s);
  Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
  for (const TriangleMesh& m : assets.organ_meshes) {
    lo = lo.cwiseMin(Vec3(m.V.colwise().minCoeff().transpose()));
    hi = hi.cwiseMax(Vec3(m.V.colwise().maxCoeff().transpose()));
  }
  EXPECT_EQ(s.patient.grid_min, Vec3(lo - Vec3::Constant(0.02)));
  EXPECT_EQ(s.patient.grid_max, Vec3(hi + Vec3::Constant(0.02)));
  std::printf("  derived grid: [%.4f, %.4f, %.4f] .. [%.4f, %.4f, %.4f] m\n",
              s.patient.grid_min.x(), s.patient.grid_min.y(), s.patient.grid_min.z(),
              s.patient.grid_max.x(), s.patient.grid_max.y(), s.patient.grid_max.z());
  // another margin; only one corner given; a margin next to a given box
  const SceneSpec s5 = parse_scene(yaml, kMmScene.string(), {"patient.grid_margin=0.05"});
  EXPECT_EQ(s5.patient.grid_min, Vec3(lo - Vec3::Constant(0.05)));
  EXPECT_NE(error_of([&] {
              parse_scene(yaml, kMmScene.string(), {"patient.grid_min=[-0.1, -0.1, -0.1]"});
            }).find("patient.grid_max: expected both grid_min and grid_max, or neither"),
            std::string::npos);
  EXPECT_NE(
      error_of([&] {
        load_scene(kMmScene.string(), {"patient.grid_margin=0.01"});
      }).find("patient.grid_margin: expected no grid_margin with an explicit grid_min/grid_max"),
      std::string::npos);
  // the writer keeps the derivation (grid_margin, no box), so reading it again gives the same box
  const fs::path d = scratch("derived") / "effective.yaml";  // the writer's paths are absolute
  write_text(d, scene_to_yaml(s));
  const SceneSpec b = load_scene(d.string());
  EXPECT_EQ(b.patient.grid_min, s.patient.grid_min);
  EXPECT_EQ(b.patient.grid_max, s.patient.grid_max);
  EXPECT_EQ(b.patient.grid_margin, s.patient.grid_margin);
  // and it builds a model
  const auto model = build_plan_model(s, assets, 0.0);
  EXPECT_EQ(model->targets.size(), 4u);
}
