// Rendering: the environments' frames against Gymnasium 0.29.1's own (tests/render/reference),
// known pixels of known states, the PNG and GIF files read back, and trajectories that do not
// depend on whether frames are drawn.
#include <doctest/doctest.h>

#include <cmath>
#include <set>
#include <sstream>
#include <tuple>

#include "../support/plugins.hpp"
#include "../support/temp_dir.hpp"
#include "images.hpp"
#include "io/csv.hpp"
#include "render/frame.hpp"
#include "render/gif.hpp"

namespace rle {
std::ostream& operator<<(std::ostream& out, const Rgb& c) {
  return out << "rgb(" << int(c.r) << ", " << int(c.g) << ", " << int(c.b) << ")";
}
}  // namespace rle

using rle::Rgb;
using rle::engine::Frame;
using rle::engine::render_frame;
using rle::test::Gif;
using rle::test::make_env;
using rle::test::read_gif;
using rle::test::read_png;

namespace {

const std::filesystem::path kReference = RLE_TEST_RENDER_REFERENCE_DIR;

// Pixels whose largest channel difference exceeds `threshold`.
int differing(const Frame& a, const Frame& b, int threshold) {
  REQUIRE(a.width == b.width);
  REQUIRE(a.height == b.height);
  int n = 0;
  for (std::size_t i = 0; i < a.rgb.size(); i += 3) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(a.rgb[i + c] - b.rgb[i + c]));
    n += worst > threshold;
  }
  return n;
}

std::vector<double> numbers(const std::string& text) {
  std::istringstream in(text);
  std::vector<double> out;
  for (double v; in >> v;) out.push_back(v);
  return out;
}

// The environment of a reference case, in its state.
std::unique_ptr<rle::Environment> reference_env(const rle::engine::CsvTable& cases, std::size_t row) {
  static const std::map<std::string, std::string> plugins{{"CartPole-v1", "cartpole"},
                                                          {"Acrobot-v1", "acrobot"},
                                                          {"LunarLander-v2", "lunar_lander"},
                                                          {"MountainCar-v0", "mountain_car"},
                                                          {"MountainCarContinuous-v0", "mountain_car_continuous"},
                                                          {"Pendulum-v1", "pendulum"}};
  auto env = make_env(plugins.at(cases.at(row, "env")));
  const std::vector<double> values = numbers(cases.at(row, "values"));
  if (cases.at(row, "kind") == "state") {
    env->reset(0);
    env->set_state(values);
  } else {  // seed and actions, a frame after the reset and after every step as record.py draws them
    env->reset(static_cast<std::uint64_t>(values[0]));
    render_frame(*env);
    for (std::size_t i = 1; i < values.size(); ++i) {
      env->step(static_cast<std::int64_t>(values[i]));
      render_frame(*env);
    }
  }
  return env;
}

constexpr Rgb white{255, 255, 255}, black{0, 0, 0}, pole{202, 152, 101}, cyan{0, 204, 204}, lander{128, 102, 230};

// An environment plugin author's minimal environment, which does not render.
class Plain final : public rle::Environment {
 public:
  explicit Plain(int width) { spec_.id = "Plain-v0", spec_.frame_width = spec_.frame_height = width; }
  const rle::EnvSpec& spec() const override { return spec_; }
  std::span<const float> reset(std::optional<std::uint64_t>) override { return {}; }
  rle::Step step(std::int64_t) override { return {}; }

 private:
  rle::EnvSpec spec_;
};

