// TensorBoard event files: CRC32C, the TFRecord framing, the Event/Summary encoding, and a reader
// that catches damage.
#include <doctest/doctest.h>

#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>

#include "io/tensorboard.hpp"
#include "rle/error.hpp"

using namespace rle::engine;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    static int counter = 0;
    path = fs::temp_directory_path() / ("rle_tb_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::string from_hex(std::string_view hex) {
  std::string out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
    out += static_cast<char>(std::stoi(std::string(hex.substr(i, 2)), nullptr, 16));
  return out;
}

std::string to_hex(std::string_view bytes) {
  static constexpr char digits[] = "0123456789abcdef";
  std::string out;
  for (unsigned char c : bytes) out += digits[c >> 4], out += digits[c & 15];
  return out;
}

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& path, std::string_view bytes) {
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string le(std::uint64_t v, int bytes) {
  std::string out;
  for (int i = 0; i < bytes; ++i) out += static_cast<char>(v >> (8 * i));
  return out;
}

// TFRecord framing, written out independently of the library's.
std::string frame(std::string_view data) {
  const std::string length = le(data.size(), 8);
  return length + le(mask_crc(crc32c(length)), 4) + std::string(data) + le(mask_crc(crc32c(data)), 4);
}

// Start offsets of the records in a well-formed file, from the length fields alone.
std::vector<std::size_t> record_offsets(const std::string& bytes) {
  std::vector<std::size_t> out;
  for (std::size_t at = 0; at < bytes.size();) {
    out.push_back(at);
    std::uint64_t length = 0;
    std::memcpy(&length, bytes.data() + at, 8);  // x86/ARM Linux: little-endian like the file
    at += 12 + length + 4;
  }
  return out;
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const TensorBoardError& e) {
    return e.what();
  }
  return "";
}

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

std::uint32_t crc32c_bitwise(std::string_view data) {
  std::uint32_t crc = ~0u;
  for (unsigned char c : data) {
    crc ^= c;
    for (int i = 0; i < 8; ++i) crc = (crc & 1) ? (crc >> 1) ^ 0x82F63B78u : crc >> 1;
  }
  return ~crc;
}

// A file holding the file_version event and `n` scalars.
fs::path sample_file(const TempDir& dir, int n) {
  const fs::path path = dir.path / "sample";
  EventWriter w(path, 1000.0);
  for (int i = 0; i < n; ++i) w.scalar(i % 2 ? "charts/loss" : "charts/score", i, 0.25f * float(i), 1000.0 + i);
  w.close();
  return path;
}

}  // namespace

TEST_CASE("crc32c matches the published test vectors") {
  CHECK(crc32c("") == 0u);
  CHECK(crc32c("123456789") == 0xE3069283u);
  // RFC 3720 (iSCSI) appendix B.4.
  std::string ascending, descending;
  for (int i = 0; i < 32; ++i) ascending += char(i), descending += char(31 - i);
  CHECK(crc32c(std::string(32, '\0')) == 0x8A9136AAu);
  CHECK(crc32c(std::string(32, '\xff')) == 0x62A8AB43u);
  CHECK(crc32c(ascending) == 0x46DD794Eu);
  CHECK(crc32c(descending) == 0x113FDB5Cu);
}

TEST_CASE("crc32c's slicing-by-8 path agrees with a bitwise CRC and continues across splits") {
  std::string data;
  std::uint32_t x = 12345;
  for (int i = 0; i < 300; ++i) data += static_cast<char>((x = x * 1103515245u + 12345u) >> 24);
  for (std::size_t n = 0; n <= data.size(); ++n) {
    const std::string_view prefix(data.data(), n);
    REQUIRE(crc32c(prefix) == crc32c_bitwise(prefix));
  }
  const std::string_view whole(data.data(), 100);
  for (std::size_t split = 0; split <= whole.size(); ++split)
    REQUIRE(crc32c(whole.substr(split), crc32c(whole.substr(0, split))) == crc32c(whole));
}

