#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

// The daemon's read-only web page (README "The live page"): the cell's
// state, its devices, the live image and the model growing, for whoever stands by
// the cell. It commands nothing; the PLC and thermocellctl do.
namespace thermocell::config {

struct WebConfig {
  std::string address = "127.0.0.1";  // an IP address: a cell does not depend on DNS
  std::uint16_t port = 8080;
  // Browsers open a few connections each (the page, its assets, one WebSocket);
  // a client past this many is answered 503 and closed.
  int max_clients = 32;
  // A request must arrive whole within this, and a keep-alive client that sends
  // nothing for as long is closed: what a slow or idle client may hold a slot for.
  int request_timeout_ms = 10000;
  // The page's files (index.html, app.js, style.css); empty: the ones installed
  // with the daemon (share/thermocell/web), else the source tree's web/.
  std::filesystem::path assets;
  // three.js r111, from Debian's libjs-three: served under /three/.
  std::filesystem::path three_js = "/usr/share/javascript/three";
};

}  // namespace thermocell::config