// Draws one shape of each kind on a 100 x 50 frame: a hard square and a smooth one, a hard disc
// and a smooth one, a hard line and a thick smooth one.
class Shapes final : public rle::Environment {
 public:
  Shapes() { spec_.id = "Shapes-v0", spec_.frame_width = 100, spec_.frame_height = 50; }
  const rle::EnvSpec& spec() const override { return spec_; }
  std::span<const float> reset(std::optional<std::uint64_t>) override { return {}; }
  rle::Step step(std::int64_t) override { return {}; }
  void render(rle::Canvas& canvas) const override {
    canvas.fill(white);
    const rle::Point hard[] = {{2.3, 2.3}, {20.6, 3.1}, {19.8, 20.2}, {3.4, 19.5}};
    const rle::Point smooth[] = {{27.3, 2.3}, {45.6, 3.1}, {44.8, 20.2}, {28.4, 19.5}};
    canvas.polygon(hard, black, rle::Edge::hard);
    canvas.polygon(smooth, black, rle::Edge::smooth);
    canvas.circle({60.3, 11.7}, 8.2, black, rle::Edge::hard);
    canvas.circle({85.3, 11.7}, 8.2, black, rle::Edge::smooth);
    canvas.line({2, 30}, {40, 30}, black);
    canvas.line({50.2, 30.2}, {95.7, 40.6}, black, rle::Edge::smooth, 3);
  }

 private:
  rle::EnvSpec spec_;
};

}  // namespace

TEST_CASE("the canvas: hard edges are black or white, smooth ones blend, at any size") {
  const Shapes shapes;
  for (const auto& size : {std::pair{100, 50}, {250, 125}, {100, 100}}) {
    const int w = size.first, h = size.second;  // named, not bound: lambdas capture them
    CAPTURE(w);
    CAPTURE(h);
    const Frame f = render_frame(shapes, w, h);
    const auto blends = [&](double x0, double y0, double x1, double y1) {  // in native pixels
      int n = 0;
      for (int y = int(y0 * h / 50); y < int(y1 * h / 50); ++y)
        for (int x = int(x0 * w / 100); x < int(x1 * w / 100); ++x) n += f.at(x, y) != white && f.at(x, y) != black;
      return n;
    };
    CHECK(blends(0, 0, 25, 25) == 0);  // the hard square
    CHECK(blends(25, 0, 50, 25) > 10);
    CHECK(blends(50, 0, 72, 25) == 0);  // the hard disc
    CHECK(blends(72, 0, 100, 25) > 10);
    CHECK(blends(0, 25, 45, 35) == 0);  // the hard line
    CHECK(blends(45, 25, 100, 50) > 10);
    // Whole pixels hold the shapes' insides.
    CHECK(f.at(11 * w / 100, 11 * h / 50) == black);
    CHECK(f.at(36 * w / 100, 11 * h / 50) == black);
    CHECK(f.at(60 * w / 100, 12 * h / 50) == black);
    CHECK(f.at(85 * w / 100, 12 * h / 50) == black);
    CHECK(f.at(20 * w / 100, 30 * h / 50) == black);
  }
  // The hard line covers the pixels from its first end to its last, in one row.
  const Frame f = render_frame(shapes);
  for (int x = 0; x < 45; ++x) CHECK(f.at(x, 30) == (x >= 2 && x <= 40 ? black : white));
  CHECK(f.at(20, 29) == white);
  CHECK(f.at(20, 31) == white);
}

TEST_CASE("every reference frame of Gymnasium 0.29.1 is matched but for antialiasing") {
  const rle::engine::CsvTable cases((kReference / "cases.csv").string());
  REQUIRE(cases.size() >= 18);
  for (std::size_t row = 0; row < cases.size(); ++row) {
    const std::string name = cases.at(row, "case");
    CAPTURE(name);
    const Frame expected = read_png(kReference / (name + ".png"));
    const Frame frame = render_frame(*reference_env(cases, row));
    const double pixels = frame.width * frame.height;
    const int any = differing(frame, expected, 0), visible = differing(frame, expected, 64);
    MESSAGE(name << ": " << any << " pixels differ (" << 100 * any / pixels << "%), " << visible
                 << " by more than 64 of 255 (" << 100 * visible / pixels << "%)");
    // Antialiasing differs by a few levels along edges; a shape one pixel off differs visibly.
    CHECK(visible <= 0.0005 * pixels);
    CHECK(any <= 0.015 * pixels);
  }
}

