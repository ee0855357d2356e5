// LunarLander-v2 (discrete), a port of Gymnasium 0.29.1's lunar_lander.py onto Debian's Box2D
// 2.4.1. Gymnasium runs Box2D 2.3, so trajectories agree closely but not bit for bit (see
// docs/components.md); the random draws (terrain, initial force, per-step dispersion) are Gymnasium's exactly.
// Built with RLE_BOX2D_23 against Box2D 2.3's sources (tools/box2d23), the same file is the plugin
// lunar_lander_box2d23, Gymnasium's physics, which docs/reproduction.md uses to measure the
// difference the physics makes.
#ifdef RLE_BOX2D_23
#include <Box2D/Box2D.h>
#define RLE_LUNAR_LANDER "lunar_lander_box2d23"
#define RLE_LUNAR_LANDER_PHYSICS "Box2D 2.3"
#else
#include <box2d/box2d.h>
#define RLE_LUNAR_LANDER "lunar_lander"
#define RLE_LUNAR_LANDER_PHYSICS "Box2D 2.4.1"
#endif

#include <array>
#include <cmath>
#include <deque>
#include <memory>

#include "rle/environment.hpp"

namespace {

constexpr double FPS = 50, SCALE = 30.0;
constexpr double MAIN_ENGINE_POWER = 13.0, SIDE_ENGINE_POWER = 0.6;
constexpr double INITIAL_RANDOM = 1000.0;  // the initial force on the lander
constexpr double LEG_AWAY = 20, LEG_DOWN = 18, LEG_W = 2, LEG_H = 8, LEG_SPRING_TORQUE = 40;
constexpr double SIDE_ENGINE_HEIGHT = 14.0, SIDE_ENGINE_AWAY = 12.0, MAIN_ENGINE_Y_LOCATION = 4;
constexpr double VIEWPORT_W = 600, VIEWPORT_H = 400;
constexpr double W = VIEWPORT_W / SCALE, H = VIEWPORT_H / SCALE;
constexpr int CHUNKS = 11;
constexpr std::array<std::array<double, 2>, 6> LANDER_POLY{
    {{-14, +17}, {-17, 0}, {-17, -10}, {+17, -10}, {+17, 0}, {+14, +17}}};

b2Vec2 vec(double x, double y) { return {static_cast<float>(x), static_cast<float>(y)}; }

// Box2D 2.4 renamed the two-sided edge's setter.
void set_edge(b2EdgeShape& edge, b2Vec2 a, b2Vec2 b) {
#ifdef RLE_BOX2D_23
  edge.Set(a, b);
#else
  edge.SetTwoSided(a, b);
#endif
}

// A point of the world in the frame: Gymnasium draws metres times SCALE with y upwards, then flips;
// pygame.draw.aalines keeps fractions of a pixel, its other calls here take whole pixels.
rle::Point exact_pixel(double x, double y) {
  return rle::from_y_up(x * SCALE, y * SCALE, static_cast<int>(VIEWPORT_H));
}
rle::Point pixel(double x, double y) {
  return rle::from_y_up_truncated(x * SCALE, y * SCALE, static_cast<int>(VIEWPORT_H));
}

// Gymnasium's engine particles: Box2D bodies that fly off the engines, fade and vanish, made only
// when the environment renders ("a decoration, with no impact on the physics"). They collide with
// the terrain alone (category 0x100, mask 0x001), so they live in a world of their own holding a
// copy of the terrain, and the lander's world stays the same whether or not frames are drawn.
class Particles {
 public:
  explicit Particles(std::unique_ptr<b2World> terrain) : world_(std::move(terrain)) {}