TEST_CASE("mask_crc follows TFRecord's formula") {
  CHECK(mask_crc(0) == 0xa282ead8u);
  CHECK(mask_crc(0xE3069283u) == 0xc78ab0e5u);  // rotate right by 15, add 0xa282ead8
  CHECK(mask_crc(0xFFFFFFFFu) == 0xa282ead7u);  // the addition wraps
  // The length header of every 24-byte record TensorFlow writes: 18 00.. then a3 7f 4b 22.
  CHECK(mask_crc(crc32c(from_hex("1800000000000000"))) == 0x224b7fa3u);
}

TEST_CASE("event files are named the way TensorBoard's writers name them") {
  CHECK(event_file_name(1693526400, "node7") == "events.out.tfevents.1693526400.node7");
  char host[256] = {};
  REQUIRE(::gethostname(host, sizeof host - 1) == 0);
  const auto before = static_cast<std::int64_t>(wall_time_now());
  const std::string name = event_file_name();
  const auto after = static_cast<std::int64_t>(wall_time_now());
  CHECK((name == event_file_name(before, host) || name == event_file_name(after, host)));
}

TEST_CASE("a file matches one written by a protobuf-generated encoder byte for byte") {
  // tests/test_tensorboard_logger.py of TeamHG-Memex/tensorboard_logger (TensorFlow's protos and
  // crc32c): wall time 256.5, v/1 = 1.5 at step 1, v/22 = 16 at step 2.
  const std::string expected = from_hex(
      "1800000000000000a37f4b220900000000000870401a0d627261696e2e4576656e743a32bc98212b"
      "19000000000000008bf1082809000000000008704010012a0c0a0a0a03762f31150000c03f2cecc087"
      "1a00000000000000129bd82d09000000000008704010022a0d0a0b0a04762f323215000080418fa3b688");
  TempDir dir;
  const fs::path path = dir.path / "events";
  EventWriter w(path, 256.5);
  w.scalar("v/1", 1, 1.5f, 256.5);
  w.scalar("v/22", 2, 16.0f, 256.5);
  w.close();
  CHECK(to_hex(read_bytes(path)) == to_hex(expected));

  write_bytes(path, expected);
  const auto scalars = read_scalars(path);
  REQUIRE(scalars.size() == 2);
  CHECK(scalars[0].tag == "v/1");
  CHECK(scalars[0].step == 1);
  CHECK(scalars[0].value == 1.5f);
  CHECK(scalars[0].wall_time == 256.5);
  CHECK(scalars[1].tag == "v/22");
  CHECK(scalars[1].step == 2);
  CHECK(scalars[1].value == 16.0f);
}

TEST_CASE("read_scalars verifies records TensorFlow wrote") {
  // TensorFlow's event_file_loader_test: a brain.Event:1 and a brain.Event:2 file_version record.
  TempDir dir;
  const fs::path path = dir.path / "events";
  write_bytes(path, from_hex("1800000000000000a37f4b22090000c025dd75d5411a0d627261696e2e4576656e743a31ecf3328d"
                             "1800000000000000a37f4b220900000027e6b3d5411a0d627261696e2e4576656e743a326a4d0b15"));
  CHECK(read_scalars(path).empty());
}