TEST_CASE("a frame is a function of the state, at the size asked for") {
  auto env = make_env("cartpole");
  env->reset(7);
  const Frame a = render_frame(*env), b = render_frame(*env);
  CHECK(a == b);
  CHECK(a.width == 600);
  CHECK(a.height == 400);
  CHECK(a.rgb.size() == 600u * 400 * 3);
  for (const auto& [w, h] : {std::pair{300, 200}, {1200, 800}, {64, 64}}) {
    const Frame f = render_frame(*env, w, h);
    CHECK(f.width == w);
    CHECK(f.height == h);
    CHECK(f.rgb.size() == std::size_t(w) * h * 3);
  }
  for (int t = 0; t < 10; ++t) env->step(1);
  CHECK(render_frame(*env) != a);
  CHECK_THROWS_AS(render_frame(*env, 0, 400), std::invalid_argument);
  CHECK_THROWS_AS(render_frame(*env, 600, 20000), std::invalid_argument);
}

TEST_CASE("CartPole: the cart's centre column follows x, the pole's tip follows theta") {
  auto env = make_env("cartpole");
  env->reset(0);
  for (const double x : {-1.5, 0.0, 1.0}) {
    CAPTURE(x);
    const double theta = 0.3;
    const std::vector<double> state{x, 0, theta, 0};
    env->set_state(state);
    const Frame f = render_frame(*env);
    const int column = static_cast<int>(std::lround(x * 125 + 300));  // scale = 600 / 4.8 pixels per metre
    const int middle = 399 - 100;                                     // the cart's top is at 100 (y up)
    CHECK(f.at(column, middle + 5) == black);
    CHECK(f.at(column - 23, middle + 5) == black);
    CHECK(f.at(column + 23, middle + 5) == black);
    CHECK(f.at(column - 28, middle + 5) != black);
    CHECK(f.at(column + 28, middle + 5) != black);
    // The pole's axis: 125 pixels long from the axle at 100 + 7.5, less half its width.
    const double along = 125 - 5 - 2, axle_y = 107.5;
    const int tip_x = static_cast<int>(std::lround(column + along * std::sin(theta)));
    const int tip_y = static_cast<int>(std::lround(399 - (axle_y + along * std::cos(theta))));
    CHECK(f.at(tip_x, tip_y) == pole);
    const int past_x = static_cast<int>(std::lround(column + (125 + 4) * std::sin(theta)));
    const int past_y = static_cast<int>(std::lround(399 - (axle_y + (125 + 4) * std::cos(theta))));
    CHECK(f.at(past_x, past_y) == white);
    // Twice the size: the same picture, twice as large.
    const Frame big = render_frame(*env, 1200, 800);
    CHECK(big.at(2 * column + 1, 2 * middle + 11) == black);
    CHECK(big.at(2 * tip_x + 1, 2 * tip_y + 1) == pole);
  }
}

TEST_CASE("Acrobot: the first link points along theta1 from the centre") {
  auto env = make_env("acrobot");
  env->reset(0);
  const double scale = 500 / 4.4;
  for (const double theta1 : {0.0, 1.0, -2.0}) {
    CAPTURE(theta1);
    const std::vector<double> state{theta1, 0, 0, 0};
    env->set_state(state);
    const Frame f = render_frame(*env);
    // Down the middle of the link, three quarters of the way to the joint between the links.
    const double r = 0.75 * scale;
    const int x = static_cast<int>(std::lround(250 + r * std::sin(theta1)));
    const int y = static_cast<int>(std::lround(499 - (250 - r * std::cos(theta1))));
    CHECK(f.at(x, y) == cyan);
    CHECK(f.at(250, 249) == Rgb{204, 204, 0});  // the fixed joint
    CHECK(f.at(10, 499 - 363) == black);        // the target line, one link above the centre
  }
}

TEST_CASE("LunarLander: the lander is drawn where its body is") {
  auto env = make_env("lunar_lander");
  env->reset(4);
  for (int t = 0; t < 50; ++t) env->step(t % 5 == 0 ? 1 : 0);  // falling, turning a little
  const std::vector<double> s = env->state();
  const Frame f = render_frame(*env);
  const int x = static_cast<int>(std::lround(s[0] * 30)), y = static_cast<int>(std::lround(399 - s[1] * 30));
  CHECK(f.at(x, y) == lander);
  CHECK(f.at(x, y - 40) == black);  // the sky above it
  CHECK(f.at(x, 399) == white);     // the ground
}