  // Gymnasium's _create_particle() and the impulse it gives the particle.
  void emit(double mass, double x, double y, double ttl, double impulse_x, double impulse_y) {
    b2BodyDef def;
    def.type = b2_dynamicBody;
    def.position = vec(x, y);
    def.angle = 0.0f;
    b2Body* body = world_->CreateBody(&def);
    b2CircleShape shape;
    shape.m_radius = static_cast<float>(2 / SCALE);
    b2FixtureDef fixture;
    fixture.shape = &shape;
    fixture.density = static_cast<float>(mass);
    fixture.friction = 0.1f;
    fixture.filter.categoryBits = 0x0100;
    fixture.filter.maskBits = 0x001;
    fixture.restitution = 0.3f;
    body->CreateFixture(&fixture);
    body->ApplyLinearImpulse(vec(impulse_x, impulse_y), vec(x, y), true);
    live_.push_back({body, ttl});
  }

  // One step of their world, then what Gymnasium's render() does to them before drawing: every
  // ttl drops by 0.15 and the expired ones at the front go. Gymnasium does this per render() call;
  // here per step, the same when a frame is drawn after every step, as a video recorder does.
  void step() {
    world_->Step(static_cast<float>(1.0 / FPS), 6 * 30, 2 * 30);
    for (Particle& p : live_) p.ttl -= 0.15;
    while (!live_.empty() && live_.front().ttl < 0) {
      world_->DestroyBody(live_.front().body);
      live_.pop_front();
    }
  }

  // Drawn as pygame.draw.circle draws them; returns how many.
  int draw(rle::Canvas& canvas) const {
    const auto shade = [](double v) { return static_cast<std::uint8_t>(std::max(0.2, v) * 255); };
    for (const Particle& p : live_) {
      const b2Vec2 c = p.body->GetPosition();
      // pygame.draw.circle's disc of radius r spans the 2r pixels from its whole centre less r.
      const rle::Point whole = pixel(c.x, c.y), centre{whole.x - 0.5, whole.y + 0.5};
      canvas.circle(centre, std::trunc(p.body->GetFixtureList()->GetShape()->m_radius * SCALE),
                    {shade(0.15 + p.ttl), shade(0.5 * p.ttl), shade(0.5 * p.ttl)}, rle::Edge::hard);
    }
    return static_cast<int>(live_.size());
  }

 private:
  struct Particle {
    b2Body* body;
    double ttl;
  };
  std::unique_ptr<b2World> world_;
  std::deque<Particle> live_;  // oldest first
};

class LunarLander final : public rle::Environment {
 public:
  static rle::Keys keys() {
    return {
        rle::Key("version", std::int64_t{2},
                 "2: one Box2D world for all episodes (LunarLander-v2); 3: a new world per reset (v3)")
            .min(2)
            .max(3),
        rle::Key("gravity", -10.0, "gravitational acceleration (Gymnasium allows -12 < gravity < 0)")
            .greater_than(-12)
            .max(-1e-9),
    };
  }

