// qcar-link: a network link of a real-time run as its own DDS participant.
#include "dds/participant_node.hpp"

int main(int argc, char** argv) { return qcar::dds::link_main(argc, argv); }
