// Live Link Face's OSC remote control (issue 14 item 4, docs/STAGE.md): the verbs a stage
// controller (Switchboard, a show-control desk, a script with oscsend) sends the app, on
// [remote] listen (UDP, default port 8000), answered the way the app answers:
//   /OSCSetSendTarget ip port      -> /OSCSetSendTargetConfirm (answers go there from then on)
//   /AddLiveLinkAddress ip port    a Live Link output to that address (until cleared)
//   /ClearAllLiveLinkAddresses     removes those
//   /LiveLinkSubject name          the subject of those outputs
//   /LiveLinkStreamStart, /LiveLinkStreamStop   Live Link outputs send, or not
//   /Slate name, /Take n           the next take's slate and number
//   /RecordStart slate take        -> /RecordStartConfirm timecode
//   /RecordStop                    -> /RecordStopConfirm timecode csvPath movPath
//   /Transport ip:port path        a take's file sent over TCP (big-endian int32 size, bytes)
//   /BatteryQuery                  -> /Battery f (a power supply's capacity, else 1.0)
//   /ThermalsQuery                 -> /Thermals i (0 nominal .. 3 critical, thermal_zone0)
//   /VideoDisplayOn, /VideoDisplayOff   accepted (the box has no screen)
// and /AppActivated to [remote] send_target at start. Answers go to the send target, or to
// the sender before one is set. Senders outside [remote] allow are refused and counted (OSC
// has no authentication). OSC is parsed and built with liblo; the socket is Asio's, on the
// network loop (no thread of its own): a verb's take command is answered on the loop when the
// take thread has done it.
#pragma once

#include <boost/asio/io_context.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "firmware-app/config/config.hpp"
#include "firmware-app/net/api_json.hpp"

namespace facebox::net {

class BoxApi;
class UdpOutputs;


class RemoteControl {
  public:
    // /Transport sends files from under config.recording.dir only.
    RemoteControl(boost::asio::io_context& ioc, const Config& config, BoxApi& box,
                  UdpOutputs& outputs);
    ~RemoteControl();
    RemoteControl(const RemoteControl&) = delete;
    RemoteControl& operator=(const RemoteControl&) = delete;

    // Binds [remote] listen; a port in use is a warning (the box works on without the remote).
    void start();
    void stop();
    [[nodiscard]] std::uint16_t port() const;
    [[nodiscard]] RemoteStats stats() const;  // any thread

    struct Impl;

  private:
    std::shared_ptr<Impl> impl_;
};

// /ThermalsQuery's answer from a temperature in °C: 0 nominal (< 60), 1 fair (< 70),
// 2 serious (< 80), 3 critical.
int thermalState(double celsius);

}  // namespace facebox::net
