// Canvas: what Environment::render() draws on. An abstract surface with the few shapes that
// Gymnasium's classic-control and Box2D renderers draw through pygame, so that an environment
// plugin renders without linking a graphics library: the engine passes its own implementation
// (Cairo), which scales the environment's native frame to the size asked for.
#pragma once

#include <cmath>
#include <cstdint>
#include <span>

namespace rle {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

// A point of the environment's native frame (EnvSpec::frame_width x frame_height), in pixels, as
// pygame addresses a surface: (0, 0) is the centre of the top-left pixel, y grows downwards.
struct Point {
  double x = 0, y = 0;
};

// Gymnasium draws with y upwards and flips the surface at the end: where its point (x, y) ends up
// on a frame `height` pixels high.
inline Point from_y_up(double x, double y, int height) { return {x, height - 1 - y}; }
// The same for the pygame calls that take whole pixels (all of pygame.gfxdraw, and pygame.draw's
// polygon, line and circle; not aalines), which truncate each coordinate as int() does.
inline Point from_y_up_truncated(double x, double y, int height) {
  return from_y_up(std::trunc(x), std::trunc(y), height);
}

// How a shape's edge is drawn. smooth: antialiased (pygame.gfxdraw's aapolygon/aacircle drawn over
// the filled shape, pygame.draw.aalines); hard: a pixel is in or out (pygame.draw.polygon,
// pygame.draw.circle and pygame.draw.line alone).
enum class Edge : std::uint8_t { hard, smooth };

class Canvas {
 public:
  virtual ~Canvas() = default;
  // The whole frame in one colour.
  virtual void fill(Rgb colour) = 0;
  // A filled polygon (three or more vertices, in order, either orientation).
  virtual void polygon(std::span<const Point> vertices, Rgb colour, Edge edge) = 0;
  // A filled disc.
  virtual void circle(Point centre, double radius, Rgb colour, Edge edge) = 0;
  // Lines through `points`, back to the first one when `closed`, `width` pixels wide. A hard
  // line covers its end points, as pygame.draw.line does.
  virtual void path(std::span<const Point> points, bool closed, Rgb colour, Edge edge, double width) = 0;

  void line(Point from, Point to, Rgb colour, Edge edge = Edge::hard, double width = 1) {
    const Point points[] = {from, to};
    path(points, false, colour, edge, width);
  }
};

}  // namespace rle
