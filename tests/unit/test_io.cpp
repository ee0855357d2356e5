// The engine's file helpers: whole files, digests, JSON and CSV read back, typed rows, UTF-8, the exit
// code of each failure.
#include <doctest/doctest.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "../support/temp_dir.hpp"
#include "errors.hpp"
#include "experiments/launch.hpp"
#include "io/files.hpp"
#include "io/json.hpp"
#include "io/run_files.hpp"
#include "io/sha256.hpp"
#include "io/utf8.hpp"

using namespace rle;
using namespace rle::engine;
using rle::test::TempDir;

TEST_CASE("SHA-256 of strings and files: FIPS 180-2's examples") {
  CHECK(sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  TempDir dir;
  const auto million = dir.write("a", std::string(1'000'000, 'a'));  // more than one read buffer
  CHECK(sha256_file(million) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  CHECK_THROWS_AS(sha256_file(dir / "missing"), BadInput);
}

TEST_CASE("exit codes: bad input 2 (the SDK's errors too), run-time failure 1 (any other exception too)") {
  CHECK(exit_code(BadInput("x")) == 2);
  CHECK(exit_code(ConfigError("agent.gamma", "x")) == 2);
  CHECK(exit_code(PluginError("x")) == 2);
  CHECK(exit_code(RunFailure("x")) == 1);
  CHECK(exit_code(std::runtime_error("x")) == 1);
  CHECK(exit_code(Interrupted(15, "x")) == 143);
}

TEST_CASE("JSON read back: malformed text, a missing member or another type is bad input naming the file") {
  const Json doc =
      parse_json(R"({"env": "CartPole-v1", "returns": {"best": 500}, "values": [0.1, 1e-45, -2]})", "s.json");
  CHECK(doc.at("returns").at("best").get<double>() == 500);
  CHECK(static_cast<float>(doc.at("values")[1].get<double>()) == 1e-45f);
  CHECK_THROWS_WITH_AS(parse_json("{\"a\": [1,", "bad.json"), doctest::Contains("bad.json: malformed JSON: "),
                       BadInput);
  CHECK_THROWS_WITH_AS(read_json("s.json", [&] { doc.at("plugins"); }), "s.json: key 'plugins' not found", BadInput);
  CHECK_THROWS_WITH_AS(read_json("s.json", [&] { doc.at("env").get<double>(); }),
                       "s.json: type must be number, but is string", BadInput);
  // Numbers beyond double's range, and whole numbers that are not: refused, never cast.
  CHECK_THROWS_WITH_AS(parse_json(R"({"episodes": 1e999})", "big.json"),
                       doctest::Contains("big.json: malformed JSON: number overflow"), BadInput);
  const Json counts = parse_json(R"({"a": 1e40, "b": 2.5, "c": -3, "d": 18446744073709551615, "e": 7})", "c.json");
  for (const char* key : {"a", "b", "d"}) {
    CAPTURE(key);
    CHECK_THROWS_WITH_AS(read_json("c.json", [&] { integer(counts.at(key)); }),
                         doctest::Contains("c.json: not a whole number in int64's range: "), BadInput);
  }
  CHECK(integer(counts.at("c")) == -3);
  CHECK_THROWS_WITH_AS(read_json("c.json", [&] { unsigned_integer(counts.at("c")); }),
                       "c.json: not a whole number >= 0: -3", BadInput);
  CHECK(unsigned_integer(counts.at("d")) == 18446744073709551615u);
  CHECK(integer(counts.at("e")) == 7);
}

TEST_CASE("UTF-8: overlong forms, surrogates, code points past U+10FFFF and cut sequences are refused") {
  for (const char* good : {"", "plain", "caf\xc3\xa9", "\xe2\x82\xac", "\xf0\x9f\x98\x80", "\xf4\x8f\xbf\xbf"})
    CHECK_MESSAGE(is_utf8(good), good);
  for (const char* bad :
       {"\xc0\xaf", "\xe0\x80\xaf", "\xed\xa0\x80", "\xf4\x90\x80\x80", "\xe2\x82", "\x80", "caf\xe9", "\xff"})
    CHECK_FALSE_MESSAGE(is_utf8(bad), bad);
}

TEST_CASE("whole files: written atomically, read back; a full disk is a run-time failure naming the file") {
  TempDir dir;
  write_file_atomic(dir / "a.txt", "hello");
  CHECK(read_file(dir / "a.txt") == "hello");
  CHECK_FALSE(std::filesystem::exists(dir / "a.txt.tmp"));
  CHECK_THROWS_WITH_AS(read_file(dir / "missing"), (dir / "missing").string().append(": cannot read").c_str(),
                       BadInput);
  CHECK_THROWS_AS(write_file_atomic(dir / "no" / "such" / "dir", "x"), BadInput);  // cannot create
  const int full = ::open("/dev/full", O_WRONLY);
  REQUIRE(full >= 0);
  CHECK(write_fully(full, "abc") == 0);
  CHECK(errno == ENOSPC);
  ::close(full);
}

TEST_CASE(
    "CSV read back: the header names the columns; CRLF and blank lines pass; anything else (a row cut short too) is "
    "bad input") {
  const auto t =
      CsvTable::parse("seed,episode,score,length\r\n18446744073709551615,0,12.5,12\r\n\r\n1,1,-3,3\n", "logs.csv");
  REQUIRE(t.size() == 2);
  CHECK(t.width() == 4);
  CHECK(t.unsigned_integer(0, "seed") == 18446744073709551615ull);
  CHECK(t.number(0, "score") == 12.5);
  CHECK(t.integer(1, "score") == -3);
  CHECK(t.single(1, "score") == -3.0f);
  CHECK_THROWS_WITH_AS(t.integer(0, "score"), "logs.csv:2: column 'score': '12.5' is not an integer", BadInput);
  CHECK_THROWS_WITH_AS(t.unsigned_integer(1, "score"), "logs.csv:4: column 'score': '-3' is not a non-negative integer",
                       BadInput);
  CHECK_THROWS_WITH_AS(t.flag(0, "length"), "logs.csv:2: column 'length': '12' is not 0 or 1", BadInput);
  CHECK_THROWS_WITH_AS(t.column("return"), "logs.csv: no column 'return' (its header is seed,episode,score,length)",
                       BadInput);
  CHECK_THROWS_WITH_AS(CsvTable::parse("a,b\n1,2,3\n", "x.csv"), "x.csv:2: 3 cells, expected 2 (the header's)",
                       BadInput);
  CHECK_THROWS_WITH_AS(CsvTable::parse("", "x.csv"), "x.csv: empty, expected a header row", BadInput);
  CHECK_THROWS_WITH_AS(CsvTable::parse("a,b\n1,2\n3,4", "x.csv"),
                       "x.csv:3: the last line has no line end (the file was cut short)", BadInput);
  for (const char* cell : {" 1", "1 ", "+1", "1e", "0x10", "1e999"})
    CHECK_THROWS_AS(CsvTable::parse(std::string("a\n") + cell + "\n", "x.csv").number(0, "a"), BadInput);
  CHECK(std::isnan(CsvTable::parse("a\nnan\n", "x.csv").number(0, "a")));
}

TEST_CASE("typed rows: header, cells and read back as the engine always wrote them") {
  TempDir dir;
  const std::vector<EpisodeRow> episodes = {{0, 12, 12.0, 12, true, false}, {1, 512, -0.1, 500, false, true}};
  const std::string text = csv_text(episodes);
  CHECK(text == "episode,step,return,length,terminated,truncated\n0,12,12,12,1,0\n1,512,-0.1,500,0,1\n");
  const auto back = read_rows<EpisodeRow>(dir.write("episodes.csv", text));
  REQUIRE(back.size() == 2);
  CHECK(back[1].episode_return == -0.1);
  CHECK(back[1].truncated);
  // The explorer names updates.csv's last column; readers find it by position.
  const std::vector<UpdateRow> updates = {{0, 100, 0.25, 1.5, 0.99}};
  CHECK(csv_text(updates, "temperature") == "update,step,loss,q_mean,temperature\n0,100,0.25,1.5,0.99\n");
  CHECK(read_rows<UpdateRow>(dir.write("updates.csv", csv_text(updates, "temperature")))[0].explore_value == 0.99);
  // Floats as floats: max_q keeps its float32 value through the file.
  const std::vector<TraceRow> trace = {{0, 1, 0.1f, 1.0}};
  CHECK(csv_text(trace) == "episode,t,max_q,reward\n0,1,0.1,1\n");
  CHECK(read_rows<TraceRow>(dir.write("trace.csv", csv_text(trace)))[0].max_q == 0.1f);
}

TEST_CASE("a launch's manifest.json read back for its starts: none if absent, a damaged one refused naming it") {
  TempDir dir;
  const auto manifest = dir / "manifest.json";
  CHECK(read_manifest_starts(manifest).empty());
  write_file_atomic(manifest,
                    R"({"starts": [{"started_at": "a", "finished_at": "b"}, {"started_at": "c", "finished_at": ""}]})");
  const auto starts = read_manifest_starts(manifest);
  REQUIRE(starts.size() == 2);
  CHECK(starts[1] == std::pair<std::string, std::string>{"c", ""});
  // An engine's manifest from before the list of starts: its one start.
  write_file_atomic(manifest, R"({"started_at": "x", "finished_at": "y"})");
  CHECK(read_manifest_starts(manifest) == std::vector<std::pair<std::string, std::string>>{{"x", "y"}});
  const std::string malformed = manifest.string() + ": malformed JSON: ", named = manifest.string() + ": ";
  write_file_atomic(manifest, R"({"starts": [{"started_at": "a")");
  CHECK_THROWS_WITH_AS(read_manifest_starts(manifest), doctest::Contains(malformed.c_str()), BadInput);
  write_file_atomic(manifest, R"({"starts": [{"started_at": 5, "finished_at": ""}]})");
  CHECK_THROWS_WITH_AS(read_manifest_starts(manifest), doctest::Contains(named.c_str()), BadInput);
}