TEST_CASE("a scalar event has the field numbers and wire types of event.proto and summary.proto") {
  TempDir dir;
  const fs::path path = dir.path / "events";
  EventWriter w(path, 1.0);
  w.scalar("charts/score", 300, -2.0f, 1.5);
  w.scalar("x", -1, 0.0f, 0.0);
  w.close();

  const std::string score = from_hex(
      "09"
      "000000000000f83f"  // Event.wall_time: field 1, fixed64; 1.5 as a double
      "10"
      "ac02"  // Event.step: field 2, varint; 300
      "2a"
      "15"  // Event.summary: field 5, length-delimited, 21 bytes
      "0a"
      "13"  //   Summary.value: field 1, length-delimited, 19 bytes
      "0a"
      "0c"
      "6368617274732f73636f7265"  // Value.tag: field 1, "charts/score"
      "15"
      "000000c0");  //     Value.simple_value: field 2, fixed32; -2.0f
  // Zero wall_time and step are proto3 defaults, left out; the int64 -1 takes ten varint bytes;
  // simple_value is in a oneof, so even 0.0 is present.
  const std::string x = from_hex(
      "10"
      "ffffffffffffffffff01"
      "2a"
      "0a"
      "0a"
      "08"
      "0a"
      "01"
      "78"
      "15"
      "00000000");
  const std::string bytes = read_bytes(path);
  REQUIRE(bytes.size() > 40);
  CHECK(to_hex(bytes.substr(40)) == to_hex(frame(score) + frame(x)));
}

TEST_CASE("the first record is the file_version event, written at once") {
  TempDir dir;
  const fs::path path = dir.path / "events";
  const double before = wall_time_now();
  EventWriter w(path);
  const double after = wall_time_now();

  const std::string bytes = read_bytes(path);
  REQUIRE(bytes.size() == 40);
  CHECK(to_hex(bytes.substr(0, 12)) == "1800000000000000a37f4b22");  // 24 data bytes
  const std::string data = bytes.substr(12, 24);
  CHECK(data[0] == '\x09');  // wall_time
  double wall_time = 0;
  std::memcpy(&wall_time, data.data() + 1, 8);
  CHECK(wall_time >= before);
  CHECK(wall_time <= after);
  CHECK(data.substr(9) ==
        "\x1a\x0d"
        "brain.Event:2");  // file_version: field 3, length-delimited
  CHECK(bytes.substr(36) == le(mask_crc(crc32c(data)), 4));
  CHECK(read_scalars(path).empty());
}

TEST_CASE("scalars round-trip exactly, NaN payloads and infinities included") {
  const std::vector<std::uint32_t> value_bits = {
      0x3f800000,  // 1
      0x80000000,  // -0
      0x7f800000,  // inf
      0xff800000,  // -inf
      0x7fc00000,  // quiet NaN
      0xffc12345,  // negative NaN with a payload
      0x7fa00001,  // signalling NaN
      0x00000001,  // smallest subnormal
      0x7f7fffff,  // largest finite
  };
  const std::vector<std::int64_t> steps = {0,
                                           1,
                                           -1,
                                           -5,
                                           std::int64_t{1} << 40,
                                           std::numeric_limits<std::int64_t>::max(),
                                           std::numeric_limits<std::int64_t>::min()};
  const std::vector<std::string> tags = {"charts/score", "charts/loss", "", "charts/\xcf\x88", std::string(200, 't')};
  const std::vector<double> wall_times = {1693526400.123456, 0.0, -1.0, 1e300};

  TempDir dir;
  const fs::path path = dir.path / "events";
  std::vector<Scalar> written;
  {
    EventWriter w(path);
    for (std::size_t i = 0; i < value_bits.size() * steps.size(); ++i) {
      const Scalar s{tags[i % tags.size()], steps[i % steps.size()],
                     std::bit_cast<float>(value_bits[i % value_bits.size()]), wall_times[i % wall_times.size()]};
      w.scalar(s.tag, s.step, s.value, s.wall_time);
      written.push_back(s);
    }
  }  // the destructor flushes

  const auto read = read_scalars(path);
  REQUIRE(read.size() == written.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    CAPTURE(i);
    CHECK(read[i].tag == written[i].tag);
    CHECK(read[i].step == written[i].step);
    CHECK(std::bit_cast<std::uint32_t>(read[i].value) == std::bit_cast<std::uint32_t>(written[i].value));
    CHECK(std::bit_cast<std::uint64_t>(read[i].wall_time) == std::bit_cast<std::uint64_t>(written[i].wall_time));
  }
}