  explicit LunarLander(const rle::ConfigView& config)
      : rebuild_world_(config.get_int("version") == 3), gravity_(config.get_double("gravity")) {
    constexpr float pi = static_cast<float>(M_PI);
    spec_ = {.id = "LunarLander-v2",
             .observation = {.shape = {8},
                             .low = {-1.5f, -1.5f, -5, -5, -pi, -5, -0.0f, -0.0f},
                             .high = {1.5f, 1.5f, 5, 5, pi, 5, 1, 1}},
             .action = {.n = 4},
             .reward_threshold = 200.0,
             .max_episode_steps = 1000,
             .frame_width = static_cast<int>(VIEWPORT_W),
             .frame_height = static_cast<int>(VIEWPORT_H),
             .observations_may_leave_box = true};  // positions and speeds while it flies off, as Gymnasium's
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    rle::reseed(rng_, seed);
    particles_.reset();  // as Gymnasium's _destroy()
    if (!world_ || rebuild_world_) {
      world_.reset();  // v3 (or the first reset): a fresh world
      world_ = std::make_unique<b2World>(vec(0, gravity_));
    } else {
      world_->SetContactListener(nullptr);  // as Gymnasium's _destroy(): no callbacks while destroying
      for (b2Body* body : {moon_, lander_, legs_[0], legs_[1]}) world_->DestroyBody(body);
    }
    world_->SetContactListener(&contacts_);
    contacts_.env = this;
    game_over_ = false;
    prev_shaping_.reset();

    // Terrain: 11 chunks; the helipad's five heights are set after drawing all twelve.
    std::array<double, CHUNKS + 1> height;
    for (double& h : height) h = rng_->uniform(0, H / 2);
    helipad_y_ = H / 4;
    for (int i = CHUNKS / 2 - 2; i <= CHUNKS / 2 + 2; ++i) height[i] = helipad_y_;
    for (int i = 0; i < CHUNKS; ++i) {
      terrain_[i][0] = W / (CHUNKS - 1) * i;
      terrain_[i][1] = 0.33 * (height[i == 0 ? CHUNKS : i - 1] + height[i] + height[i + 1]);  // h[-1] is h[11]
    }
    moon_ = create_moon(*world_);

    const double initial_x = VIEWPORT_W / SCALE / 2, initial_y = VIEWPORT_H / SCALE;
    b2BodyDef lander_def;
    lander_def.type = b2_dynamicBody;
    lander_def.position = vec(initial_x, initial_y);
    lander_def.angle = 0.0f;
    lander_ = world_->CreateBody(&lander_def);
    std::array<b2Vec2, LANDER_POLY.size()> vertices;
    for (std::size_t i = 0; i < vertices.size(); ++i)
      vertices[i] = vec(LANDER_POLY[i][0] / SCALE, LANDER_POLY[i][1] / SCALE);
    b2PolygonShape lander_shape;
    lander_shape.Set(vertices.data(), static_cast<int32>(vertices.size()));
    b2FixtureDef lander_fixture;
    lander_fixture.shape = &lander_shape;
    lander_fixture.density = 5.0f;
    lander_fixture.friction = 0.1f;
    lander_fixture.filter.categoryBits = 0x0010;
    lander_fixture.filter.maskBits = 0x001;
    lander_fixture.restitution = 0.0f;
    lander_->CreateFixture(&lander_fixture);
    const double fx = rng_->uniform(-INITIAL_RANDOM, INITIAL_RANDOM);
    const double fy = rng_->uniform(-INITIAL_RANDOM, INITIAL_RANDOM);
    lander_->ApplyForceToCenter(vec(fx, fy), true);

    for (int k = 0; k < 2; ++k) {
      const int i = k == 0 ? -1 : +1;
      b2BodyDef leg_def;
      leg_def.type = b2_dynamicBody;
      leg_def.position = vec(VIEWPORT_W / SCALE / 2 - i * LEG_AWAY / SCALE, initial_y);
      leg_def.angle = static_cast<float>(i * 0.05);
      legs_[k] = world_->CreateBody(&leg_def);
      b2PolygonShape leg_shape;
      leg_shape.SetAsBox(static_cast<float>(LEG_W / SCALE), static_cast<float>(LEG_H / SCALE));
      b2FixtureDef leg_fixture;
      leg_fixture.shape = &leg_shape;
      leg_fixture.density = 1.0f;
      leg_fixture.restitution = 0.0f;
      leg_fixture.filter.categoryBits = 0x0020;
      leg_fixture.filter.maskBits = 0x001;
      legs_[k]->CreateFixture(&leg_fixture);
      ground_contact_[k] = false;

      b2RevoluteJointDef joint;
      joint.bodyA = lander_;
      joint.bodyB = legs_[k];
      joint.localAnchorA = vec(0, 0);
      joint.localAnchorB = vec(i * LEG_AWAY / SCALE, LEG_DOWN / SCALE);
      joint.referenceAngle = legs_[k]->GetAngle() - lander_->GetAngle();  // pybox2d does this implicitly
      joint.enableMotor = true;
      joint.enableLimit = true;
      joint.maxMotorTorque = static_cast<float>(LEG_SPRING_TORQUE);
      joint.motorSpeed = static_cast<float>(+0.3 * i);
      joint.lowerAngle = static_cast<float>(i == -1 ? +0.9 - 0.5 : -0.9);
      joint.upperAngle = static_cast<float>(i == -1 ? +0.9 : -0.9 + 0.5);
      world_->CreateJoint(&joint);
    }
    // Gymnasium's reset returns the observation of one step of "do nothing".
    return step(0).observation;
  }

