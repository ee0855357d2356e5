#include "render/frame.hpp"

#include <cairo.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "errors.hpp"
#include "io/files.hpp"
#include "render/cairo_image.hpp"

namespace rle::engine {
namespace {

// The Canvas on a Cairo context whose user space is the environment's native frame.
class CairoCanvas final : public Canvas {
 public:
  explicit CairoCanvas(cairo_t* cr) : cr_(cr) {}

  void fill(Rgb colour) override {
    source(colour);
    cairo_paint(cr_);
  }

  // A hard polygon: the pixels whose centres it holds. A smooth one as pygame draws it, a hard fill
  // (pygame.draw.polygon, gfxdraw.filled_polygon) under antialiased lines along the edges, half a
  // pixel beyond them (gfxdraw.aapolygon): here the hard fill, Cairo's antialiased fill, and a
  // one-pixel antialiased stroke of the outline.
  void polygon(std::span<const Point> vertices, Rgb colour, Edge edge) override {
    trace(vertices, true);
    source(colour);
    antialias(Edge::hard);
    if (edge == Edge::hard) return cairo_fill(cr_);
    cairo_fill_preserve(cr_);
    antialias(Edge::smooth);
    cairo_fill_preserve(cr_);
    cairo_set_line_width(cr_, 1);
    cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);  // a mitre would spike out of sharp corners
    cairo_stroke(cr_);
  }

  // A hard disc: the pixels whose centres it holds (gfxdraw.filled_circle's, at a whole centre and
  // radius). A smooth one as gfxdraw's aacircle over filled_circle: its antialiased ring on the
  // radius reaches half a pixel beyond it.
  void circle(Point centre, double radius, Rgb colour, Edge edge) override {
    cairo_new_path(cr_);
    cairo_arc(cr_, centre.x, centre.y, edge == Edge::smooth ? radius + 0.5 : radius, 0, 2 * M_PI);
    source(colour);
    antialias(edge);
    cairo_fill(cr_);
  }

  void path(std::span<const Point> points, bool closed, Rgb colour, Edge edge, double width) override {
    trace(points, closed);
    source(colour);
    antialias(edge);
    cairo_set_line_width(cr_, width);
    // Square caps reach half a width past the ends: a hard line covers its end pixels.
    cairo_set_line_cap(cr_, edge == Edge::hard ? CAIRO_LINE_CAP_SQUARE : CAIRO_LINE_CAP_BUTT);
    cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
    cairo_stroke(cr_);
  }

 private:
  void trace(std::span<const Point> points, bool closed) {
    cairo_new_path(cr_);
    for (const Point& p : points) cairo_line_to(cr_, p.x, p.y);
    if (closed) cairo_close_path(cr_);
  }
  void source(Rgb c) { cairo_set_source_rgb(cr_, c.r / 255.0, c.g / 255.0, c.b / 255.0); }
  void antialias(Edge edge) {
    cairo_set_antialias(cr_, edge == Edge::smooth ? CAIRO_ANTIALIAS_GRAY : CAIRO_ANTIALIAS_NONE);
  }

  cairo_t* cr_;
};

constexpr int max_side = 16384;

}  // namespace

bool renders(const EnvSpec& spec) { return spec.frame_width > 0 && spec.frame_height > 0; }

Frame render_frame(const Environment& env, int width, int height) {
  const EnvSpec& spec = env.spec();
  if (!renders(spec)) throw EnvironmentError(spec.id + " does not render (its spec has no frame size)");
  if (width < 1 || height < 1 || width > max_side || height > max_side)
    throw std::invalid_argument("a frame of " + std::to_string(width) + " x " + std::to_string(height) +
                                " pixels (1 to " + std::to_string(max_side) + " a side)");
  CairoImage image(width, height);
  const std::unique_ptr<cairo_t, decltype(&cairo_destroy)> cr(cairo_create(image.surface()), cairo_destroy);
  // Native pixel centres sit on integers (pygame's addressing); Cairo's pixel (i, j) spans [i, i + 1).
  cairo_scale(cr.get(), static_cast<double>(width) / spec.frame_width, static_cast<double>(height) / spec.frame_height);
  cairo_translate(cr.get(), 0.5, 0.5);
  CairoCanvas canvas(cr.get());
  env.render(canvas);
  return image.frame();
}

Frame render_frame(const Environment& env) {
  return render_frame(env, env.spec().frame_width, env.spec().frame_height);
}

void write_png(const Frame& frame, const std::filesystem::path& path) {
  std::string bytes;
  const auto append = [](void* out, const unsigned char* data, unsigned int length) {
    static_cast<std::string*>(out)->append(reinterpret_cast<const char*>(data), length);
    return CAIRO_STATUS_SUCCESS;
  };
  const CairoImage image(frame);
  if (cairo_surface_write_to_png_stream(image.surface(), append, &bytes) != CAIRO_STATUS_SUCCESS)
    throw BadInput("cannot encode " + path.string() + " as PNG");
  write_file_atomic(path, bytes);
}

}  // namespace rle::engine
