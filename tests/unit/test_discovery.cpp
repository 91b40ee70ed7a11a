// Identity and discovery's pure parts (firmware-app/config/box_name.hpp, net/discovery.hpp):
// the box name, what is advertised, the status field. Avahi itself is tested for real in
// tests/net/test_discovery.py (a private avahi-daemon).
#include "firmware-app/net/discovery.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <climits>

#include "firmware-app/config/box_name.hpp"
#include "firmware-app/config/default_config.hpp"
#include "firmware-app/net/api_json.hpp"

namespace facebox::net {
namespace {

TEST(BoxName, TheConfiguredNameWins) {
    BoxConfig box;
    box.name = "Actor A (left)";
    EXPECT_EQ(resolveBoxName(box), "Actor A (left)");
}

TEST(BoxName, DefaultsToTheHostNameFirstLabel) {
    char host[HOST_NAME_MAX + 1] = {};
    ASSERT_EQ(::gethostname(host, sizeof host - 1), 0);
    EXPECT_EQ(resolveBoxName(BoxConfig{}), hostNameBoxName(host));
    EXPECT_FALSE(resolveBoxName(BoxConfig{}).empty());
}

TEST(BoxName, HostNamesAreCutToOneSafeLabel) {
    EXPECT_EQ(hostNameBoxName("stage-pi.example.org"), "stage-pi");
    EXPECT_EQ(hostNameBoxName("box_7"), "box_7");
    EXPECT_EQ(hostNameBoxName("a b/c\\d"), "a-b-c-d");
    EXPECT_EQ(hostNameBoxName(""), "facebox");
    EXPECT_EQ(hostNameBoxName(".local"), "facebox");
    EXPECT_EQ(hostNameBoxName(std::string(80, 'x')).size(), 63U);
}

TEST(Discovery, ServiceNamesFitOneDnsLabelWithoutSplittingACharacter) {
    EXPECT_EQ(serviceName("actor-a"), "actor-a");
    const std::string long_ascii(64, 'a');
    EXPECT_EQ(serviceName(long_ascii).size(), 63U);
    // 62 ASCII bytes then a 2-byte character: byte 63 would split it, so it goes whole.
    const std::string mixed = std::string(62, 'a') + "\xC3\xA9" + "b";
    EXPECT_EQ(serviceName(mixed), std::string(62, 'a'));
}

TEST(Discovery, AdvertisementAndTxtRecordsFromTheConfig) {
    Config config = defaultConfig();
    config.box.name = "actor-a";
    config.http.listen = "0.0.0.0:8080";
    config.remote.listen = "0.0.0.0:8001";
    config.outputs.clear();
    for (OutputType t : {OutputType::LiveLink, OutputType::Vmc, OutputType::LiveLink}) {
        OutputConfig o;
        o.type = t;
        o.target = "127.0.0.1:9000";
        config.outputs.push_back(o);
    }
    Advertisement ad = advertisementFor(config, 8080);
    EXPECT_EQ(ad.name, "actor-a");
    EXPECT_EQ(ad.http_port, 8080);
    EXPECT_EQ(ad.http_host, "0.0.0.0");
    ASSERT_TRUE(ad.remote_port.has_value());
    EXPECT_EQ(*ad.remote_port, 8001);
    EXPECT_EQ(ad.version, faceboxVersion());
    EXPECT_EQ(ad.outputs, (std::vector<std::string>{"livelink", "vmc"}));  // each once
    EXPECT_EQ(txtRecords(ad),
              (std::vector<std::string>{"txtvers=1", "name=actor-a",
                                        std::string("version=") + faceboxVersion(),
                                        "outputs=livelink,vmc", "remote=8001", "path=/"}));
    config.remote.enabled = false;
    ad = advertisementFor(config, 8080);
    EXPECT_FALSE(ad.remote_port.has_value());
    for (const std::string& r : txtRecords(ad)) EXPECT_NE(r.rfind("remote=", 0), 0U) << r;
}

TEST(Discovery, VersionIsTheProjectVersion) {
    EXPECT_STRNE(faceboxVersion(), "unknown");
    EXPECT_NE(std::string(faceboxVersion()).find('.'), std::string::npos);
}

TEST(Discovery, StatusCarriesTheBoxNameAndTheDiscoveryState) {
    Config config = defaultConfig();
    config.box.name = "actor-b";
    NetStats net;
    nlohmann::json j = statusJson(DaemonStatus{}, config, net)["box"];
    EXPECT_EQ(j["name"], "actor-b");
    EXPECT_EQ(j["discovery"]["state"], "off");
    EXPECT_TRUE(j["discovery"]["advertise"].get<bool>());
    net.discovery = {"advertised", "actor-b #2", ""};
    j = statusJson(DaemonStatus{}, config, net)["box"];
    EXPECT_EQ(j["discovery"]["state"], "advertised");
    EXPECT_EQ(j["discovery"]["name"], "actor-b #2");
    EXPECT_EQ(j["discovery"]["warning"], "");
}

}  // namespace
}  // namespace facebox::net
