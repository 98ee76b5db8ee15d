# Finds every third-party dependency. Each one is a Debian 12 package; when one is
# missing the configure step stops and names the package to install (tools/setup
# installs all of them).
include_guard(GLOBAL)
find_package(PkgConfig REQUIRED)

function(thermocell_missing what package)
  message(FATAL_ERROR
    "thermocell: ${what} not found. Install the Debian package '${package}' "
    "(sudo apt-get install ${package}), or run tools/setup, which installs everything.")
endfunction()

macro(thermocell_find_config name package)
  find_package(${name} ${ARGN} CONFIG QUIET)
  if(NOT ${name}_FOUND)
    thermocell_missing(${name} ${package})
  endif()
endmacro()

macro(thermocell_find_pkgconfig prefix module package)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET ${module})
  if(NOT ${prefix}_FOUND)
    thermocell_missing("${module} (pkg-config)" ${package})
  endif()
endmacro()

find_package(Threads REQUIRED)
find_package(Boost 1.74 QUIET COMPONENTS system)
if(NOT Boost_FOUND)
  thermocell_missing("Boost (Asio, system)" "libboost-system-dev")
endif()
thermocell_find_config(Eigen3 libeigen3-dev 3.4)
thermocell_find_config(OpenCV libopencv-dev)
thermocell_find_config(spdlog libspdlog-dev)
thermocell_find_config(yaml-cpp libyaml-cpp-dev)
thermocell_find_config(pugixml libpugixml-dev)
thermocell_find_config(nlohmann_json nlohmann-json3-dev)
thermocell_find_config(CLI11 libcli11-dev)
# OpenCASCADE 7.6: STEP and IGES parts (reconstruction/mesh/cad_import.hpp). The
# -dev packages of data exchange and modelling algorithms bring the rest.
# Its version file refuses "find_package(OpenCASCADE 7.6)" with 7.6.3 installed:
# the version is checked after.
find_package(OpenCASCADE CONFIG QUIET)
if(NOT OpenCASCADE_FOUND OR OpenCASCADE_VERSION VERSION_LESS 7.6)
  thermocell_missing("OpenCASCADE (data exchange, modelling algorithms)"
                     "libocct-data-exchange-dev libocct-modeling-algorithms-dev")
endif()
# Aravis' .pc file lists libusb-1.0 as a private requirement, so pkg-config fails
# on it unless libusb-1.0-0-dev is installed too.
pkg_check_modules(USB QUIET libusb-1.0)
if(NOT USB_FOUND)
  thermocell_missing("libusb-1.0 (required by aravis-0.8.pc)" libusb-1.0-0-dev)
endif()
thermocell_find_pkgconfig(ARAVIS aravis-0.8 libaravis-dev)
thermocell_find_pkgconfig(MODBUS libmodbus libmodbus-dev)
thermocell_find_pkgconfig(SYSTEMD libsystemd libsystemd-dev)
# The plant link (controller/mqtt_publisher.hpp); its tests start Debian's broker (package mosquitto).
thermocell_find_pkgconfig(MOSQUITTO libmosquitto libmosquitto-dev)
if(THERMOCELL_BUILD_TESTS)
  thermocell_find_config(Catch2 catch2 2)
endif()