TEST_CASE("writing is buffered and flush() makes everything readable while the writer is open") {
  TempDir dir;
  const fs::path path = dir.path / "events";
  EventWriter w(path);
  const double before = wall_time_now();
  for (int i = 0; i < 3; ++i) w.scalar("charts/score", i, float(i));
  const double after = wall_time_now();
  CHECK(read_scalars(path).empty());  // still in the buffer
  w.flush();
  auto read = read_scalars(path);
  REQUIRE(read.size() == 3);
  CHECK(read[2].wall_time >= before);
  CHECK(read[2].wall_time <= after);

  // A full buffer goes out on its own, always as whole records (the reader would throw otherwise).
  const int many = 20000;
  for (int i = 3; i < many; ++i) w.scalar("charts/score", i, float(i), 1.0);
  const auto partial = read_scalars(path).size();
  CHECK(partial > 3);
  CHECK(partial < std::size_t(many));
  w.flush();
  read = read_scalars(path);
  REQUIRE(read.size() == std::size_t(many));
  for (int i = 0; i < many; ++i) REQUIRE(read[i].step == i);
}

TEST_CASE("a damaged byte anywhere is caught and located") {
  TempDir dir;
  const fs::path path = sample_file(dir, 5);
  const std::string good = read_bytes(path);
  const auto offsets = record_offsets(good);
  REQUIRE(offsets.size() == 6);

  const auto record_of = [&](std::size_t byte) {
    std::size_t r = 0;
    while (r + 1 < offsets.size() && offsets[r + 1] <= byte) ++r;
    return offsets[r];
  };
  for (std::size_t i = 0; i < good.size(); ++i) {
    CAPTURE(i);
    std::string bad = good;
    bad[i] = static_cast<char>(bad[i] ^ 0x5a);
    write_bytes(path, bad);
    const std::string error = error_of([&] { read_scalars(path); });
    CHECK(error.find(path.string()) == 0);
    CHECK(error.find("CRC") != std::string::npos);
    CHECK(ends_with(error, "byte offset " + std::to_string(record_of(i))));
  }

  std::string bad = good;
  const std::size_t middle = good.size() / 2;
  bad[middle] = static_cast<char>(bad[middle] ^ 1);
  write_bytes(path, bad);
  CHECK_THROWS_WITH_AS(read_scalars(path), doctest::Contains(("offset " + std::to_string(record_of(middle))).c_str()),
                       TensorBoardError);
}

TEST_CASE("a truncated file is caught and located") {
  TempDir dir;
  const fs::path path = sample_file(dir, 3);
  const std::string good = read_bytes(path);
  const auto offsets = record_offsets(good);
  for (std::size_t cut = 0; cut < good.size(); ++cut) {
    CAPTURE(cut);
    write_bytes(path, good.substr(0, cut));
    const auto next = std::lower_bound(offsets.begin(), offsets.end(), cut);
    if (next != offsets.end() && *next == cut) {
      // A cut between records leaves a shorter, valid file.
      const auto records = static_cast<std::size_t>(next - offsets.begin());
      CHECK(read_scalars(path).size() == (records == 0 ? 0 : records - 1));
      continue;
    }
    const std::string error = error_of([&] { read_scalars(path); });
    CHECK(error.find(path.string()) == 0);
    CHECK(error.find("truncated") != std::string::npos);
    CHECK(ends_with(error, "byte offset " + std::to_string(*std::prev(next))));
  }
}

