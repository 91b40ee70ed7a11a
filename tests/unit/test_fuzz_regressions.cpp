// Inputs the fuzz targets (tests/fuzz) found that crashed or misbehaved, checked here in the
// release and asan builds as well (the fuzz preset replays them as files: tests/fuzz/regressions).
#include <gtest/gtest.h>

#include <boost/beast/http.hpp>
#include <turbojpeg.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "firmware-app/config/config.hpp"
#include "hal/frame_source.hpp"
#include "hal/mjpeg_decoder.hpp"
#include "pipeline/error.hpp"

namespace facebox {
namespace {

// fuzz_config found two toml++ 3.3 bugs (see tests/fuzz/README.md): a table header whose key
// starts with a character that starts no key (an assert in a debug toml++), and non-ASCII code
// points that reach TOML_UNREACHABLE in its whitespace test (undefined behaviour). The library
// facebox links reports a parse error on each; it must come out as a ConfigError naming the
// file and line, never as anything else.
TEST(FuzzRegressions, MalformedTomlThatTrippedTomlppIsAConfigError) {
    for (const std::string& text :
         {std::string("[[[1]]]\n"), std::string("[\0]\n", 4), std::string("a = 1\n[[=\n"),
          std::string("[[[]]\n"), std::string("[&"), std::string("s = \"\"\"\\\n\xc2\xa7\"\"\"\n"),
          std::string("\xcc\xaa"), std::string("[camera]\nwidth = 1\xc3\xa9\n")}) {
        try {
            (void)parseConfig(text, "f.toml");
            ADD_FAILURE() << "accepted: " << text;
        } catch (const ConfigError& e) {
            EXPECT_EQ(std::string(e.what()).rfind("f.toml:", 0), 0U) << e.what();
        }
    }
}

// fuzz_yuyv: a negative width or height (`yuyv:take.yuyv@-2x2`) sized the frame buffer before
// the size was checked: a huge size_t, and std::length_error escaped instead of facebox::Error.
TEST(FuzzRegressions, NegativeYuyvSizeIsAnError) {
    const auto path = std::filesystem::temp_directory_path() / "facebox-fuzz-regression.yuyv";
    std::FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fputs("abcdefgh", f);
    std::fclose(f);
    for (const char* size : {"-2x2", "2x-3", "-2x-2", "0x4"}) {
        EXPECT_THROW((void)openSource("yuyv:" + path.string() + "@" + size, SourceOptions{}), Error)
            << size;
    }
    EXPECT_THROW((void)openYuyvFile(path.string(), -4, 2, 30.0), Error);
    std::filesystem::remove(path);
}

// fuzz_mjpeg: a damaged header claiming a huge size (the fuzzer's had 23312x65287) made the
// decoder size its planes from it: gigabytes, out of memory. Now a Corrupt frame, and the
// decoder still decodes the next good one.
TEST(FuzzRegressions, JpegClaimingAHugeSizeIsCorrupt) {
    std::vector<std::uint8_t> rgb(16 * 8 * 3, 100);
    tjhandle t = tjInitCompress();
    unsigned char* out = nullptr;
    unsigned long size = 0;
    ASSERT_EQ(tjCompress2(t, rgb.data(), 16, 16 * 3, 8, TJPF_RGB, &out, &size, TJSAMP_422, 80, 0), 0);
    const std::vector<std::uint8_t> good(out, out + size);
    tjFree(out);
    tjDestroy(t);
    std::vector<std::uint8_t> huge = good;
    std::size_t sof = 0;
    for (std::size_t i = 0; i + 9 < huge.size(); ++i) {
        if (huge[i] == 0xFF && huge[i + 1] == 0xC0) {
            sof = i;
            break;
        }
    }
    ASSERT_NE(sof, 0U);
    huge[sof + 5] = 0xEA;  // height 60000
    huge[sof + 6] = 0x60;
    huge[sof + 7] = 0xEA;  // width 60000
    huge[sof + 8] = 0x60;

    MjpegDecoder decoder;
    std::vector<std::uint8_t> storage;
    FrameView view;
    EXPECT_EQ(decoder.decode(huge.data(), huge.size(), storage, view), MjpegStatus::Corrupt);
    EXPECT_NE(decoder.lastError().find("60000x60000"), std::string::npos) << decoder.lastError();
    EXPECT_TRUE(storage.empty());
    EXPECT_EQ(decoder.decode(good.data(), good.size(), storage, view), MjpegStatus::Ok);
    EXPECT_EQ(view.width, 16);
    EXPECT_EQ(view.height, 8);
}

// tests/fuzz/README.md item 5: Boost.Beast 1.74 asserts in parse_chunk_header on a chunked
// request that ends after the last chunk's "0\r\n". In the product's NDEBUG build the parser
// asks for more (the server's read timeout then ends the connection); a build with asserts on
// (the asan preset) would abort in Beast's header, so it is skipped there.
TEST(FuzzRegressions, ChunkedRequestEndingEarlyAsksForMore) {
#ifndef NDEBUG
    GTEST_SKIP() << "Boost asserts are on in this build (Beast 1.74's wrong assert)";
#else
    namespace http = boost::beast::http;
    const std::string input =
        "POST /api/takes/start HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n";
    http::request_parser<http::string_body> parser;
    boost::beast::error_code ec;
    std::size_t used = 0;
    for (int i = 0; i < 4 && used < input.size(); ++i) {
        used += parser.put(boost::asio::buffer(input.data() + used, input.size() - used), ec);
        if (ec) break;
    }
    EXPECT_EQ(ec, http::error::need_more) << ec.message();
    EXPECT_FALSE(parser.is_done());
#endif
}

}  // namespace
}  // namespace facebox
