// Where hipnav keeps what a user makes: the XDG base directories (freedesktop.org Base Directory Specification
// 0.8), never the installation and never the current directory.
#pragma once

#include <filesystem>

namespace hipnav::user_dirs {

// $XDG_DATA_HOME/hipnav, else ~/.local/share/hipnav: plans, recordings and study databases the user saves.
std::filesystem::path data();
// $XDG_CACHE_HOME/hipnav, else ~/.cache/hipnav: what can be made again (the registration's descriptors).
std::filesystem::path cache();
// The folders under data() that the window's file dialogs and the command line's defaults use.
std::filesystem::path plans();       // data()/plans
std::filesystem::path recordings();  // data()/recordings
std::filesystem::path studies();     // data()/studies

}  // namespace hipnav::user_dirs
