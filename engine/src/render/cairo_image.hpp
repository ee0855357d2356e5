// An owned Cairo image surface (CAIRO_FORMAT_RGB24) and its conversion to and from a Frame.
#pragma once

#include <cairo.h>

#include "render/frame.hpp"

namespace rle::engine {

class CairoImage {
 public:
  CairoImage(int width, int height);  // black
  explicit CairoImage(const Frame& frame);
  // Takes ownership of `surface` (e.g. cairo_image_surface_create_from_png()'s); rle::Error if
  // Cairo reports it in error, as it does for a file it cannot read, or it is not 32-bit RGB
  // (ARGB32's alpha is ignored: the images here are opaque).
  explicit CairoImage(cairo_surface_t* surface);
  ~CairoImage() { cairo_surface_destroy(surface_); }
  CairoImage(const CairoImage&) = delete;
  CairoImage& operator=(const CairoImage&) = delete;

  cairo_surface_t* surface() const { return surface_; }
  Frame frame() const;  // its pixels as RGB

 private:
  cairo_surface_t* surface_;
};

}  // namespace rle::engine