TEST_CASE("LunarLander: engine particles only after the environment was first rendered") {
  // Particles are red to grey: more red than green, unlike anything else drawn.
  const auto particles = [](const Frame& f) {
    int n = 0;
    for (int y = 0; y < f.height; ++y)
      for (int x = 0; x < f.width; ++x) n += f.at(x, y).r > f.at(x, y).g + 40;
    return n;
  };
  auto rendered = make_env("lunar_lander"), unrendered = make_env("lunar_lander");
  rendered->reset(1), unrendered->reset(1);
  render_frame(*rendered);
  for (int t = 0; t < 25; ++t) rendered->step(t < 20 ? 0 : 2), unrendered->step(t < 20 ? 0 : 2);
  CHECK(particles(render_frame(*rendered)) > 20);
  CHECK(particles(render_frame(*unrendered)) == 0);
  rendered->reset(1);  // a reset clears them
  CHECK(particles(render_frame(*rendered)) == 0);
}

TEST_CASE("drawing frames does not change a trajectory") {
  using Config = std::map<std::string, rle::Value>;
  const auto same = [](std::span<const float> a, std::span<const float> b) {
    return std::equal(a.begin(), a.end(), b.begin(), b.end());
  };
  for (const auto& env : std::vector<std::pair<std::string, Config>>{
           {"cartpole", {}}, {"acrobot", {}}, {"lunar_lander", {}}, {"lunar_lander", {{"version", std::int64_t{3}}}}}) {
    const std::string& name = env.first;  // named, not bound: CAPTURE's lambda captures them
    const Config& config = env.second;
    CAPTURE(name);
    CAPTURE(config.size());
    auto drawn = make_env(name, config), plain = make_env(name, config);
    const auto actions = static_cast<std::uint64_t>(drawn->spec().action.n);
    std::uint64_t lcg = 12345;
    const auto next = [&] {
      lcg = lcg * 6364136223846793005ull + 1442695040888963407ull;
      return static_cast<std::int64_t>((lcg >> 33) % actions);
    };
    int steps = 0;
    for (int episode = 0; episode < 3; ++episode) {  // a seeded reset, then two that continue the stream
      const auto seed = episode == 0 ? std::optional<std::uint64_t>(99) : std::nullopt;
      REQUIRE(same(drawn->reset(seed), plain->reset(seed)));
      render_frame(*drawn, 150, 100);
      for (int t = 0; t < 400; ++t, ++steps) {
        const std::int64_t action = next();
        const rle::Step x = drawn->step(action), y = plain->step(action);
        REQUIRE(same(x.observation, y.observation));
        REQUIRE(x.reward == y.reward);
        REQUIRE(x.terminated == y.terminated);
        render_frame(*drawn, 150, 100);
        if (x.terminated) break;
      }
      CHECK(drawn->state() == plain->state());
    }
    MESSAGE(name << ": " << steps << " steps alike");
  }
}

TEST_CASE("an environment that does not render says so, naming it") {
  const Plain no_frame(0), frame_but_no_render(100);
  CHECK_FALSE(rle::engine::renders(no_frame.spec()));
  CHECK_THROWS_WITH_AS(render_frame(no_frame), "Plain-v0 does not render (its spec has no frame size)",
                       rle::EnvironmentError);
  CHECK_THROWS_WITH_AS(render_frame(frame_but_no_render), "Plain-v0 does not render", rle::EnvironmentError);
}

TEST_CASE("a PNG file holds the frame, written through a temporary file") {
  rle::test::TempDir dir;
  auto env = make_env("acrobot");
  env->reset(3);
  const Frame frame = render_frame(*env, 250, 200);
  rle::engine::write_png(frame, dir / "frame.png");
  CHECK(read_png(dir / "frame.png") == frame);
  CHECK_FALSE(std::filesystem::exists(dir / "frame.png.tmp"));
  CHECK_THROWS_AS(rle::engine::write_png(frame, dir / "missing" / "frame.png"), rle::Error);
}

