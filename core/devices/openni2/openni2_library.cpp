#include "devices/openni2/openni2_library.h"

#include <OpenNI.h>
#include <dlfcn.h>

#include <algorithm>
#include <fstream>
#include <mutex>

#include "base/error.h"

namespace hipnav::devices::openni2 {
namespace {

std::mutex library_mutex;
int users = 0;

// /etc/openni2/OpenNI.ini's [Drivers] Repository, when an administrator set one: it replaces the folder beside the
// library for every program (Debian's build reads no other ini).
std::string systemRepository() {
  std::ifstream ini("/etc/openni2/OpenNI.ini");
  bool drivers = false;
  for (std::string line; std::getline(ini, line);) {
    line.erase(0, line.find_first_not_of(" \t"));
    if (line.empty() || line[0] == ';') continue;
    if (line[0] == '[') drivers = line.rfind("[Drivers]", 0) == 0;
    else if (drivers && line.rfind("Repository", 0) == 0 && line.find('=') != std::string::npos) return line.substr(line.find('=') + 1);
  }
  return {};
}

}  // namespace

std::filesystem::path openni2DriverFolder() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<const void*>(&oniInitialize), &info) == 0 || !info.dli_fname) return {};
  return std::filesystem::path(info.dli_fname).parent_path() / "OpenNI2" / "Drivers";
}

std::vector<std::string> openni2Drivers() {
  std::vector<std::string> names;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(openni2DriverFolder(), error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("lib", 0) == 0 && name.size() > 5 && name.compare(name.size() - 5, 5, ".so.0") == 0) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

bool simulatorDriverAvailable() {
  const auto names = openni2Drivers();
  return std::find(names.begin(), names.end(), "libHipnavSim.so.0") != names.end() && systemRepository().empty();
}

void acquireOpenni2() {
  std::lock_guard lock(library_mutex);
  if (users > 0) {
    ++users;
    return;
  }
  if (openni::OpenNI::initialize() != openni::STATUS_OK) {
    std::string message = "openni2: cannot initialise OpenNI2: " + std::string(openni::OpenNI::getExtendedError());
    if (const std::string repository = systemRepository(); !repository.empty())
      message += " (/etc/openni2/OpenNI.ini sets [Drivers] Repository=" + repository + ", which replaces the drivers beside libOpenNI2)";
    else
      message += " (drivers are loaded from " + openni2DriverFolder().string() + ")";
    openni::OpenNI::shutdown();
    throw Error(message);
  }
  users = 1;
}

void releaseOpenni2() {
  std::lock_guard lock(library_mutex);
  if (users == 0 || --users > 0) return;
  openni::OpenNI::shutdown();
}

std::vector<Openni2DeviceListing> listOpenni2Devices() {
  acquireOpenni2();
  openni::Array<openni::DeviceInfo> devices;
  openni::OpenNI::enumerateDevices(&devices);
  std::vector<Openni2DeviceListing> list;
  for (int i = 0; i < devices.getSize(); ++i)
    list.push_back({devices[i].getUri(), devices[i].getVendor(), devices[i].getName(), devices[i].getUsbVendorId(), devices[i].getUsbProductId()});
  releaseOpenni2();
  return list;
}

}  // namespace hipnav::devices::openni2
