// hview's rendering, checked on pictures read back from PNG (OpenImageIO): small known scenes
// whose pixels must land where the camera puts them, in the legend's colours. Needs an X
// display; ctest runs this binary under xvfb-run (tests/view/run.sh).
#include <gtest/gtest.h>

#include <cmath>

#include "hand/io/image.h"
#include "hand/io/mesh_io.h"
#include "hand/view/colours.h"
#include "hand/view/render.h"
#include "hand/view/scene.h"
#include "test_util.h"
#include "view/project.h"

using namespace hand;

namespace {

// A closed axis-aligned box, outward-facing triangles.
TriMesh box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriMesh m;
  m.V.resize(8, 3);
  for (int c = 0; c < 8; ++c)
    m.V.row(c) << (c & 1 ? hi.x() : lo.x()), (c & 2 ? hi.y() : lo.y()), (c & 4 ? hi.z() : lo.z());
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

// The pixel box (x0, y0, x1, y1; inclusive) of pixels whose colour points the way `rgb` does
// (within `deg`, so that shading does not matter) in a region; count in *n.
Eigen::Vector4i colour_box(const io::Image& img, const Eigen::Vector3d& rgb, double deg, int* n,
                           Eigen::Vector4i region = Eigen::Vector4i(0, 0, 1 << 30, 1 << 30)) {
  Eigen::Vector4i b(1 << 30, 1 << 30, -1, -1);
  *n = 0;
  const Eigen::Vector3d want = rgb.normalized();
  for (int y = std::max(0, region[1]); y < std::min(img.height, region[3]); ++y)
    for (int x = std::max(0, region[0]); x < std::min(img.width, region[2]); ++x) {
      const std::uint8_t* p = &img.pixels[(static_cast<std::size_t>(y) * img.width + x) * img.channels];
      const Eigen::Vector3d c(p[0], p[1], p[2]);
      if (c.norm() < 30 || std::acos(std::min(1.0, c.normalized().dot(want))) > deg * M_PI / 180) continue;
      b = Eigen::Vector4i(std::min(b[0], x), std::min(b[1], y), std::max(b[2], x), std::max(b[3], y));
      ++*n;
    }
  return b;
}

class ViewRender : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string why;
    if (!view::display_available(&why)) GTEST_SKIP() << why;
  }
  test::TempDir dir;
};

}  // namespace

TEST_F(ViewRender, ABoxLandsWhereTheCameraPutsIt) {
  view::Panel p;
  p.meshes.push_back(view::bone_item(box({10, 20, 30}, {30, 35, 42}), "mc2"));
  view::Figure fig;
  fig.panels.push_back(p);
  view::RenderOptions o;
  o.width = 640, o.height = 480, o.legend = false;
  view::Camera cam;  // oblique, so that three faces show
  cam.position = {120, -60, 200}, cam.focal_point = {20, 27, 36}, cam.view_up = {0, 0, 1}, cam.view_angle_deg = 30;
  o.camera = cam;
  const std::string png = dir / "box.png";
  view::render_to_png(fig, o, png);
  const io::Image img = io::read_image(png);
  ASSERT_EQ(img.width, 640);
  ASSERT_EQ(img.height, 480);
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  const TriMesh b = p.meshes[0].mesh;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector2d q = test::project(cam, 640, 480, b.V.row(c).transpose());
    lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  }
  int n = 0;
  const Eigen::Vector4i got = colour_box(img, view::bone_colour("mc2"), 8, &n);
  ASSERT_GT(n, 0) << "blank picture: no pixel of mc2's colour";
  // Within 2.5 pixels of the projected corners (a pixel counts when its centre is inside; at a
  // silhouette's sharp corner antialiasing blends the last row or two with the background).
  EXPECT_NEAR(got[0], lo.x(), 2.5);
  EXPECT_NEAR(got[1], lo.y(), 2.5);
  EXPECT_NEAR(got[2], hi.x(), 2.5);
  EXPECT_NEAR(got[3], hi.y(), 2.5);
  EXPECT_GT(n, 0.6 * (hi - lo).prod()) << "the box is not filled";
}