TEST_CASE("a malformed proto inside a sound record is reported at its byte offset") {
  TempDir dir;
  const fs::path path = dir.path / "events";
  // Data starts at byte 12, after the length and its CRC.
  const auto error_for = [&](std::string_view data_hex) {
    write_bytes(path, frame(from_hex(data_hex)));
    return error_of([&] { read_scalars(path); });
  };
  CHECK(ends_with(error_for("2a050a"), "byte offset 13: length 5 runs past the end of the message"));
  CHECK(ends_with(error_for("0b"), "byte offset 12: unsupported wire type 3"));
  CHECK(ends_with(error_for("1001"
                            "0c"),
                  "byte offset 14: unsupported wire type 4"));
  CHECK(ends_with(error_for("10ffffffffffffffffffff01"), "byte offset 13: varint longer than 10 bytes"));
  CHECK(ends_with(error_for("10ff"), "byte offset 13: unexpected end of message"));
  CHECK(ends_with(error_for("090000"), "byte offset 13: unexpected end of message"));
  CHECK(ends_with(error_for("00"), "byte offset 12: field number 0"));
  // Inside Summary.value: the tag's length byte sits at data offset 5.
  CHECK(ends_with(error_for("2a040a020a05"), "byte offset 17: length 5 runs past the end of the message"));
  CHECK(error_for("2a040a020a05").find(path.string() + ": malformed event") == 0);
}

TEST_CASE("unknown fields, non-scalar values and any field order are read correctly") {
  TempDir dir;
  const fs::path path = dir.path / "events";
  const std::string event = from_hex(
      "1a"
      "0d"
      "627261696e2e4576656e743a32"  // file_version
      "22"
      "02"
      "0a00"  // graph_def (field 4): known, not ours
      "58"
      "9601"  // field 11, varint
      "61"
      "0102030405060708"  // field 12, fixed64
      "6d"
      "01020304"  // field 13, fixed32
      "807d"
      "05"  // field 2000 (a two-byte key), varint
      "2a"
      "21"  // summary, 33 bytes:
      "10"
      "01"  //   field 2, varint
      "0a"
      "0a"
      "0a"
      "03"
      "696d67"
      "22"
      "03"
      "0a0102"  //   a Value with only an image: skipped
      "0a"
      "11"  //   a Value, 17 bytes:
      "4a"
      "02"
      "0a00"  //     metadata (field 9)
      "15"
      "0000803f"  //     simple_value 1.0f before the tag
      "0a"
      "04"
      "6c6f7373"  //     tag "loss"
      "50"
      "07"  //     field 10, varint
      "10"
      "2a"  // step 42 after the summary
      "09"
      "000000000000f83f");  // wall_time 1.5 last
  write_bytes(path, frame(event));
  const auto read = read_scalars(path);
  REQUIRE(read.size() == 1);
  CHECK(read[0].tag == "loss");
  CHECK(read[0].step == 42);
  CHECK(read[0].value == 1.0f);
  CHECK(read[0].wall_time == 1.5);
}

TEST_CASE("I/O errors throw TensorBoardError naming the file") {
  TempDir dir;
  const fs::path missing = dir.path / "no" / "such" / "events";
  CHECK(error_of([&] { EventWriter w(missing); }).find(missing.string() + ": cannot create") == 0);
  CHECK(error_of([&] { read_scalars(missing); }).find(missing.string() + ": cannot read") == 0);
  REQUIRE(fs::exists("/dev/full"));
  CHECK(error_of([] { EventWriter w("/dev/full"); }) == "/dev/full: cannot write: No space left on device");

  // A failed flush: cap the file size so write() fails with EFBIG instead of raising SIGXFSZ.
  const fs::path path = dir.path / "events";
  EventWriter w(path);
  for (int i = 0; i < 50; ++i) w.scalar("charts/score", i, float(i), 1.0);
  rlimit saved{};
  REQUIRE(::getrlimit(RLIMIT_FSIZE, &saved) == 0);
  const auto old_handler = ::signal(SIGXFSZ, SIG_IGN);
  rlimit capped = saved;
  capped.rlim_cur = 200;
  REQUIRE(::setrlimit(RLIMIT_FSIZE, &capped) == 0);
  const std::string error = error_of([&] { w.flush(); });
  ::setrlimit(RLIMIT_FSIZE, &saved);
  ::signal(SIGXFSZ, old_handler);
  CHECK(error.find(path.string() + ": cannot write: ") == 0);
  // What had reached the file is not written twice when the flush is retried.
  w.flush();
  CHECK(read_scalars(path).size() == 50);
}

