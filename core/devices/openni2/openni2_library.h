// libOpenNI2 itself: initialised once per process (reference counted, as OpenNI::initialize/shutdown are), where it
// loads its drivers from, and what it lists.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace hipnav::devices::openni2 {

// OpenNI::initialize; throws Error with OpenNI2's reason and, when the simulator's driver is not where libOpenNI2
// looks, why (docs/openni2.md: the private driver folder).
void acquireOpenni2();
void releaseOpenni2();

// The folder libOpenNI2 loads its drivers from: <the folder of libOpenNI2.so.0 as loaded>/OpenNI2/Drivers.
std::filesystem::path openni2DriverFolder();
// The drivers found there (file names), and whether the simulator's (libHipnavSim.so.0) is one of them.
std::vector<std::string> openni2Drivers();
bool simulatorDriverAvailable();

struct Openni2DeviceListing {
  std::string uri, vendor, name;
  int usb_vendor_id = 0, usb_product_id = 0;
};
// The devices OpenNI2 lists now (initialising it for the call).
std::vector<Openni2DeviceListing> listOpenni2Devices();

}  // namespace hipnav::devices::openni2