  rle::Step step(std::int64_t action) override {
    if (action < 0 || action > 3)
      throw rle::EnvironmentError("LunarLander-v2: action " + std::to_string(action) + " is not in Discrete(4)");
    if (!lander_) throw rle::EnvironmentError("LunarLander-v2: step() before reset()");
    const double angle = lander_->GetAngle();
    const double tip[2] = {std::sin(angle), std::cos(angle)};
    const double side[2] = {-tip[1], tip[0]};
    double dispersion[2];
    for (double& d : dispersion) d = rng_->uniform(-1.0, +1.0) / SCALE;

    double m_power = 0.0;
    if (action == 2) {  // main engine
      m_power = 1.0;
      const double ox = tip[0] * (MAIN_ENGINE_Y_LOCATION / SCALE + 2 * dispersion[0]) + side[0] * dispersion[1];
      const double oy = -tip[1] * (MAIN_ENGINE_Y_LOCATION / SCALE + 2 * dispersion[0]) - side[1] * dispersion[1];
      const b2Vec2 pos = lander_->GetPosition();
      if (rendering_)
        particles().emit(3.5, pos.x + ox, pos.y + oy, m_power, ox * MAIN_ENGINE_POWER * m_power,
                         oy * MAIN_ENGINE_POWER * m_power);
      lander_->ApplyLinearImpulse(vec(-ox * MAIN_ENGINE_POWER * m_power, -oy * MAIN_ENGINE_POWER * m_power),
                                  vec(pos.x + ox, pos.y + oy), true);
    }
    double s_power = 0.0;
    if (action == 1 || action == 3) {  // orientation engines
      const double direction = static_cast<double>(action - 2);
      s_power = 1.0;
      const double ox = tip[0] * dispersion[0] + side[0] * (3 * dispersion[1] + direction * SIDE_ENGINE_AWAY / SCALE);
      const double oy = -tip[1] * dispersion[0] - side[1] * (3 * dispersion[1] + direction * SIDE_ENGINE_AWAY / SCALE);
      const b2Vec2 pos = lander_->GetPosition();
      // Gymnasium's 17 (not SIDE_ENGINE_HEIGHT) makes the thrust point depend on the orientation.
      if (rendering_)
        particles().emit(0.7, pos.x + ox - tip[0] * 17 / SCALE, pos.y + oy + tip[1] * SIDE_ENGINE_HEIGHT / SCALE,
                         s_power, ox * SIDE_ENGINE_POWER * s_power, oy * SIDE_ENGINE_POWER * s_power);
      lander_->ApplyLinearImpulse(
          vec(-ox * SIDE_ENGINE_POWER * s_power, -oy * SIDE_ENGINE_POWER * s_power),
          vec(pos.x + ox - tip[0] * 17 / SCALE, pos.y + oy + tip[1] * SIDE_ENGINE_HEIGHT / SCALE), true);
    }
    world_->Step(static_cast<float>(1.0 / FPS), 6 * 30, 2 * 30);
    if (particles_) particles_->step();

    const b2Vec2 pos = lander_->GetPosition(), vel = lander_->GetLinearVelocity();
    const std::array<double, 8> state = {
        (pos.x - VIEWPORT_W / SCALE / 2) / (VIEWPORT_W / SCALE / 2),
        (pos.y - (helipad_y_ + LEG_DOWN / SCALE)) / (VIEWPORT_H / SCALE / 2),
        vel.x * (VIEWPORT_W / SCALE / 2) / FPS,
        vel.y * (VIEWPORT_H / SCALE / 2) / FPS,
        lander_->GetAngle(),
        20.0 * lander_->GetAngularVelocity() / FPS,
        ground_contact_[0] ? 1.0 : 0.0,
        ground_contact_[1] ? 1.0 : 0.0,
    };
    const double shaping = -100 * std::sqrt(state[0] * state[0] + state[1] * state[1]) -
                           100 * std::sqrt(state[2] * state[2] + state[3] * state[3]) - 100 * std::abs(state[4]) +
                           10 * state[6] + 10 * state[7];
    double reward = prev_shaping_ ? shaping - *prev_shaping_ : 0;
    prev_shaping_ = shaping;
    reward -= m_power * 0.30;  // fuel
    reward -= s_power * 0.03;

    // Gymnasium's order: a crash or leaving the screen, then coming to rest, which overrides it.
    const bool crashed = game_over_ || std::abs(state[0]) >= 1.0, at_rest = !lander_->IsAwake();
    if (crashed) reward = -100;
    if (at_rest) reward = +100;
    const bool terminated = crashed || at_rest;
    for (std::size_t i = 0; i < state.size(); ++i) obs_[i] = static_cast<float>(state[i]);
    return {obs_, reward, terminated};
  }