TEST_CASE("tags must be UTF-8, as protobuf strings") {
  TempDir dir;
  EventWriter w(dir.path / "events");
  for (const char* bad : {"\xff", "a\xc0\xaf", "\xed\xa0\x80", "\xe2\x82", "\xf4\x90\x80\x80", "\x80"}) {
    CAPTURE(bad);
    CHECK_THROWS_AS(w.scalar(bad, 0, 0.0f, 0.0), std::invalid_argument);
  }
  CHECK_NOTHROW(w.scalar("\xcf\x88\xe2\x82\xac\xf0\x9f\x98\x80", 0, 0.0f, 0.0));  // psi, euro, emoji
  w.close();
  CHECK(read_scalars(dir.path / "events").size() == 1);
}

TEST_CASE("in_directory, close and moves") {
  TempDir dir;
  const fs::path run = dir.path / "runs" / "seed_1";
  fs::path file;
  {
    EventWriter w = EventWriter::in_directory(run);
    file = w.path();
    CHECK(file.parent_path() == run);
    CHECK(file.filename().string().rfind("events.out.tfevents.", 0) == 0);
    w.scalar("charts/score", 1, 1.0f, 1.0);

    EventWriter moved(std::move(w));
    moved.scalar("charts/score", 2, 2.0f, 1.0);
    CHECK(moved.path() == file);
    CHECK_THROWS_AS(w.flush(), TensorBoardError);  // moved-from: closed

    EventWriter other(dir.path / "other", 1.0);
    other.scalar("charts/loss", 1, 1.0f, 1.0);
    other = std::move(moved);  // flushes and closes "other" first
    other.scalar("charts/score", 3, 3.0f, 1.0);
    other.close();
    CHECK_THROWS_WITH_AS(other.scalar("charts/score", 4, 4.0f, 1.0), doctest::Contains("closed"), TensorBoardError);
    CHECK(read_scalars(dir.path / "other").size() == 1);
  }
  const auto read = read_scalars(file);
  REQUIRE(read.size() == 3);
  CHECK(read[2].step == 3);
}

TEST_CASE("resume cuts a file back to a checkpoint's size and continues it") {
  TempDir dir;
  const fs::path path = dir.path / "events";
  std::int64_t at_checkpoint = 0;
  {
    EventWriter w(path, 1.0);
    for (int i = 0; i < 3; ++i) w.scalar("charts/loss", i, float(i), 2.0);
    w.flush();
    at_checkpoint = w.flushed_size();
    CHECK(at_checkpoint == static_cast<std::int64_t>(fs::file_size(path)));
    for (int i = 3; i < 6; ++i) w.scalar("charts/loss", i, -1.0f, 2.0);  // lost in the interruption
  }
  {
    EventWriter w = EventWriter::resume(path, at_checkpoint);
    CHECK(w.flushed_size() == at_checkpoint);
    for (int i = 3; i < 5; ++i) w.scalar("charts/loss", i, float(i), 3.0);
  }
  const auto read = read_scalars(path);
  REQUIRE(read.size() == 5);
  for (int i = 0; i < 5; ++i) {
    CHECK(read[static_cast<std::size_t>(i)].step == i);
    CHECK(read[static_cast<std::size_t>(i)].value == float(i));
  }
  // A checkpoint that does not match its event file is refused as the CSV records are (rle::Error).
  CHECK_THROWS_WITH_AS(EventWriter::resume(path, 1 << 20),
                       (path.string() + ": shorter than the checkpoint says (1048576 bytes)").c_str(), rle::Error);
  CHECK_THROWS_WITH_AS(EventWriter::resume(dir.path / "missing", 0),
                       doctest::Contains("shorter than the checkpoint says"), rle::Error);
}
