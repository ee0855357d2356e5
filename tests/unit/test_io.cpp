// The engine's file helpers: digests, the exit code of each failure.
#include <doctest/doctest.h>

#include <string>

#include "../support/temp_dir.hpp"
#include "errors.hpp"
#include "io/sha256.hpp"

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