TEST_CASE("a GIF file holds every frame, its size and the frame rate") {
  rle::test::TempDir dir;
  auto env = make_env("cartpole");
  env->reset(5);
  std::vector<Frame> frames;
  {
    rle::engine::GifWriter gif(dir / "episode.gif", 300, 200, 30);
    for (int t = 0; t < 7; ++t) {
      frames.push_back(render_frame(*env, 300, 200));
      gif.add(frames.back());
      env->step(t % 2);
    }
    CHECK(gif.frames() == 7);
    CHECK_THROWS_AS(gif.add(render_frame(*env)), std::invalid_argument);
    CHECK_FALSE(std::filesystem::exists(dir / "episode.gif"));  // written whole, at finish()
    gif.finish();
  }
  const Gif gif = read_gif(dir / "episode.gif");
  CHECK(gif.width == 300);
  CHECK(gif.height == 200);
  REQUIRE(gif.frames.size() == 7);
  for (std::size_t i = 0; i < frames.size(); ++i) CHECK(gif.frames[i] == frames[i]);  // few colours: exact
  // After the first, each image is the rectangle that changed: the cart and pole, a fifth of it.
  CHECK(gif.areas[0] == 300 * 200);
  for (std::size_t i = 1; i < frames.size(); ++i) CHECK(gif.areas[i] < 300 * 200 / 5);
  // 30 frames per second: frame k starts at round(100 k / 30) hundredths of a second.
  CHECK(gif.delays == std::vector<int>{3, 4, 3, 3, 4, 3, 3});
  CHECK_FALSE(std::filesystem::exists(dir / "episode.gif.tmp"));

  SUBCASE("a frame like the one before stores one pixel") {
    rle::engine::GifWriter still(dir / "still.gif", 300, 200, 10);
    still.add(frames[0]);
    still.add(frames[0]);
    still.finish();
    const Gif read = read_gif(dir / "still.gif");
    REQUIRE(read.frames.size() == 2);
    CHECK(read.frames[1] == frames[0]);
    CHECK(read.areas[1] == 1);
  }
  SUBCASE("a writer not finished writes nothing") {
    {
      rle::engine::GifWriter unfinished(dir / "unfinished.gif", 300, 200, 50);
      unfinished.add(frames[0]);
    }
    CHECK_FALSE(std::filesystem::exists(dir / "unfinished.gif"));
  }
  SUBCASE("more than 256 colours: the 256 most frequent, the rest the nearest of them") {
    auto lunar = make_env("lunar_lander");
    lunar->reset(2);
    const Frame frame = render_frame(*lunar);
    std::set<std::tuple<int, int, int>> colours;
    for (int y = 0; y < frame.height; ++y)
      for (int x = 0; x < frame.width; ++x) colours.insert({frame.at(x, y).r, frame.at(x, y).g, frame.at(x, y).b});
    REQUIRE(colours.size() > 256);
    rle::engine::GifWriter many(dir / "lunar.gif", frame.width, frame.height, 10);
    many.add(frame);
    many.finish();
    const Gif read = read_gif(dir / "lunar.gif");
    REQUIRE(read.frames.size() == 1);
    CHECK(read.delays == std::vector<int>{10});
    const int pixels = frame.width * frame.height;
    MESSAGE(colours.size() << " colours: " << differing(read.frames[0], frame, 0) << " pixels changed, "
                           << differing(read.frames[0], frame, 8) << " by more than 8");
    CHECK(differing(read.frames[0], frame, 0) < pixels / 500);
    CHECK(differing(read.frames[0], frame, 8) < pixels / 5000);
  }
  CHECK_THROWS_AS(rle::engine::GifWriter(dir / "x.gif", 300, 200, 51), std::invalid_argument);
  CHECK_THROWS_AS(rle::engine::GifWriter(dir / "x.gif", 0, 200, 10), std::invalid_argument);
}
