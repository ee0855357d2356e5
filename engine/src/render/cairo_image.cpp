#include "render/cairo_image.hpp"

#include <cstring>
#include <string>

#include "errors.hpp"

namespace rle::engine {
namespace {

// An RGB24 pixel is one native-endian 32-bit word, 0x00RRGGBB.
std::uint32_t* row(cairo_surface_t* surface, int y) {
  return reinterpret_cast<std::uint32_t*>(cairo_image_surface_get_data(surface) +
                                          y * cairo_image_surface_get_stride(surface));
}

}  // namespace

CairoImage::CairoImage(int width, int height)
    : CairoImage(cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height)) {}

CairoImage::CairoImage(cairo_surface_t* surface) : surface_(surface) {
  if (const cairo_status_t status = cairo_surface_status(surface); status != CAIRO_STATUS_SUCCESS) {
    cairo_surface_destroy(surface);
    throw BadInput(std::string("Cairo: ") + cairo_status_to_string(status));
  }
  if (const cairo_format_t format = cairo_image_surface_get_format(surface);
      format != CAIRO_FORMAT_RGB24 && format != CAIRO_FORMAT_ARGB32) {
    cairo_surface_destroy(surface);
    throw BadInput("Cairo: an image of " + std::to_string(format) + ", not 32-bit RGB");
  }
}

CairoImage::CairoImage(const Frame& frame) : CairoImage(frame.width, frame.height) {
  cairo_surface_flush(surface_);
  for (int y = 0; y < frame.height; ++y) {
    std::uint32_t* out = row(surface_, y);
    for (int x = 0; x < frame.width; ++x) {
      const Rgb c = frame.at(x, y);
      out[x] = std::uint32_t{c.r} << 16 | std::uint32_t{c.g} << 8 | c.b;
    }
  }
  cairo_surface_mark_dirty(surface_);
}

Frame CairoImage::frame() const {
  cairo_surface_flush(surface_);
  const int width = cairo_image_surface_get_width(surface_), height = cairo_image_surface_get_height(surface_);
  Frame frame{width, height, std::vector<std::uint8_t>(3 * static_cast<std::size_t>(width) * height)};
  std::uint8_t* out = frame.rgb.data();
  for (int y = 0; y < height; ++y) {
    const std::uint32_t* in = row(surface_, y);
    for (int x = 0; x < width; ++x, out += 3) {
      out[0] = in[x] >> 16 & 0xff;
      out[1] = in[x] >> 8 & 0xff;
      out[2] = in[x] & 0xff;
    }
  }
  return frame;
}

}  // namespace rle::engine
