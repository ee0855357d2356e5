#include "render/gif.hpp"

#include <gif_lib.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "errors.hpp"
#include "io/files.hpp"

namespace rle::engine {

struct GifWriter::Encoder {
  std::string bytes;
  GifFileType* gif = nullptr;
  std::vector<std::uint8_t> previous;  // the last frame's pixels
  ~Encoder() {
    if (gif) EGifCloseFile(gif, nullptr);
  }
};

namespace {

int append(GifFileType* gif, const GifByteType* data, int length) {
  static_cast<std::string*>(gif->UserData)
      ->append(reinterpret_cast<const char*>(data), static_cast<std::size_t>(length));
  return length;
}

// A frame as indices into its colour table.
struct Indexed {
  std::vector<GifPixelType> pixels;
  std::vector<GifColorType> colours;
};

std::uint32_t key(const std::uint8_t* p) { return std::uint32_t{p[0]} << 16 | std::uint32_t{p[1]} << 8 | p[2]; }

int distance(std::uint32_t a, std::uint32_t b) {
  int d = 0;
  for (int shift : {16, 8, 0}) {
    const int c = static_cast<int>(a >> shift & 0xff) - static_cast<int>(b >> shift & 0xff);
    d += c * c;
  }
  return d;
}

// The frame's colours if it has at most 256; else its 256 most frequent (the flat colours and the
// common blends), and every rarer colour the nearest of them.
Indexed index_colours(const Frame& frame) {
  std::unordered_map<std::uint32_t, std::int64_t> count;
  for (std::size_t i = 0; i < frame.rgb.size(); i += 3) ++count[key(&frame.rgb[i])];
  std::vector<std::pair<std::int64_t, std::uint32_t>> by_count;
  for (const auto& [colour, n] : count) by_count.emplace_back(-n, colour);
  std::sort(by_count.begin(), by_count.end());  // most frequent first, ties by colour: deterministic
  const std::size_t kept = std::min<std::size_t>(by_count.size(), 256);
  Indexed out;
  std::unordered_map<std::uint32_t, GifPixelType> index;
  for (std::size_t k = 0; k < kept; ++k) {
    const std::uint32_t c = by_count[k].second;
    index.emplace(c, static_cast<GifPixelType>(k));
    out.colours.push_back({static_cast<GifByteType>(c >> 16), static_cast<GifByteType>(c >> 8 & 0xff),
                           static_cast<GifByteType>(c & 0xff)});
  }
  for (std::size_t k = kept; k < by_count.size(); ++k) {
    const std::uint32_t c = by_count[k].second;
    std::size_t best = 0;
    for (std::size_t j = 1; j < kept; ++j)
      if (distance(c, by_count[j].second) < distance(c, by_count[best].second)) best = j;
    index.emplace(c, static_cast<GifPixelType>(best));
  }
  out.pixels.reserve(frame.rgb.size() / 3);
  for (std::size_t i = 0; i < frame.rgb.size(); i += 3) out.pixels.push_back(index.at(key(&frame.rgb[i])));
  return out;
}

struct Rect {
  int x = 0, y = 0, width = 0, height = 0;
};

// The smallest rectangle holding every pixel that differs from `previous` (the whole frame when
// there is none; one pixel when nothing changed, as each frame needs an image to carry its delay).
Rect changed(const Frame& frame, const std::vector<std::uint8_t>& previous) {
  if (previous.empty()) return {0, 0, frame.width, frame.height};
  int x0 = frame.width, x1 = -1, y0 = frame.height, y1 = -1;
  const std::size_t row = 3 * static_cast<std::size_t>(frame.width);
  for (int y = 0; y < frame.height; ++y) {
    const std::uint8_t *a = &frame.rgb[y * row], *b = &previous[y * row];
    if (std::equal(a, a + row, b)) continue;
    y0 = std::min(y0, y);
    y1 = y;
    for (int x = 0; x < frame.width; ++x)
      if (!std::equal(a + 3 * x, a + 3 * x + 3, b + 3 * x)) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
      }
  }
  if (y1 < 0) return {0, 0, 1, 1};
  return {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

Frame crop(const Frame& frame, const Rect& r) {
  Frame out{r.width, r.height, {}};
  out.rgb.reserve(3 * static_cast<std::size_t>(r.width) * r.height);
  for (int y = r.y; y < r.y + r.height; ++y) {
    const auto begin = frame.rgb.begin() + 3 * (static_cast<std::ptrdiff_t>(y) * frame.width + r.x);
    out.rgb.insert(out.rgb.end(), begin, begin + 3 * r.width);
  }
  return out;
}

// A GIF colour table has 2^k entries, k >= 1.
std::unique_ptr<ColorMapObject, void (*)(ColorMapObject*)> colour_map(std::vector<GifColorType> colours) {
  colours.resize(std::size_t{1} << GifBitSize(static_cast<int>(std::max<std::size_t>(colours.size(), 2))));
  ColorMapObject* map = GifMakeMapObject(static_cast<int>(colours.size()), colours.data());
  if (!map) throw std::bad_alloc();
  return {map, GifFreeMapObject};
}

}  // namespace

GifWriter::GifWriter(std::filesystem::path path, int width, int height, int fps)
    : path_(std::move(path)), width_(width), height_(height), fps_(fps), encoder_(std::make_unique<Encoder>()) {
  if (width < 1 || height < 1 || width > 65535 || height > 65535)
    throw std::invalid_argument("a GIF of " + std::to_string(width) + " x " + std::to_string(height) +
                                " pixels (1 to 65535 a side)");
  if (fps < 1 || fps > max_fps)
    throw std::invalid_argument("a GIF at " + std::to_string(fps) + " frames per second (1 to " +
                                std::to_string(max_fps) + ")");
  int error = 0;
  encoder_->gif = EGifOpen(&encoder_->bytes, append, &error);
  if (!encoder_->gif) throw BadInput("cannot encode " + path_.string() + " as GIF: " + GifErrorString(error));
  GifFileType* gif = encoder_->gif;
  EGifSetGifVersion(gif, true);  // GIF89a: frame delays and the loop
  static constexpr unsigned char loop_forever[] = {1, 0, 0};
  if (EGifPutScreenDesc(gif, width, height, 8, 0, nullptr) == GIF_ERROR ||
      EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR ||
      EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0") == GIF_ERROR ||
      EGifPutExtensionBlock(gif, sizeof loop_forever, loop_forever) == GIF_ERROR ||
      EGifPutExtensionTrailer(gif) == GIF_ERROR)
    throw BadInput("cannot encode " + path_.string() + " as GIF: " + GifErrorString(gif->Error));
}

GifWriter::~GifWriter() = default;

void GifWriter::add(const Frame& frame) {
  if (!encoder_->gif) throw std::logic_error("GifWriter::add() after finish()");
  if (frame.width != width_ || frame.height != height_)
    throw std::invalid_argument("a frame of " + std::to_string(frame.width) + " x " + std::to_string(frame.height) +
                                " pixels in a GIF of " + std::to_string(width_) + " x " + std::to_string(height_));
  const Rect rect = changed(frame, encoder_->previous);
  Indexed image = index_colours(crop(frame, rect));
  const auto map = colour_map(std::move(image.colours));
  // Frame k starts at round(100 k / fps) hundredths of a second.
  const auto start = [this](long k) { return (200 * k + fps_) / (2 * fps_); };
  // DISPOSE_DO_NOT: the next frame's rectangle is drawn over this one.
  const GraphicsControlBlock control{DISPOSE_DO_NOT, false, static_cast<int>(start(frames_ + 1) - start(frames_)),
                                     NO_TRANSPARENT_COLOR};
  GifByteType extension[4];
  EGifGCBToExtension(&control, extension);
  GifFileType* gif = encoder_->gif;
  bool ok = EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, sizeof extension, extension) != GIF_ERROR &&
            EGifPutImageDesc(gif, rect.x, rect.y, rect.width, rect.height, false, map.get()) != GIF_ERROR;
  for (int y = 0; ok && y < rect.height; ++y)
    ok = EGifPutLine(gif, &image.pixels[static_cast<std::size_t>(y) * rect.width], rect.width) != GIF_ERROR;
  if (!ok) throw BadInput("cannot encode " + path_.string() + " as GIF: " + GifErrorString(gif->Error));
  encoder_->previous = frame.rgb;
  ++frames_;
}

void GifWriter::finish() {
  if (!encoder_->gif) throw std::logic_error("GifWriter::finish() twice");
  if (frames_ == 0) throw std::logic_error("GifWriter::finish() without a frame");
  int error = 0;
  const int status = EGifCloseFile(std::exchange(encoder_->gif, nullptr), &error);
  if (status == GIF_ERROR) throw BadInput("cannot encode " + path_.string() + " as GIF: " + GifErrorString(error));
  write_file_atomic(path_, encoder_->bytes);
}

}  // namespace rle::engine