  // Raw Box2D values, for parity tests: lander x, y, angle, vx, vy, omega, leg angles, awake, game over.
  std::vector<double> state() const override {
    if (!lander_) return {};
    const b2Vec2 p = lander_->GetPosition(), v = lander_->GetLinearVelocity();
    return {p.x,
            p.y,
            lander_->GetAngle(),
            v.x,
            v.y,
            lander_->GetAngularVelocity(),
            legs_[0]->GetAngle(),
            legs_[1]->GetAngle(),
            lander_->IsAwake() ? 1.0 : 0.0,
            game_over_ ? 1.0 : 0.0};
  }

  // Gymnasium's render(): the sky above the terrain, the particles, the lander and its legs, and the
  // helipad's flags, which Gymnasium draws again after each body it draws (their antialiased edges
  // darken with each pass).
  void render(rle::Canvas& canvas) const override {
    if (!lander_) throw rle::EnvironmentError("LunarLander-v2: render() before reset()");
    rendering_ = true;
    canvas.fill({255, 255, 255});
    for (int i = 0; i < CHUNKS - 1; ++i) {
      const auto [x1, y1] = terrain_[i];
      const auto [x2, y2] = terrain_[i + 1];
      const rle::Point sky[] = {pixel(x1, y1), pixel(x2, y2), pixel(x2, H), pixel(x1, H)};
      canvas.polygon(sky, {0, 0, 0}, rle::Edge::smooth);
    }
    int drawn = particles_ ? particles_->draw(canvas) : 0;
    for (const b2Body* body : {lander_, legs_[0], legs_[1]}) {
      for (const b2Fixture* f = body->GetFixtureList(); f; f = f->GetNext(), ++drawn) {
        const auto& shape = *static_cast<const b2PolygonShape*>(f->GetShape());
        std::vector<rle::Point> polygon, outline;
        for (int k = 0; k < shape.m_count; ++k) {
          const b2Vec2 v = body->GetWorldPoint(shape.m_vertices[k]);
          polygon.push_back(pixel(v.x, v.y));
          outline.push_back(exact_pixel(v.x, v.y));
        }
        canvas.polygon(polygon, {128, 102, 230}, rle::Edge::smooth);
        canvas.path(outline, true, {77, 77, 128}, rle::Edge::smooth, 1);
      }
    }
    for (int pass = 0; pass < drawn; ++pass) draw_flags(canvas);
  }

