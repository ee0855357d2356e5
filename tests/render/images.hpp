// Reading back what the renderer writes: PNG files (with Cairo) and every frame of a GIF (giflib).
#pragma once

#include <doctest/doctest.h>
#include <gif_lib.h>

#include <filesystem>
#include <vector>

#include "render/cairo_image.hpp"
#include "render/frame.hpp"

namespace rle::test {

using engine::Frame;

inline Frame read_png(const std::filesystem::path& path) {
  return rle::engine::CairoImage(cairo_image_surface_create_from_png(path.c_str())).frame();
}

struct Gif {
  int width = 0, height = 0;
  std::vector<Frame> frames;
  std::vector<int> delays;  // hundredths of a second
  std::vector<int> areas;   // pixels each image stores
};

// Every frame of a GIF, each image drawn over the frame before (the writer's disposal), and the
// area of each image.
inline Gif read_gif(const std::filesystem::path& path) {
  int error = 0;
  GifFileType* file = DGifOpenFileName(path.c_str(), &error);
  REQUIRE_MESSAGE(file, GifErrorString(error));
  REQUIRE(DGifSlurp(file) == GIF_OK);
  Gif gif{file->SWidth, file->SHeight, {}, {}, {}};
  Frame screen{gif.width, gif.height, std::vector<std::uint8_t>(3 * std::size_t(gif.width) * gif.height)};
  for (int i = 0; i < file->ImageCount; ++i) {
    const SavedImage& image = file->SavedImages[i];
    const GifImageDesc& d = image.ImageDesc;
    REQUIRE(d.Left + d.Width <= gif.width);
    REQUIRE(d.Top + d.Height <= gif.height);
    const ColorMapObject* map = d.ColorMap ? d.ColorMap : file->SColorMap;
    REQUIRE(map);
    for (int y = 0; y < d.Height; ++y)
      for (int x = 0; x < d.Width; ++x) {
        const GifColorType c = map->Colors[image.RasterBits[y * d.Width + x]];
        std::uint8_t* p = &screen.rgb[3 * (std::size_t(d.Top + y) * gif.width + d.Left + x)];
        p[0] = c.Red;
        p[1] = c.Green;
        p[2] = c.Blue;
      }
    gif.frames.push_back(screen);
    gif.areas.push_back(d.Width * d.Height);
    GraphicsControlBlock control;
    REQUIRE(DGifSavedExtensionToGCB(file, i, &control) == GIF_OK);
    gif.delays.push_back(control.DelayTime);
  }
  DGifCloseFile(file, &error);
  return gif;
}

}  // namespace rle::test
