#include "drivers/device.hpp"

#include "core/enum_names.hpp"

namespace thermocell::drivers {

constexpr std::string_view kLifecycleStateNames[] = {"unconfigured", "inactive", "active", "error"};

std::string_view to_string(LifecycleState state) {
  return name_at(kLifecycleStateNames, state);
}

void Device::configure(Deadline deadline, Completion<> done) {
  if (state() == LifecycleState::Active) {
    on_deactivate(deadline, [this, deadline, done = std::move(done)](Result<>) mutable {
      if (state() == LifecycleState::Active) state_ = LifecycleState::Inactive;
      configure(deadline, std::move(done));
    });
    return;
  }
  on_configure(deadline, [this, done = std::move(done)](Result<> r) {
    state_ = r.ok() ? LifecycleState::Inactive : LifecycleState::Error;
    done(std::move(r));
  });
}

void Device::activate(Deadline deadline, Completion<> done) {
  if (state() != LifecycleState::Inactive) {
    done(Fault{FaultSource::Sequencer, FaultStatus::InvalidState,
               std::string(name()) + ": activate in state " + std::string(to_string(state()))});
    return;
  }
  on_activate(deadline, [this, done = std::move(done)](Result<> r) {
    // A fault raised meanwhile wins: a device is never Active behind an Error.
    if (r.ok() && state() == LifecycleState::Inactive) state_ = LifecycleState::Active;
    done(std::move(r));
  });
}

void Device::deactivate(Deadline deadline, Completion<> done) {
  on_deactivate(deadline, [this, done = std::move(done)](Result<> r) {
    if (state() == LifecycleState::Active) state_ = LifecycleState::Inactive;
    done(std::move(r));
  });
}

void Device::make_safe(Deadline deadline, Completion<> done) {
  on_make_safe(deadline, [this, done = std::move(done)](Result<> r) {
    if (state() == LifecycleState::Active) state_ = LifecycleState::Inactive;
    done(std::move(r));
  });
}

void Device::raise_fault(const Fault& fault, Notify notify) {
  const LifecycleState was = state();
  if (was == LifecycleState::Unconfigured) return;
  state_ = LifecycleState::Error;
  if (on_fault_ && (notify == Notify::Always || was == LifecycleState::Active)) on_fault_(fault);
}

void Device::recovered() {
  LifecycleState expected = LifecycleState::Error;
  state_.compare_exchange_strong(expected, LifecycleState::Inactive);
}

}  // namespace thermocell::drivers
