#include "reports/render.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include "common/error.h"
#include "reports/render_plugin.h"

namespace grain {
namespace {

bool White(const std::array<uint8_t, 3>& p) { return p[0] == 255 && p[1] == 255 && p[2] == 255; }

RenderOptions NoContainer() {
  RenderOptions options;  // 800 x 600, box (-0.05, -0.05, 0) .. (0.15, 0.30, 0.35)
  options.container = Eigen::Vector3d::Zero();
  options.radius = 0.004;
  return options;
}

// By hand, for a particle at (0.05, 0.10, 0.10):
//   front (right = y, up = z): y spans 0.35 m, z 0.35 m; 800 / 0.35 and 600 / 0.35 px/m give
//   1714.29 px/m; the window is 0.4667 m wide about y = 0.125, so column (0.10 + 0.10833) *
//   1714.29 = 357.1, row (0.35 - 0.10) * 1714.29 = 428.6.
//   top (right = y, up = x): y 0.35 m, x 0.2 m; min(800 / 0.35, 600 / 0.2) = 2285.71 px/m;
//   column (0.10 + 0.05) * 2285.71 = 342.9; the window is 0.2625 m tall about x = 0.05,
//   row (0.18125 - 0.05) * 2285.71 = 300.0.
TEST(RenderTest, ASingleParticleAppearsAtTheExpectedPixelInBothViews) {
  Positionsd one(1, 3);
  one << 0.05, 0.10, 0.10;
  const RenderOptions options = NoContainer();
  const Eigen::Vector2d front = ProjectToPixel(one.row(0).transpose(), View::kFront, options);
  const Eigen::Vector2d top = ProjectToPixel(one.row(0).transpose(), View::kTop, options);
  EXPECT_NEAR(front.x(), 357.1, 0.1);
  EXPECT_NEAR(front.y(), 428.6, 0.1);
  EXPECT_NEAR(top.x(), 342.9, 0.1);
  EXPECT_NEAR(top.y(), 300.0, 0.1);
  for (const auto& [view, at] : {std::pair{View::kFront, front}, std::pair{View::kTop, top}}) {
    const Image image = Render({{&one, {0.9f, 0.3f, 0.1f}}}, view, options);
    ASSERT_EQ(image.width, 800);
    const auto centre = image.At(static_cast<int>(at.x()), static_cast<int>(at.y()));
    EXPECT_FALSE(White(centre)) << "no particle at its pixel";
    EXPECT_GT(centre[0], centre[2]) << "not the particle's colour";
    // Everything farther than the sphere's radius (4 mm: 7 px front, 9 px top) is background.
    int coloured = 0;
    double sum_x = 0, sum_y = 0;
    for (int row = 0; row < image.height; ++row) {
      for (int column = 0; column < image.width; ++column) {
        if (White(image.At(column, row))) continue;
        ++coloured;
        sum_x += column + 0.5;
        sum_y += row + 0.5;
        EXPECT_LT(std::hypot(column + 0.5 - at.x(), row + 0.5 - at.y()), 11) << column << "," << row;
      }
    }
    ASSERT_GT(coloured, 20);
    EXPECT_NEAR(sum_x / coloured, at.x(), 1.0);
    EXPECT_NEAR(sum_y / coloured, at.y(), 1.0);
  }
}

TEST(RenderTest, FrontAndTopDifferAsTheirAxesSay) {
  // Two particles at the same y and z but different x: one disc in front (x is depth),
  // two in the top view (x is up).
  Positionsd two(2, 3);
  two << 0.0, 0.10, 0.10, 0.10, 0.10, 0.10;
  const RenderOptions options = NoContainer();
  const auto discs = [&](View view) {
    const Image image = Render({{&two, {0.2f, 0.4f, 0.9f}}}, view, options);
    int count = 0;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector2d at = ProjectToPixel(two.row(k).transpose(), view, options);
      count += !White(image.At(static_cast<int>(at.x()), static_cast<int>(at.y())));
    }
    return std::pair{image, count};
  };
  const auto [front, in_front] = discs(View::kFront);
  const auto [top, in_top] = discs(View::kTop);
  EXPECT_EQ(in_front, 2);  // both project to the same pixel
  EXPECT_EQ(ProjectToPixel(two.row(0).transpose(), View::kFront, options),
            ProjectToPixel(two.row(1).transpose(), View::kFront, options));
  EXPECT_EQ(in_top, 2);
  EXPECT_GT((ProjectToPixel(two.row(0).transpose(), View::kTop, options) -
             ProjectToPixel(two.row(1).transpose(), View::kTop, options))
                .norm(),
            200);
  EXPECT_NE(front.rgb, top.rgb);
}

TEST(RenderTest, TheNearerSphereHidesTheFartherWhereTheyOverlap) {
  // Front view: x is depth, smaller x is nearer. Red at x = 0 in front of blue at x = 0.05.
  Positionsd red(1, 3), blue(1, 3);
  red << 0.0, 0.10, 0.10;
  blue << 0.05, 0.10, 0.10;
  const RenderOptions options = NoContainer();
  const Eigen::Vector2d at = ProjectToPixel(red.row(0).transpose(), View::kFront, options);
  for (bool red_first : {true, false}) {
    const std::vector<Cloud> clouds = red_first ? std::vector<Cloud>{{&red, {1, 0, 0}}, {&blue, {0, 0, 1}}}
                                                : std::vector<Cloud>{{&blue, {0, 0, 1}}, {&red, {1, 0, 0}}};
    const auto pixel = Render(clouds, View::kFront, options).At(static_cast<int>(at.x()), static_cast<int>(at.y()));
    EXPECT_GT(pixel[0], pixel[2]) << "drawn " << (red_first ? "red first" : "blue first");
  }
}

TEST(RenderTest, IntersectingSpheresMeetAtTheirSurfacesNotAtTheirCentresDepths) {
  // Front view, radius 10 mm. Red's centre is nearer (x = 0) than blue's (x = 3 mm), but at
  // blue's centre pixel, 9.5 mm off red's centre, red's surface is at x = -sqrt(10^2 - 9.5^2)
  // = -3.1 mm while blue's is at 3 - 10 = -7 mm: blue is in front there. Flat discs at the
  // centres' depths would show red.
  Positionsd red(1, 3), blue(1, 3);
  red << 0.0, 0.10, 0.10;
  blue << 0.003, 0.1095, 0.10;
  RenderOptions options = NoContainer();
  options.radius = 0.010;
  const Eigen::Vector2d at = ProjectToPixel(blue.row(0).transpose(), View::kFront, options);
  const Eigen::Vector2d red_at = ProjectToPixel(red.row(0).transpose(), View::kFront, options);
  ASSERT_LT((at - red_at).norm(), 0.010 * 1714.29 - 0.5);  // inside red's disc
  const auto pixel = Render({{&red, {1, 0, 0}}, {&blue, {0, 0, 1}}}, View::kFront, options)
                         .At(static_cast<int>(at.x()), static_cast<int>(at.y()));
  EXPECT_GT(pixel[2], pixel[0]) << "red drawn over blue's nearer surface";
}

TEST(RenderTest, AnOverlayShowsBothCloudsInTheirColoursAndSideBySideKeepsEach) {
  Positionsd predicted(1, 3), target(1, 3);
  predicted << 0.05, 0.05, 0.05;
  target << 0.05, 0.20, 0.05;
  const RenderOptions options = NoContainer();
  const Image overlay = RenderOverlay(predicted, target, View::kFront, options);
  const Eigen::Vector2d p = ProjectToPixel(predicted.row(0).transpose(), View::kFront, options);
  const Eigen::Vector2d t = ProjectToPixel(target.row(0).transpose(), View::kFront, options);
  const auto at_p = overlay.At(static_cast<int>(p.x()), static_cast<int>(p.y()));
  const auto at_t = overlay.At(static_cast<int>(t.x()), static_cast<int>(t.y()));
  EXPECT_GT(at_p[0], at_p[2]);  // the prediction's orange
  EXPECT_GT(at_t[2], at_t[0]);  // the target's blue
  const Image left = Render({{&predicted, kPredictedColor}}, View::kFront, options);
  const Image right = Render({{&target, kTargetColor}}, View::kFront, options);
  const Image both = SideBySide(left, right);
  EXPECT_EQ(both.width, 2 * 800 + 4);
  EXPECT_EQ(both.At(static_cast<int>(p.x()), static_cast<int>(p.y())),
            left.At(static_cast<int>(p.x()), static_cast<int>(p.y())));
  EXPECT_EQ(both.At(804 + static_cast<int>(t.x()), static_cast<int>(t.y())),
            right.At(static_cast<int>(t.x()), static_cast<int>(t.y())));
}

TEST(RenderTest, AVideoOfATrajectoryIsAnMp4File) {
  Trajectory trajectory;
  trajectory.particle_type = {0, 1};
  for (int t = 0; t < 12; ++t) {
    Positionsf p(2, 3);
    p << 0.05f, 0.05f + 0.01f * t, 0.1f, 0.05f, 0.15f, 0.2f;
    trajectory.position.push_back(p);
    trajectory.cup_pose.push_back({0, 0});
  }
  RenderOptions options = NoContainer();
  options.width = 320, options.height = 240;
  const std::string path = ::testing::TempDir() + "/grain_render_test.mp4";
  WriteVideo(path, trajectory, View::kFront, options, 10, 1);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(bytes.size(), 1000u);
  EXPECT_EQ(bytes.substr(4, 4), "ftyp");  // an ISO media (MP4) file
  // It reads back with every frame it was given (the check WriteVideo makes).
  EXPECT_EQ(RenderPlugin().count_video_frames(path), 12);
  std::remove(path.c_str());
}

// Where writes fail part way (a full disk; here the file size limit), OpenCV's writer says
// nothing: the video is refused, and removed, since it does not read back whole. The write
// runs in this test binary started again under `ulimit -f` (a fork of this process, whose
// renderer has threads, could block on a lock one of them held).
TEST(RenderTest, AVideoWhoseWritesFailPartWayIsRefusedAndRemoved) {
  const std::string cut = ::testing::TempDir() + "/grain_render_cut.mp4";
  if (std::getenv("GRAIN_RENDER_TEST_CUT") != nullptr) {  // the process started below
    Trajectory trajectory;
    trajectory.particle_type = {0, 1};
    for (int t = 0; t < 40; ++t) {
      Positionsf p(2, 3);
      p << 0.05f, 0.05f + 0.003f * t, 0.1f, 0.05f, 0.15f, 0.2f;
      trajectory.position.push_back(p);
      trajectory.cup_pose.push_back({0, 0});
    }
    RenderOptions options = NoContainer();
    options.width = 320, options.height = 240;
    try {
      WriteVideo(cut, trajectory, View::kFront, options, 10, 1);
      FAIL() << "a video cut short by the file size limit was taken as written";
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find("not written whole"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(cut));
    return;
  }
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  const std::string command = "trap '' XFSZ; ulimit -f 4; GRAIN_RENDER_TEST_CUT=1 '" + self +
                              "' --gtest_filter=RenderTest.AVideoWhoseWritesFailPartWayIsRefusedAndRemoved >" +
                              ::testing::TempDir() + "/grain_render_cut.log 2>&1";
  const int status = std::system(command.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status << ": " << [&] {
    std::ifstream in(::testing::TempDir() + "/grain_render_cut.log");
    return std::string((std::istreambuf_iterator<char>(in)), {});
  }();
}

}  // namespace
}  // namespace grain
