#include "controller/daemon.hpp"

int main(int argc, char** argv) { return thermocell::controller::run_daemon(argc, argv); }