TEST_F(ViewRender, PresetViewsFitTheSceneAndLegendColoursAreTheBones) {
  // mc2 and prox3 distal of it (+y), mc1 on the radial side (-x): hphantom's frame.
  view::Panel p;
  p.meshes.push_back(view::bone_item(box({0, 0, 0}, {12, 60, 10}), "mc2"));
  p.meshes.push_back(view::bone_item(box({0, 70, 0}, {12, 110, 10}), "prox3"));
  p.meshes.push_back(view::bone_item(box({-40, 0, 0}, {-28, 40, 10}), "mc1"));
  view::Figure fig;
  fig.panels.push_back(p);
  view::RenderOptions o;
  o.width = 800, o.height = 700, o.view = view::View::Palm;
  const std::string png = dir / "palm.png";
  const view::Rendered r = view::render_to_png(fig, o, png);
  const io::Image img = io::read_image(png);
  ASSERT_EQ(r.panels.size(), 1u);
  const Eigen::Vector4i vp = r.panels[0].viewport_px;
  int n[3];
  Eigen::Vector4i b[3];
  const char* names[3] = {"mc2", "prox3", "mc1"};
  for (int i = 0; i < 3; ++i) b[i] = colour_box(img, view::bone_colour(names[i]), 8, &n[i], vp);
  for (int i = 0; i < 3; ++i) ASSERT_GT(n[i], 100) << names[i] << " not drawn";
  // Upright palm view of a right hand: fingers up, the radial side (mc1) on the right.
  EXPECT_LT(b[1][3], b[0][1]) << "prox3 should be above mc2";
  EXPECT_GT(b[2][0], b[0][2]) << "mc1 should be right of mc2";
  // The scene fills the panel within its 4% margin, centred.
  const Eigen::Vector4i all(std::min({b[0][0], b[1][0], b[2][0]}), std::min({b[0][1], b[1][1], b[2][1]}),
                            std::max({b[0][2], b[1][2], b[2][2]}), std::max({b[0][3], b[1][3], b[2][3]}));
  const double w = vp[2] - vp[0], h = vp[3] - vp[1];
  EXPECT_GE(all[0] - vp[0], 0.03 * w);
  EXPECT_GE(vp[2] - 1 - all[2], 0.03 * w);
  EXPECT_GE(all[1] - vp[1], 0.03 * h);
  EXPECT_GE(vp[3] - 1 - all[3], 0.03 * h);
  EXPECT_TRUE(all[1] - vp[1] < 0.06 * h || all[0] - vp[0] < 0.06 * w) << "the fit is loose";
  EXPECT_NEAR((all[0] + all[2]) / 2.0, (vp[0] + vp[2]) / 2.0, 0.03 * w);
  EXPECT_NEAR((all[1] + all[3]) / 2.0, (vp[1] + vp[3]) / 2.0, 0.03 * h);
  // The legend lists each bone once, with a square of exactly its colour.
  ASSERT_EQ(r.legend.size(), 3u);
  for (const auto& e : r.legend) {
    const auto want = view::to_rgb8(view::bone_colour(e.label));
    const std::uint8_t* px = &img.pixels[(static_cast<std::size_t>((e.box_px[1] + e.box_px[3]) / 2) * img.width +
                                         (e.box_px[0] + e.box_px[2]) / 2) * 3];
    EXPECT_EQ(px[0], want[0]) << e.label;
    EXPECT_EQ(px[1], want[1]) << e.label;
    EXPECT_EQ(px[2], want[2]) << e.label;
    EXPECT_GE(e.box_px[0], vp[2]) << "the legend lies right of the panel";
  }
}

TEST_F(ViewRender, TetCutAwayKeepsOneSideInItsMaterialColour) {
  // Two unit cubes side by side (6 tets each), x < 1 "default" and x > 1 "dorsal".
  TetMesh m;
  m.V.resize(12, 3);
  for (int i = 0; i < 12; ++i) m.V.row(i) << 10.0 * (i % 3), 10.0 * ((i / 3) % 2), 10.0 * (i / 6);
  auto id = [](int x, int y, int z) { return x + 3 * y + 6 * z; };
  std::vector<Eigen::Vector4i> tets;
  std::vector<int> mat;
  for (int cx = 0; cx < 2; ++cx) {
    const int c[8] = {id(cx, 0, 0), id(cx + 1, 0, 0), id(cx, 1, 0), id(cx + 1, 1, 0),
                      id(cx, 0, 1), id(cx + 1, 0, 1), id(cx, 1, 1), id(cx + 1, 1, 1)};
    const int k[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7}, {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
    for (const auto& t : k) tets.emplace_back(c[t[0]], c[t[1]], c[t[2]], c[t[3]]), mat.push_back(cx);
  }
  m.T.resize(static_cast<Eigen::Index>(tets.size()), 4);
  Eigen::MatrixXd material(static_cast<Eigen::Index>(tets.size()), 1);
  for (std::size_t t = 0; t < tets.size(); ++t) m.T.row(t) = tets[t].transpose(), material(t, 0) = mat[t];
  m.cell_data["material"] = {material, true};
  m.materials = {Material{"default"}, Material{"dorsal"}};
  view::Figure fig;
  fig.panels.resize(2);
  fig.panels[0].tets.push_back(view::TetItem{m});
  fig.panels[1].tets.push_back(view::cut_tets(m, nullptr, Eigen::Vector3d::UnitX()));  // keeps x < 10
  view::RenderOptions o;
  o.width = 800, o.height = 400, o.legend = false, o.view = view::View::Back;
  fig.columns = 2;
  fig.shared_camera = true;
  const std::string png = dir / "tets.png";
  const view::Rendered r = view::render_to_png(fig, o, png);
  const io::Image img = io::read_image(png);
  int n[2][2];
  for (int p = 0; p < 2; ++p)
    for (int k = 0; k < 2; ++k)
      colour_box(img, view::material_colour(k == 0 ? "default" : "dorsal"), 6, &n[p][k], r.panels[p].viewport_px);
  EXPECT_GT(n[0][0], 500);
  EXPECT_GT(n[0][1], 500);
  EXPECT_GT(n[1][0], 500);
  EXPECT_EQ(n[1][1], 0) << "the cut should remove the dorsal cube";
}

TEST_F(ViewRender, BadDataIsAnErrorAndNoPicture) {
  view::Panel p;
  TriMesh bad = box({0, 0, 0}, {1, 1, 1});
  bad.F(0, 0) = 99;
  p.meshes.push_back(view::bone_item(bad, "mc2"));
  view::Figure fig;
  fig.panels.push_back(p);
  const std::string png = dir / "bad.png";
  test::expect_error([&] { view::render_to_png(fig, {}, png); }, {"mc2"});
  EXPECT_FALSE(std::filesystem::exists(png));
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
}
