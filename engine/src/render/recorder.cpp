#include "render/recorder.hpp"

#include <fmt/format.h>

#include "errors.hpp"
#include "render/frame.hpp"
#include "rle/environment.hpp"
#include "setup/boundary.hpp"

namespace fs = std::filesystem;

namespace rle::engine {

FrameRecorder::FrameRecorder(RecordOptions options) : options_(std::move(options)) {}

void FrameRecorder::begin(const Environment& env, const std::string& env_plugin) {
  env_plugin_ = env_plugin;
  const EnvSpec& spec = env.spec();
  if (!renders(spec))
    throw BadInput("environment plugin '" + env_plugin + "' (" + spec.id +
                   ") does not render, so it has no frames for --frames or --video");
  if (options_.frames_dir) {
    std::error_code ec;
    fs::create_directories(*options_.frames_dir, ec);
    if (ec) throw BadInput("cannot create " + options_.frames_dir->string() + ": " + ec.message());
  }
  if (options_.video)
    gif_ = std::make_unique<GifWriter>(*options_.video, spec.frame_width, spec.frame_height, options_.fps);
}

void FrameRecorder::observe(const Environment& env, std::int64_t episode, std::int64_t step) {
  if (step % options_.every != 0) return;
  const Frame frame = plugin_call({Kind::environment, env_plugin_, "render()"}, [&] { return render_frame(env); });
  if (options_.frames_dir) {
    write_png(frame, *options_.frames_dir / fmt::format("episode_{:03}_step_{:04}.png", episode, step));
    ++pngs_;
  }
  if (gif_) gif_->add(frame);
}

void FrameRecorder::end() {
  if (gif_) gif_->finish();
}

}  // namespace rle::engine
