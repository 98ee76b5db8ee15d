#pragma once

// How a simulated device misbehaves on a link that stays connected (the
// end-to-end fault matrix: a device that times out, a device that answers garbage).
namespace thermocell::sim {

enum class LinkFault {
  None,
  Silent,   // requests are read and never answered
  Garbage,  // every answer is malformed for the protocol (Modbus: an exception reply)
};

}  // namespace thermocell::sim