 private:
  void draw_flags(rle::Canvas& canvas) const {
    const auto at = [](double x, double y) { return rle::from_y_up_truncated(x, y, static_cast<int>(VIEWPORT_H)); };
    for (const double x : {terrain_[CHUNKS / 2 - 1][0], terrain_[CHUNKS / 2 + 1][0]}) {  // helipad_x1, x2
      const double px = x * SCALE, flagy1 = helipad_y_ * SCALE, flagy2 = flagy1 + 50;
      canvas.line(at(px, flagy1), at(px, flagy2), {255, 255, 255});
      const rle::Point flag[] = {at(px, flagy2), at(px, flagy2 - 10), at(px + 25, flagy2 - 5)};
      canvas.polygon(flag, {204, 204, 0}, rle::Edge::smooth);
    }
  }

  // The terrain as a static body of `world`: the bottom edge, then one edge per chunk.
  b2Body* create_moon(b2World& world) const {
    b2BodyDef moon_def;
    b2Body* moon = world.CreateBody(&moon_def);
    b2EdgeShape bottom;
    set_edge(bottom, vec(0, 0), vec(W, 0));
    b2FixtureDef bottom_fixture;  // default friction 0.2, as pybox2d's shapes= argument
    bottom_fixture.shape = &bottom;
    moon->CreateFixture(&bottom_fixture);
    for (int i = 0; i < CHUNKS - 1; ++i) {
      b2EdgeShape edge;
      set_edge(edge, vec(terrain_[i][0], terrain_[i][1]), vec(terrain_[i + 1][0], terrain_[i + 1][1]));
      b2FixtureDef fixture;
      fixture.shape = &edge;
      fixture.density = 0;
      fixture.friction = 0.1f;
      moon->CreateFixture(&fixture);
    }
    return moon;
  }

  // This episode's particles, in a world made at the first emission: the gravity and a copy of
  // the terrain.
  Particles& particles() {
    if (!particles_) {
      auto world = std::make_unique<b2World>(vec(0, gravity_));
      create_moon(*world);
      particles_.emplace(std::move(world));
    }
    return *particles_;
  }

  // Gymnasium's ContactDetector: the lander body touching anything ends the game; legs report contact.
  struct Contacts final : b2ContactListener {
    LunarLander* env = nullptr;
    void BeginContact(b2Contact* contact) override { update(contact, true); }
    void EndContact(b2Contact* contact) override { update(contact, false); }
    void update(b2Contact* contact, bool begin) {
      const b2Body* a = contact->GetFixtureA()->GetBody();
      const b2Body* b = contact->GetFixtureB()->GetBody();
      if (begin && (a == env->lander_ || b == env->lander_)) env->game_over_ = true;
      for (int i = 0; i < 2; ++i)
        if (a == env->legs_[i] || b == env->legs_[i]) env->ground_contact_[i] = begin;
    }
  };

  bool rebuild_world_;
  double gravity_;
  rle::EnvSpec spec_;
  std::optional<rle::Generator> rng_;
  std::unique_ptr<b2World> world_;
  Contacts contacts_;
  b2Body* moon_ = nullptr;
  b2Body* lander_ = nullptr;
  std::array<b2Body*, 2> legs_{};
  std::array<bool, 2> ground_contact_{};
  bool game_over_ = false;
  double helipad_y_ = 0;
  std::array<std::array<double, 2>, CHUNKS> terrain_{};  // the chunks' (x, smoothed y), in metres
  std::optional<Particles> particles_;
  // Set by the first render(): from then on, steps make particles (Gymnasium makes them only
  // when it renders).
  mutable bool rendering_ = false;
  std::optional<double> prev_shaping_;
  std::array<float, 8> obs_{};
};

}  // namespace

RLE_PLUGIN(RLE_LUNAR_LANDER, "1.2.0",
           rle::environment<LunarLander>(
               RLE_LUNAR_LANDER, "1.2.0",
               "LunarLander-v2, discrete: land on the pad (Gymnasium on " RLE_LUNAR_LANDER_PHYSICS ")"))
